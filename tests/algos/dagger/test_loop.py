"""DAgger: beta schedules, the mixture rollout, expert labels, intervention records, resume after a kill."""

import csv
import json
from dataclasses import asdict

import numpy as np
import pytest
import torch

from ilkit.algos.dagger.buffers import buffers, intervention_segments, pre_intervention_flags, record_rollout
from ilkit.algos.dagger.config import DaggerConfig, GateConfig, QueryConfig, from_legacy
from ilkit.algos.dagger.loop import DaggerRun, beta_schedule
from ilkit.config import from_dict, load, save
from ilkit.algos.dagger.queries import NoveltyCover, novel_states
from ilkit.data import Dataset
from ilkit.data.normalizer import Normalizer
from ilkit.envs.registry import make_env, make_expert
from ilkit.envs.track import TrackExpert
from ilkit.errors import IlkitError
from ilkit.algos.dagger.agents import MixtureAgent
from ilkit.rollout.runner import EpisodeResult, ExpertAgent, PolicyAgent, run_episodes
from ilkit.policies.checkpoint import load_policy, read_config
from ilkit.policies.config import PolicyConfig
from ilkit.policies.policy import Policy, build_policy

def flat_config(**flat) -> DaggerConfig:
    """A DaggerConfig from the old flat field names (as older dagger.json files and old flags hold them)."""
    return from_dict(DaggerConfig, from_legacy(flat, strict=True))


TINY = dict(steps=20, batch_size=32, hidden=16, depth=1, eval_episodes=2, num_envs=4, env_kwargs={"horizon": 15})


def test_beta_schedules():
    assert [beta_schedule("constant:0.3")(i) for i in (1, 5)] == [0.3, 0.3]
    assert [beta_schedule("linear:4")(i) for i in (1, 2, 4, 6)] == [0.75, 0.5, 0.0, 0.0]
    assert beta_schedule("exponential:0.5")(3) == pytest.approx(0.125)
    for bad in ("constant:2", "linear:0", "exponential:-1", "cosine:1", "constant"):
        with pytest.raises(IlkitError, match="beta"):
            beta_schedule(bad)


def tiny_track_policy():
    cfg = PolicyConfig(head="mse", obs_shape=(2,), action_dim=1, hidden=8, depth=1)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    norm = Normalizer.fit({"observation.state": rng.normal(size=(50, 2)), "action": rng.uniform(-1, 1, (50, 1))},
                          {"observation.state": "mean_std", "action": "min_max"})
    return build_policy(cfg, norm)


def mixture_rollouts(beta, seeds):
    policy = tiny_track_policy()

    def make_agent(envs):
        return MixtureAgent(PolicyAgent(policy, len(envs)), ExpertAgent([make_expert("track", e) for e in envs], envs[0].action_space), beta)

    return run_episodes(lambda: make_env("track", horizon=100), make_agent, seeds, num_envs=len(seeds))


def test_mixture_uses_the_expert_with_probability_beta_and_records_labels():
    res = mixture_rollouts(0.3, list(range(6)))
    acted = np.concatenate([r.extras["expert_acted"] for r in res])
    assert len(acted) == 600 and abs(acted.mean() - 0.3) < 0.06
    expert = TrackExpert()
    for r in res:
        labels = np.stack([expert.act(o) for o in r.obs])
        np.testing.assert_allclose(r.extras["expert_action"], labels, atol=1e-6)  # the expert's label at every visited state
        ex = r.extras["expert_acted"]
        np.testing.assert_allclose(r.actions[ex], r.extras["expert_action"][ex])
        np.testing.assert_allclose(r.actions[~ex], r.extras["learner_action"][~ex])
    again = mixture_rollouts(0.3, list(range(6)))  # seeded: the same coin flips
    assert all(np.array_equal(a.extras["expert_acted"], b.extras["expert_acted"]) for a, b in zip(res, again))
    assert mixture_rollouts(0.0, [0])[0].extras["expert_acted"].sum() == 0


def test_intervention_segments_and_pre_intervention_tags():
    flags = np.array([0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 1, 1, 0], bool)
    segs = intervention_segments(flags)
    assert segs == [(3, 5), (9, 12)]
    assert np.flatnonzero(pre_intervention_flags(segs, 13, 2)).tolist() == [1, 2, 7, 8]
    assert np.flatnonzero(pre_intervention_flags([(1, 3), (4, 6)], 8, 3)).tolist() == [0, 3]  # never inside an intervention


def test_record_rollout_writes_only_expert_segments_with_exact_tags(tmp_path):
    run = DaggerRun(flat_config(env="track", gate="auto", **TINY), tmp_path / "run")
    corr, roll = buffers(tmp_path / "run", run.info)
    T = 13
    acted = np.array([0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 1, 1, 0], bool)
    obs = np.arange(T * 2, dtype=np.float32).reshape(T, 2)
    ea, la = np.full((T, 1), 0.5, np.float32), np.full((T, 1), -0.5, np.float32)
    res = EpisodeResult(index=0, seed=42, obs=obs, actions=np.where(acted[:, None], ea, la), rewards=np.zeros(T, np.float32),
                        terminated=np.zeros(T, bool), truncated=np.eye(1, T, T - 1, dtype=bool)[0], info={},
                        extras={"expert_action": ea, "learner_action": la, "expert_acted": acted})
    st = record_rollout(res, corr, roll, round_index=1, gated=True, pre_steps=2, interface="scripted", tau=0.3, discrete=False)
    assert st["intervention_segments"] == [[3, 5], [9, 12]] and st["labels"] == 5 and st["pre_intervention_steps"] == [1, 2, 7, 8]
    assert [(m.source, m.length, m.tags["intervention_start"], m.tags["intervention_end"]) for m in corr.episodes] == [
        ("intervention", 2, 3, 5), ("intervention", 3, 9, 12)]
    ep = corr.load_episode(1)
    np.testing.assert_array_equal(ep.obs, obs[9:12])
    np.testing.assert_array_equal(ep.action, ea[9:12])
    rec = roll.load_episode(0)
    assert rec.meta.tags["corrections"] == [0, 1] and rec.meta.source == "policy"
    assert np.flatnonzero(rec.extra["pre_intervention"][:, 0]).tolist() == [1, 2, 7, 8]
    np.testing.assert_array_equal(rec.extra["expert_acted"][:, 0], acted)


def test_record_rollout_labels_the_learner_steps_before_each_take_over_when_asked(tmp_path):
    run = DaggerRun(flat_config(env="track", gate="auto", **TINY), tmp_path / "run")
    corr, roll = buffers(tmp_path / "run", run.info)
    T = 13
    acted = np.array([0, 1, 1, 0, 0, 0, 0, 0, 1, 0, 1, 1, 0], bool)  # take-overs [1, 3), [8, 9), [10, 12)
    obs = np.arange(T * 2, dtype=np.float32).reshape(T, 2)
    ea, la = np.linspace(0, 1, T, dtype=np.float32)[:, None], np.full((T, 1), -0.5, np.float32)
    res = EpisodeResult(index=0, seed=42, obs=obs, actions=np.where(acted[:, None], ea, la), rewards=np.zeros(T, np.float32),
                        terminated=np.zeros(T, bool), truncated=np.eye(1, T, T - 1, dtype=bool)[0], info={},
                        extras={"expert_action": ea, "learner_action": la, "expert_acted": acted})
    st = record_rollout(res, corr, roll, round_index=1, gated=True, pre_steps=2, interface="scripted", tau=0.3, discrete=False,
                        label_pre_steps=3)
    # three steps before each take-over, never before the episode or back into the previous take-over
    assert st["pre_label_segments"] == [[0, 1], [5, 8], [9, 10]] and st["labels"] == 5 + 5
    assert st["intervention_segments"] == [[1, 3], [8, 9], [10, 12]] and st["pre_intervention_steps"] == [0, 6, 7, 9]
    assert [(m.source, m.length) for m in corr.episodes] == [("intervention", 2), ("intervention", 1), ("intervention", 2),
                                                              ("policy", 1), ("policy", 3), ("policy", 1)]
    ep = corr.load_episode(4)
    np.testing.assert_array_equal(ep.obs, obs[5:8])
    np.testing.assert_array_equal(ep.action, ea[5:8])  # the expert's labels at the learner's own states
    assert ep.meta.tags["pre_label_start"] == 5 and roll.episodes[0].tags["corrections"] == [0, 1, 2, 3, 4, 5]
    none = record_rollout(res, corr, roll, round_index=1, gated=True, pre_steps=2, interface="scripted", tau=0.3, discrete=False)
    assert none["labels"] == 5 and "pre_label_segments" not in none  # the default: HG-DAgger's take-overs only


def test_a_gated_run_counts_and_trains_on_the_pre_take_over_labels(tmp_path):
    with pytest.raises(IlkitError, match="gate.label_pre_steps must be >= 0"):
        DaggerRun(flat_config(env="track", gate="auto", label_pre_steps=-1, **TINY), tmp_path / "bad")
    cfg = flat_config(env="track", gate="auto", tau=1.0, recover_steps=1, label_pre_steps=2, rounds=1, episodes_per_round=3, **TINY)
    rows = DaggerRun(cfg, tmp_path / "run").run()
    corr = Dataset(tmp_path / "run" / "corrections")
    rolls = [e.tags for e in Dataset(tmp_path / "run" / "rollouts").episodes]
    pre = sum(e - s for t in rolls for s, e in t.get("pre_label_segments", []))
    assert pre > 0 and rows[-1]["correction_labels"] == sum(m.length for m in corr.episodes) == sum(t["labels"] for t in rolls)
    assert sum(m.length for m in corr.episodes if m.source == "policy") == pre
    assert sorted(i for t in rolls for i in t["corrections"]) == list(range(len(corr.episodes)))  # all committed: all trained on


def test_a_novelty_gated_run_takes_over_exactly_where_a_state_is_new_to_its_driver(tmp_path):
    for bad in (dict(gate="none"), dict(gate="auto", gate_novelty=-1.0), dict(gate="auto", gate_novelty=float("nan"))):
        with pytest.raises(IlkitError, match="gate_novelty is a gate setting|gate.novelty"):
            flat_config(env="track", **{"gate_novelty": 0.5, **bad})
    # tau 9: no deviation ever holds control, so the expert hands back after one recovered step
    cfg = flat_config(env="track", demos=2, gate="auto", gate_novelty=0.3, tau=9.0, recover_steps=1, rounds=2,
                       episodes_per_round=3, **{**TINY, "num_envs": 1})
    root = tmp_path / "run"
    run = DaggerRun(cfg, root)
    rows = run.run()
    assert load(DaggerConfig, root / "dagger.json").gate.novelty == 0.3 == DaggerRun.resume(root).cfg.gate.novelty
    roll, corr, demos = Dataset(root / "rollouts"), Dataset(root / "corrections"), Dataset(root / "demos")
    takeovers = 0
    for r in (1, 2):  # replay each round's novelty checks over its rollouts, one step at a time, in order
        cover = NoveltyCover(load_policy(root / f"round_{r - 1:03d}"), run.training_steps(demos, corr, roll, r - 1).obs, 0.3)
        for i in [i for i, m in enumerate(roll.episodes) if m.tags["round"] == r]:
            ep = roll.load_episode(i)
            acted, driving = ep.extra["expert_acted"].astype(bool).reshape(-1), True
            for t, o in enumerate(ep.obs):
                if driving:
                    assert acted[t] == cover.novel(o), (r, i, t)
                    takeovers += int(acted[t])
                if acted[t]:
                    cover.add(o)
                driving = not acted[t]
        assert rows[r]["interventions"] > 0
    assert takeovers == sum(r["interventions"] for r in rows[1:])
    assert rows[-1]["correction_labels"] == sum(m.length for m in corr.episodes) < sum(r["rollout_steps"] for r in rows[1:])
    expert = TrackExpert()
    for ep in corr.iter_episodes():
        assert ep.meta.source == "intervention"
        np.testing.assert_allclose(ep.action, np.stack([expert.act(o) for o in ep.obs]), atol=1e-6)


def test_record_rollout_with_a_query_mask_writes_only_the_queried_steps(tmp_path):
    run = DaggerRun(flat_config(env="track", **TINY), tmp_path / "run")
    corr, roll = buffers(tmp_path / "run", run.info)
    T = 9
    mask = np.array([1, 1, 0, 0, 1, 0, 0, 1, 1], bool)
    obs = np.arange(T * 2, dtype=np.float32).reshape(T, 2)
    ea, la = np.full((T, 1), 0.5, np.float32), np.full((T, 1), -0.5, np.float32)
    res = EpisodeResult(index=0, seed=7, obs=obs, actions=la, rewards=np.zeros(T, np.float32), terminated=np.zeros(T, bool),
                        truncated=np.eye(1, T, T - 1, dtype=bool)[0], info={},
                        extras={"expert_action": ea, "learner_action": la, "expert_acted": np.zeros(T, bool)})
    st = record_rollout(res, corr, roll, round_index=1, gated=False, pre_steps=2, interface="scripted", tau=0.3, discrete=False,
                        label_mask=mask)
    assert st["labels"] == 5 and st["query_segments"] == [[0, 2], [4, 5], [7, 9]] and st["steps"] == T
    assert [(m.source, m.length) for m in corr.episodes] == [("policy", 2), ("policy", 1), ("policy", 2)]
    np.testing.assert_array_equal(np.concatenate([e.obs for e in corr.iter_episodes()]), obs[mask])
    assert roll.episodes[0].tags["corrections"] == [0, 1, 2] and len(roll.load_episode(0)) == T
    # With a beta mixture, a step where the expert acted is a label whether queried or not.
    acted = np.array([0, 0, 1, 0, 0, 0, 1, 0, 0], bool)
    res.extras["expert_acted"], res.index = acted, 1
    st = record_rollout(res, corr, roll, round_index=1, gated=False, pre_steps=2, interface="scripted", tau=0.3, discrete=False,
                        label_mask=mask)
    assert st["labels"] == 7 and st["query_segments"] == [[0, 3], [4, 5], [6, 9]] and st["expert_steps"] == 2


def test_ensemble_queries_label_only_where_the_last_rounds_policies_disagree(tmp_path):
    with pytest.raises(IlkitError, match="needs train_seeds >= 2"):
        flat_config(env="track", query="ensemble:0.1")
    with pytest.raises(IlkitError, match="query.threshold must be >= 0"):
        flat_config(env="track", query="ensemble:-1", train_seeds=2)
    with pytest.raises(IlkitError, match="query needs plain DAgger"):
        flat_config(env="track", query="ensemble:0.1", train_seeds=2, gate="auto")
    cfg = flat_config(env="track", demos=2, rounds=1, episodes_per_round=3, train_seeds=2, query="ensemble:0.035", **TINY)
    run = DaggerRun(cfg, tmp_path / "run")
    rows = run.run()
    roll = Dataset(tmp_path / "run" / "rollouts")
    ask = run.asker(0, Dataset(tmp_path / "run" / "demos").load_steps())
    expected = [ask(roll.load_episode(i).obs) for i in range(len(roll))]
    assert 0 < sum(m.sum() for m in expected) < rows[1]["rollout_steps"], "some states, not all, are queried"
    assert rows[1]["correction_labels"] == sum(int(m.sum()) for m in expected)
    corr = Dataset(tmp_path / "run" / "corrections")
    queried_obs = np.concatenate([roll.load_episode(i).obs[m] for i, m in enumerate(expected)])
    np.testing.assert_array_equal(np.concatenate([e.obs for e in corr.iter_episodes()]), queried_obs)
    expert = TrackExpert()
    for ep in corr.iter_episodes():
        np.testing.assert_allclose(ep.action, np.stack([expert.act(o) for o in ep.obs]), atol=1e-6)


def test_novel_states_cover_the_new_part_greedily_in_order():
    known = np.array([[0.0, 0.0], [1.0, 0.0]])
    z = np.array([[0.5, 0.0], [3.0, 0.0], [3.4, 0.0], [4.2, 0.0], [1.1, 0.1], [3.0, 0.9]])
    # 0.5 from known; 3.0 is 2 away: asked; 3.4 is 0.4 from it; 4.2 is 0.8 from 3.4 but 1.2 from the
    # asked 3.0: asked; 1.1 is near known; (3.0, 0.9) is 0.9 from (3.0, 0): not asked at radius 1.
    np.testing.assert_array_equal(novel_states(z, known, 1.0), [False, True, False, True, False, False])
    np.testing.assert_array_equal(novel_states(z, known, 0.0), [True, True, True, True, True, True])
    np.testing.assert_array_equal(novel_states(z, known, 5.0), [False] * 6)
    assert novel_states(z, np.zeros((0, 2)), 1.0)[0]  # nothing known: the first state is new
    # Many known states are compared a block at a time; the blocks change nothing.
    rng = np.random.default_rng(0)
    big, known = rng.normal(size=(400, 2500)), rng.normal(size=(9, 2500))
    d = np.sqrt(((big[:, None] - known[None]) ** 2).sum(-1)).min(1)
    radius = float(np.median(d))
    first = int(np.argmax(d > radius))
    mask = novel_states(big, known, radius)
    assert mask[first] and not mask[:first].any() and not mask[d <= radius].any()


def test_novelty_queries_label_only_states_far_from_what_the_learner_has_seen(tmp_path):
    with pytest.raises(IlkitError, match="query.threshold must be >= 0"):
        flat_config(env="track", query="novelty:-1")
    with pytest.raises(IlkitError, match="query needs plain DAgger"):
        flat_config(env="track", query="novelty:0.5", gate="auto")
    cfg = flat_config(env="track", demos=2, rounds=2, episodes_per_round=3, query="novelty:0.3", **TINY)
    root = tmp_path / "run"
    run = DaggerRun(cfg, root)
    rows = run.run()
    assert load(DaggerConfig, root / "dagger.json").query == QueryConfig("novelty", 0.3)
    roll, corr = Dataset(root / "rollouts"), Dataset(root / "corrections")
    demos = Dataset(root / "demos")
    queried = []
    for r in (1, 2):  # replay each round's asker over its rollouts, in the order they were committed
        idx = [i for i, m in enumerate(roll.episodes) if m.tags["round"] == r]
        known = run.training_steps(demos, corr, roll, r - 1)
        ask = run.asker(r - 1, known)
        masks = [ask(roll.load_episode(i).obs) for i in idx]
        assert 0 < sum(m.sum() for m in masks) < rows[r]["rollout_steps"], "some states, not all, are asked"
        assert rows[r]["correction_labels"] - rows[r - 1]["correction_labels"] == sum(int(m.sum()) for m in masks)
        queried += [roll.load_episode(i).obs[m] for i, m in zip(idx, masks)]
        # No asked state lies within the radius of a state the driving policy was trained on.
        driver = load_policy(root / f"round_{r - 1:03d}")
        z = lambda o: driver.read(torch.from_numpy(np.asarray(o, np.float32))[:, None]).reshape(len(o), -1).numpy()
        asked = z(np.concatenate([roll.load_episode(i).obs[m] for i, m in zip(idx, masks)]))
        assert np.sqrt(((asked[:, None] - z(known.obs)[None]) ** 2).sum(-1)).min() > 0.3
    np.testing.assert_array_equal(np.concatenate([e.obs for e in corr.iter_episodes()]), np.concatenate(queried))
    expert = TrackExpert()
    for ep in corr.iter_episodes():
        np.testing.assert_allclose(ep.action, np.stack([expert.act(o) for o in ep.obs]), atol=1e-6)


def test_dagger_round_labels_are_the_experts_at_visited_states(tmp_path):
    rows = DaggerRun(flat_config(env="track", demos=2, rounds=1, episodes_per_round=3, **TINY), tmp_path / "run").run()
    assert [r["round"] for r in rows] == [0, 1] and rows[1]["expert_labels"] == rows[0]["expert_labels"] + 45
    corr = Dataset(tmp_path / "run" / "corrections")
    assert [m.source for m in corr.episodes] == ["policy"] * 3
    expert = TrackExpert()
    for ep in corr.iter_episodes():
        np.testing.assert_allclose(ep.action, np.stack([expert.act(o) for o in ep.obs]), atol=1e-6)
        assert not ep.extra["expert_acted"].any()  # beta = 0: the learner executed every step
    assert (tmp_path / "run" / "success_vs_labels.png").stat().st_size > 0
    assert len((tmp_path / "run" / "rounds.csv").read_text().splitlines()) == 3


def test_finetune_continues_the_last_rounds_policy_and_scratch_starts_afresh(tmp_path):
    def round_weights(retrain):
        root = tmp_path / retrain
        DaggerRun(flat_config(env="track", demos=2, rounds=1, episodes_per_round=2, retrain=retrain, **TINY), root).run()
        return [load_policy(root / f"round_{i:03d}") for i in (0, 1)]

    def distance(a, b):  # past the first layer, which a refit normalizer rescales
        pairs = [(p, b.state_dict()[k]) for k, p in a.state_dict().items() if not k.startswith("backbone.inp.")]
        return sum(float((p - q).pow(2).sum()) for p, q in pairs) ** 0.5

    fine, fresh = round_weights("finetune"), round_weights("scratch")
    assert distance(*fine) < 0.2 * distance(*fresh)  # 20 more steps from round 0's weights vs a new init
    # Both read the grown data through its own statistics; a fine-tuned policy keeps round 0's action scaling.
    for run in (fine, fresh):
        assert run[1].normalizer.to_json()["observation.state"] != run[0].normalizer.to_json()["observation.state"]
    assert fine[1].normalizer.to_json()["observation.state"] == fresh[1].normalizer.to_json()["observation.state"]
    assert fine[1].normalizer.to_json()["action"] == fine[0].normalizer.to_json()["action"]


def test_finetune_steps_set_the_training_of_fine_tuned_rounds_only(tmp_path):
    root = tmp_path / "run"
    DaggerRun(flat_config(env="track", demos=2, rounds=2, episodes_per_round=1, retrain="finetune", finetune_steps=7, **TINY), root).run()

    def last_step(i):
        rows = list(csv.DictReader((root / f"round_{i:03d}" / "metrics.csv").read_text().splitlines()))
        return int(rows[-1]["step"])

    assert [last_step(i) for i in (0, 1, 2)] == [TINY["steps"] - 1, 6, 6]
    for bad in (dict(finetune_steps=7), dict(retrain="finetune", finetune_steps=0)):
        with pytest.raises(IlkitError, match="finetune_steps"):
            flat_config(env="track", **bad)


def test_train_seeds_average_each_round_and_leave_the_rollouts_as_they_were(tmp_path):
    cfg = flat_config(env="track", demos=2, rounds=1, episodes_per_round=2, **TINY)
    one = DaggerRun(cfg, tmp_path / "one").run()
    three = DaggerRun(flat_config(**{**asdict(cfg), "train_seeds": 3}), tmp_path / "three").run()
    for a, b in zip(one, three):
        assert b["expert_labels"] == a["expert_labels"]  # policy 0 is the single run's policy: same rollouts
        assert b["success_rates"][0] == a["success_rate"] and b["mean_returns"][0] == a["mean_return"]
        assert len(b["success_rates"]) == 3 and b["success_rate"] == pytest.approx(np.mean(b["success_rates"]))
        assert b["mean_return"] == pytest.approx(np.mean(b["mean_returns"]))
    seeds = [read_config(tmp_path / "three" / "round_001" / sub)["dagger"]["train_seed"] for sub in ("", "train_seed_1", "train_seed_2")]
    assert seeds == [1, 1001, 2001]
    assert "success_rates" not in one[1]
    with pytest.raises(IlkitError, match="train_seeds and num_envs must be >= 1"):
        flat_config(env="track", train_seeds=0)


def test_fine_tuned_extra_policies_start_from_the_last_rounds_policy_0(tmp_path):
    cfg = flat_config(env="track", demos=2, rounds=1, episodes_per_round=1, retrain="finetune", finetune_steps=3, train_seeds=2, **TINY)
    DaggerRun(cfg, tmp_path / "run").run()
    driver, extra = (load_policy(tmp_path / "run" / "round_001" / sub) for sub in ("", "train_seed_1"))
    apart = [float((p - q).detach().abs().max()) for p, q in zip(driver.parameters(), extra.parameters())]
    assert 0 < max(apart) < 0.1  # both three small steps (other batches) from round 0's weights, not a fresh network


def test_scratch_rounds_show_the_head_its_training_actions_as_bc_does(tmp_path, monkeypatch):
    seen = []
    monkeypatch.setattr(Policy, "fit_data", lambda self, actions: seen.append(len(actions)))
    rows = DaggerRun(flat_config(env="track", demos=2, rounds=1, episodes_per_round=1, **TINY), tmp_path / "run").run()
    assert seen == [rows[0]["expert_labels"], rows[1]["expert_labels"]]


def episode_length(env):
    env.reset(seed=0)
    for t in range(1, 1000):
        _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        if term or trunc:
            return t


def test_rollout_steps_caps_learner_rollouts_but_not_evaluation(tmp_path):
    cfg = flat_config(env="track", demos=2, rounds=1, episodes_per_round=2, rollout_steps=6, **TINY)
    rows = DaggerRun(cfg, tmp_path / "run").run()
    roll = Dataset(tmp_path / "run" / "rollouts")
    assert [m.length for m in roll.episodes] == [6, 6] and all(ep.truncated[-1] for ep in roll.iter_episodes())
    assert rows[1]["correction_labels"] == 12 and rows[1]["rollout_steps"] == 12
    run = DaggerRun(cfg, tmp_path / "run")
    assert [episode_length(run._rollout_env()), episode_length(make_env("track", horizon=15))] == [6, 15]
    with pytest.raises(IlkitError, match="rollout_steps must be >= 1"):
        flat_config(env="track", rollout_steps=0)


class Kill(Exception):
    pass


def test_resume_after_a_kill_mid_round_gives_the_same_rounds_and_no_duplicates(tmp_path):
    cfg = flat_config(env="track", demos=2, rounds=2, episodes_per_round=3, gate="auto", tau=0.05, **TINY)
    seen = []

    def kill_in_round_2(st):
        seen.append(st)
        if st["round"] == 2 and sum(s["round"] == 2 for s in seen) == 2:
            raise Kill

    root = tmp_path / "run"
    with pytest.raises(Kill):
        DaggerRun(cfg, root, on_rollout=kill_in_round_2).run()
    with open(root / "rounds.jsonl", "a") as f:
        f.write('{"round": 2, "tru')  # a torn line from a kill while committing
    assert len(DaggerRun.resume(root).finished_rounds()) == 2
    rows = DaggerRun.resume(root).run()
    assert [r["round"] for r in rows] == [0, 1, 2]
    lines = (root / "rounds.jsonl").read_text().splitlines()
    assert [json.loads(x)["round"] for x in lines] == [0, 1, 2]
    roll = Dataset(root / "rollouts")
    keys = [(m.tags["round"], m.tags["rollout_seed"]) for m in roll.episodes]
    assert len(keys) == len(set(keys)) == 6  # 2 rounds x 3 rollouts, the 2 committed before the kill not redone
    assert sum(len(m.tags["intervention_segments"]) for m in roll.episodes) > 0
    listed = [i for m in roll.episodes for i in m.tags["corrections"]]
    assert len(listed) == len(set(listed)) == len(Dataset(root / "corrections"))
    assert rows[-1]["correction_labels"] == sum(m.length for m in Dataset(root / "corrections").episodes)


def test_novelty_queries_after_a_kill_mid_round_are_those_of_an_unbroken_run(tmp_path):
    cfg = flat_config(env="track", demos=2, rounds=2, episodes_per_round=3, query="novelty:0.3", **TINY)
    DaggerRun(cfg, tmp_path / "whole").run()
    seen = []

    def kill_in_round_2(st):
        seen.append(st)
        if st["round"] == 2 and sum(s["round"] == 2 for s in seen) == 2:
            raise Kill

    with pytest.raises(Kill):
        DaggerRun(cfg, tmp_path / "broken", on_rollout=kill_in_round_2).run()
    DaggerRun.resume(tmp_path / "broken").run()
    whole, broken = (Dataset(tmp_path / d / "corrections") for d in ("whole", "broken"))
    assert [m.length for m in broken.episodes] == [m.length for m in whole.episodes] and len(whole) > 0
    # the resumed rollout runs alone, not batched with the two before it: equal up to float rounding
    np.testing.assert_allclose(broken.load_steps().obs, whole.load_steps().obs, atol=1e-6)


def test_human_gate_and_bad_options_fail_before_any_work(tmp_path):
    with pytest.raises(IlkitError, match="env 'track' has no teleop mapping"):
        DaggerRun(flat_config(env="track", gate="human", **{**TINY, "num_envs": 1}), tmp_path / "h")
    assert not (tmp_path / "h").exists()
    for bad in (dict(retrain="warm"), dict(gate="robot"), dict(beta="linear:-1"), dict(risk="sometimes")):
        with pytest.raises(IlkitError):
            flat_config(env="track", **bad)
    with pytest.raises(IlkitError, match="dagger.json"):
        DaggerRun.resume(tmp_path)


@pytest.mark.parametrize("bad, message", [
    (dict(policy="nope"), "unknown policy 'nope'"), (dict(policy="categorical"), "needs discrete actions"),
    (dict(execute="bogus"), "unknown executor"), (dict(chunk=0), "chunk must be >= 1"), (dict(steps=0), "steps and batch_size"),
    (dict(obs_dims=[9]), "obs_dims"), (dict(gate="auto", tau=-1.0), "gate.tau must be >= 0"), (dict(data="/nonexistent/d"), "no such directory"),
    (dict(init_run="/nonexistent/r"), "run /nonexistent/r: no such directory"),
])
def test_bad_settings_fail_before_the_run_directory_is_written(tmp_path, bad, message):
    with pytest.raises(IlkitError, match=message):
        DaggerRun(flat_config(env="track", **{**TINY, **bad}), tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_data_of_another_env_is_refused(tmp_path):
    from ilkit.collect import collect

    collect("fork", tmp_path / "fork", 1, seed=0)
    with pytest.raises(IlkitError, match="a dataset of env 'fork'.*not of 'track'"):
        DaggerRun(flat_config(env="track", data=str(tmp_path / "fork"), **TINY), tmp_path / "run")


@pytest.mark.parametrize("text, message", [
    ("{", "not valid JSON"), ("[]", "must hold a JSON object"), ('{"env": "track", "zzz": 1}', "unknown setting zzz"),
    ('{"env": "track", "rounds": "2"}', "rounds = '2' is not an integer"),
    ('{"env": "track", "env_kwargs": []}', "env_kwargs = \\[\\] is not a mapping"),
    ('{"env": "track", "obs_dims": [true]}', "policy.obs_dims\\[0\\] = True is not an integer"),
])
def test_a_damaged_dagger_json_is_one_line_on_resume(tmp_path, text, message):
    (tmp_path / "dagger.json").write_text(text)
    with pytest.raises(IlkitError, match=message):
        DaggerRun.resume(tmp_path)


def test_an_ensemble_init_run_is_a_one_line_error(tmp_path):
    from ilkit.algos import TrainConfig, train_ensemble
    from ilkit.collect import collect

    collect("track", tmp_path / "demos", 2, seed=0, env_kwargs={"horizon": 15})
    train_ensemble(Dataset(tmp_path / "demos"), "mse", TrainConfig(steps=5, batch_size=16, progress=False), 2,
                   tmp_path / "ens", hidden=8, depth=1)
    cfg = flat_config(env="track", data=str(tmp_path / "demos"), init_run=str(tmp_path / "ens"), rounds=1, **TINY)
    with pytest.raises(IlkitError, match="an ensemble; DAgger starts from a single policy"):
        DaggerRun(cfg, tmp_path / "run").run()


def test_risk_none_leaves_the_gate_only_the_action_deviation(tmp_path):
    from ilkit.envs.registry import env_spec

    tiny = {**TINY, "env_kwargs": {}}
    on = DaggerRun(flat_config(env="fork", gate="auto", **tiny), tmp_path / "on")
    off = DaggerRun(flat_config(env="fork", gate="auto", risk="none", **tiny), tmp_path / "off")
    assert on.risk is env_spec("fork").risk is not None
    assert off.risk is None


def test_gate_deviation_regret_reaches_the_rollout_gates_and_is_saved(tmp_path):
    # lunarlander's heuristic scores its four choices; no choice of a 20-step learner gives up 1e6 of
    # them, so the regret gate never takes over, where the action gate at the same tau does at once.
    tiny = {**TINY, "env_kwargs": {}, "eval_episodes": 1, "rollout_steps": 40}
    rows = {}
    for dev, tau in (("action", 0.3), ("regret", 1e6)):
        cfg = flat_config(env="lunarlander", policy="categorical", gate="auto", tau=tau, gate_deviation=dev, demos=1, rounds=1,
                           episodes_per_round=1, **tiny)
        run = DaggerRun(cfg, tmp_path / dev)
        assert (run.deviation is None) == (dev == "action")
        rows[dev] = run.run()
        assert json.loads((tmp_path / dev / "dagger.json").read_text())["gate"]["deviation"] == dev
    assert rows["action"][-1]["correction_labels"] > 0
    assert rows["regret"][-1]["correction_labels"] == rows["regret"][-1]["expert_steps"] == 0 and rows["regret"][-1]["rollout_steps"] == 40
    with pytest.raises(IlkitError, match="gate.deviation 'score': use action or regret"):
        flat_config(env="lunarlander", gate="auto", gate_deviation="score")
    for env, kw in (("track", TINY), ("lunarlander-continuous", tiny)):  # Box actions and no expert cost
        with pytest.raises(IlkitError, match="has no action_cost"):
            DaggerRun(flat_config(env=env, gate="auto", gate_deviation="regret", demos=1, **kw), tmp_path / "bad")


def test_gate_window_reaches_the_rollout_gates_and_is_saved(tmp_path):
    # A learner trained for 20 steps deviates by more than tau 0.01 from the start: window 1 takes over.
    # A window far longer than the 15-step episode never averages above 0.01 (steps before the episode
    # count as agreeing), so its gate never takes over and the round adds no labels.
    rows = {}
    for window in (1, 10_000):
        cfg = flat_config(env="track", gate="auto", tau=0.01, gate_window=window, demos=1, rounds=1, episodes_per_round=2, **TINY)
        rows[window] = DaggerRun(cfg, tmp_path / f"w{window}").run()
        assert json.loads((tmp_path / f"w{window}" / "dagger.json").read_text())["gate"]["window"] == window
    assert rows[1][-1]["correction_labels"] > 0 and rows[1][-1]["interventions"] >= 2
    assert rows[10_000][-1]["correction_labels"] == 0 and rows[10_000][-1]["interventions"] == 0
    with pytest.raises(IlkitError, match="gate.recover_steps and gate.window must be >= 1"):
        flat_config(env="track", gate="auto", gate_window=0)
    # the run builds its gate up front, so a bad hand-back fails before any demo is collected
    with pytest.raises(IlkitError, match="recover_steps and gate.window must be >= 1"):
        DaggerRun(flat_config(env="track", gate="auto", recover_steps=0, demos=1, rounds=1, **TINY), tmp_path / "bad")
    assert not (tmp_path / "bad" / "demos").exists()


def test_a_run_another_process_is_writing_is_refused_in_one_line(tmp_path, lock_holder):
    cfg = flat_config(env="track", demos=2, rounds=1, episodes_per_round=1, **TINY)
    holder = lock_holder(tmp_path / "run")
    with pytest.raises(IlkitError, match=rf"DAgger run .*run is in use by another process \(pid {holder.pid}\)"):
        DaggerRun(cfg, tmp_path / "run").run()
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == [".lock"]  # nothing written


def test_corrections_bring_the_learners_states_back_into_its_training_data(tmp_path):
    """Demos driven without noise, rollouts and evaluation with it: BC's states leave the demos' support (it
    never saw a lateral error), and one round of corrections at those states covers most of them."""
    from ilkit.algos.dagger.loop import SHIFT_KEYS
    from ilkit.collect import ensure_demos

    ensure_demos("track", tmp_path / "clean", 3, env_kwargs={"horizon": 100})
    cfg = from_dict(DaggerConfig, {"env": "track", "data": str(tmp_path / "clean"), "rounds": 1, "per_round": 4, "eval_episodes": 4,
                                   "num_envs": 4, "env_kwargs": {"horizon": 100, "noise": 0.3}, "policy": {"hidden": 32, "depth": 1},
                                   "train": {"steps": 300, "batch_size": 64}})
    rows = DaggerRun(cfg, tmp_path / "run").run()
    assert all(k in r for r in rows for k in SHIFT_KEYS)
    bc, dagger = rows[0]["out_of_support_fraction"], rows[1]["out_of_support_fraction"]
    assert bc > 0.5 and dagger < bc / 2, (bc, dagger)
    assert rows[0]["distance_q90"] > rows[1]["distance_q90"]
