"""The analysis scripts under scripts/ run on a small policy (they are not part of the package)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from ilkit.algos import TrainConfig, train_on_dataset

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_trace_failures_reports_gaps_and_gate_onsets(fork_dataset, tmp_path, monkeypatch, capsys):
    script = load_script("trace_failures")
    run = tmp_path / "run"
    policy, _ = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=20, batch_size=32, progress=False), run, hidden=16, depth=1)
    won, gaps, dists = script.trace(policy, "fork", 0, 25)
    assert not won and len(gaps) == 25 and dists == []  # 25 steps do not reach the end of the road; fork has no object
    assert np.all(gaps >= 0) and np.all(np.isfinite(gaps))
    monkeypatch.setattr(sys, "argv", ["trace_failures", str(run), "--env", "fork", "--seed", "0", "--episodes", "2",
                                      "--max-steps", "25", "--windows", "1,5"])
    script.main()
    out = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in out] == ["lost seed 0", "lost seed 1", "window  1, lost episodes  2", "window  5, lost episodes  2"]
    assert f"{np.mean(gaps > 1):.2f} of steps" in out[0]


def test_probe_novelty_measures_rollout_states_against_the_training_states(fork_dataset, tmp_path, monkeypatch, capsys):
    from ilkit.algos.queries import NoveltyCover

    script = load_script("probe_novelty")
    run = tmp_path / "run"
    policy, _ = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=20, batch_size=32, progress=False), run, hidden=16, depth=1)
    known = fork_dataset.load_episode(0).obs
    won, visited = script.rollout(policy, "fork", 0, 25, {"max_steps": 20})  # the env's own limit, an --env-kwargs option, ends it first
    assert not won and visited.shape == (20, known.shape[1]) and np.array_equal(visited[0], known[0])  # demo 0's own start
    cover = NoveltyCover(policy, known, 0.0)
    z, k = cover.read(visited), cover.known
    d = np.sqrt(((z[:, None, :] - k[None, :, :]) ** 2).sum(-1).min(1))
    monkeypatch.setattr(sys, "argv", ["probe_novelty", str(run), "--env", "fork", "--demos", str(fork_dataset.root), "--demo-episodes",
                                      "1", "--seed", "0", "--episodes", "2", "--max-steps", "25", "--radii", "0,1e9", "--slices", "x:0:1",
                                      "--env-kwargs", "max_steps=20"])
    script.main()
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{len(known)} training states" and len(out) == 3
    assert out[1].startswith("seed 0 lost  20 steps: ")
    assert f"distance median {np.median(d):.2f}, p90 {np.percentile(d, 90):.2f}, max {d.max():.2f}" in out[1]
    assert f"> 0: {int(np.argmax(d > 0))}, > 1e+09: never; first state 0.00; first state's x 0.00" in out[1]
    assert "first step > 0: 0," in out[2]  # seed 1 starts where demo 0 did not


def small_run(root: Path, **kw):
    """Rows of a finished 1-round DAgger run on a short track, two training seeds per round."""
    from ilkit.algos.dagger import DaggerConfig, DaggerRun

    cfg = DaggerConfig(env="track", demos=2, rounds=1, episodes_per_round=2, train_seeds=2, steps=20, batch_size=32, hidden=16,
                       depth=1, num_envs=4, env_kwargs={"horizon": 15}, **kw)
    return DaggerRun(cfg, root).run()


def test_probe_run_disagreement_scores_a_runs_rollout_states(tmp_path, monkeypatch, capsys):
    script = load_script("probe_run_disagreement")
    rows = small_run(tmp_path / "run", eval_episodes=2)
    s = script.score(tmp_path / "run", 0, 0.3, [0.0, 1e9])
    assert s["states"] == rows[1]["rollout_steps"] == 30
    assert s["asks"] == {0.0: 1.0, 1e9: 0.0} and s["covers"][1e9] == 0.0  # two fresh fits disagree somewhere at every state
    assert s["wrong"] == rows[1]["rollout_disagreement"]  # the run's own count of steps where the learner was off by tau
    monkeypatch.setattr(sys, "argv", ["probe_run_disagreement", str(tmp_path / "run"), "--rounds", "0", "--thresholds", "0.0"])
    script.main()
    assert s["covers"][0.0] == (1.0 if s["wrong"] > 0 else 0.0)  # asking everywhere covers every mistake
    assert capsys.readouterr().out.splitlines()[1] == f"  Q=0.0: asks 1.00, covers {s['covers'][0.0]:.2f} of mistakes"


def test_probe_retrain_steps_reproduces_a_round_and_leaves_the_run_alone(tmp_path, monkeypatch):
    from ilkit.algos.dagger import DaggerRun

    script = load_script("probe_retrain_steps")
    rows = small_run(tmp_path / "run", gate="auto", eval_episodes=3)
    weights = (tmp_path / "run" / "round_001" / "model.safetensors").read_bytes()
    same = script.retrain(tmp_path / "run", 1, 20, tmp_path / "out")  # the run's own steps: the run's own row
    assert same["success_rates"] == rows[1]["success_rates"] and same["expert_labels"] == rows[1]["expert_labels"]
    assert same["mean_return"] == pytest.approx(rows[1]["mean_return"])  # same weights, to the digit
    assert (tmp_path / "out" / "round_001_steps_20" / "round_001" / "train_seed_1").is_dir()
    longer = script.retrain(tmp_path / "run", 0, 60, tmp_path / "out")
    assert longer["expert_labels"] == rows[0]["expert_labels"] and len(longer["success_rates"]) == 2
    assert (tmp_path / "run" / "round_001" / "model.safetensors").read_bytes() == weights
    assert len(DaggerRun.resume(tmp_path / "run").finished_rounds()) == 2
    with pytest.raises(SystemExit, match="round 2 is not a finished round"):
        script.retrain(tmp_path / "run", 2, 20, tmp_path / "out")
    monkeypatch.setattr(sys, "argv", ["probe_retrain_steps", str(tmp_path / "run"), "--steps", "20", "--out", str(tmp_path / "run")])
    with pytest.raises(SystemExit, match="must not be the run directory"):
        script.main()


def test_probe_determinism_redoes_a_round_as_the_run_kept_it(tmp_path, monkeypatch, capsys):
    script = load_script("probe_determinism")
    small_run(tmp_path / "run", gate="auto", eval_episodes=2)
    kept = {p: p.read_bytes() for p in (tmp_path / "run").rglob("*") if p.is_file()}
    res = script.probe(tmp_path / "run", 1, tmp_path / "out", warm=1)  # after other work in this process too
    assert res["rollouts_same"] == [True, True] and res["weights_same"] and res["kept_md5"] == res["redo_md5"]
    assert {p: p.read_bytes() for p in (tmp_path / "run").rglob("*") if p.is_file()} == kept  # the run is only read
    # another round-0 policy drives other rollouts; the kept data still trains the kept weights
    round0 = tmp_path / "run" / "round_000" / "model.safetensors"
    round0.write_bytes((tmp_path / "run" / "round_001" / "model.safetensors").read_bytes())
    other = script.probe(tmp_path / "run", 1, tmp_path / "out2")
    assert not all(other["rollouts_same"]) and other["weights_same"]
    with pytest.raises(SystemExit, match="round 2 is not a finished round"):
        script.probe(tmp_path / "run", 2, tmp_path / "out3")
    monkeypatch.setattr(sys, "argv", ["probe_determinism", str(tmp_path / "run"), "--round", "1", "--out", str(tmp_path / "run")])
    with pytest.raises(SystemExit, match="must not be the run directory"):
        script.main()
    threads = torch.get_num_threads()  # --threads sets it for the whole process: keep this one's
    monkeypatch.setattr(sys, "argv", ["probe_determinism", str(tmp_path / "run"), "--round", "1", "--out", str(tmp_path / "o4"),
                                      "--threads", str(threads)])
    script.main()
    assert json.loads(capsys.readouterr().out)["torch_threads"] == threads


def test_probe_regret_scores_each_rollout_state_by_the_experts_own_scores(tmp_path, monkeypatch, capsys):
    from ilkit.algos.dagger import DaggerConfig, DaggerRun

    script = load_script("probe_regret")
    cfg = DaggerConfig(env="lunarlander", policy="categorical", gate="auto", demos=1, rounds=1, episodes_per_round=1, rollout_steps=40,
                       steps=20, batch_size=32, hidden=16, depth=1, eval_episodes=1, num_envs=1)
    row = DaggerRun(cfg, tmp_path / "run").run()[1]
    [r] = script.rounds_table(tmp_path / "run", [-1.0, 0.0, 1e6])
    assert r["round"] == 1 and r["states"] == row["rollout_steps"] == 40 and r["expert_steps"] == row["expert_steps"] > 0
    assert r["differ"] == row["rollout_disagreement"] > 0  # the action gate's tau 0.3 counts every differing choice
    assert r["regret_above"][-1.0] == 1.0 and r["regret_above"][1e6] == 0.0
    assert r["regret_above"][0.0] == r["differ"]  # the expert's choice is its scores' argmax: every differing choice loses some
    monkeypatch.setattr(sys, "argv", ["probe_regret", str(tmp_path / "run"), "--taus", "0.05"])
    script.main()
    assert capsys.readouterr().out.splitlines()[0] == "round  states  differ  regret>0.05  expert_steps"


def test_probe_episode_noise_holds_a_sampling_heads_draw_for_an_episode():
    from ilkit.data.normalizer import Normalizer
    from ilkit.execute.controller import Controller
    from ilkit.execute.rollout import PolicyAgent
    from ilkit.policies.config import PolicyConfig
    from ilkit.policies.policy import build_policy

    script = load_script("probe_episode_noise")
    rng = np.random.default_rng(0)
    norm = Normalizer.fit({"observation.state": rng.normal(size=(50, 3)), "action": rng.normal(size=(50, 1))},
                          {"observation.state": "mean_std", "action": "min_max"})
    torch.manual_seed(0)
    policy = build_policy(PolicyConfig(head="mdn", obs_shape=(3,), hidden=16, depth=1), norm)
    obs, live = np.zeros((2, 3), np.float32), np.ones(2, dtype=bool)

    def episode(agent, seeds):
        for slot, s in enumerate(seeds):
            agent.reset(slot, s)
        return np.stack([agent.act(obs, live) for _ in range(3)])  # (3 steps, 2 envs, 1)

    with script.held_noise():
        agent = PolicyAgent(policy, 2, seed=0)
        held = episode(agent, [5, 6])
        again = episode(agent, [6, 5])
    assert np.all(held == held[0])  # the same state, the same draw: the same action at every step
    assert held[0, 0, 0] != held[0, 1, 0] and np.array_equal(again[0], held[0][::-1])  # the draw follows the episode's seed
    plain = episode(PolicyAgent(policy, 2, seed=0), [5, 6])
    assert Controller.act is not script._act and not np.all(plain == plain[0])  # undone after: a fresh draw per step


def test_probe_ensemble_eval_scores_a_rounds_members_and_their_mean(tmp_path, monkeypatch, capsys):
    from ilkit.data import Dataset

    script = load_script("probe_ensemble_eval")
    rows = small_run(tmp_path / "run", eval_episodes=3)
    monkeypatch.setattr(sys, "argv", ["probe_ensemble_eval", "run", str(tmp_path / "run"), "--rounds", "1", "--episodes", "3"])
    script.main()
    [out] = [json.loads(s) for s in capsys.readouterr().out.splitlines()]
    assert out["point"] == "round 1" and out["expert_labels"] == rows[1]["expert_labels"]
    assert out["members"] == rows[1]["success_rates"]  # the run's own evaluation episodes, member by member
    assert 0.0 <= out["ensemble"] <= 1.0 and out["lost_by_ensemble"] == len(out["ensemble_lost"]) == round(3 * (1 - out["ensemble"]))
    lost = [set(x) for x in out["members_lost"]]
    assert out["lost_by_any"] == len(lost[0] | lost[1]) >= out["lost_by_all"] == len(lost[0] & lost[1])
    assert [len(x) for x in lost] == [round(3 * (1 - r)) for r in out["members"]]
    monkeypatch.setattr(sys, "argv", ["probe_ensemble_eval", "bc", "fork", "--demos", "1,2", "--data-seed", "0", "--train-seeds", "2",
                                      "--steps", "10", "--hidden", "16", "--depth", "1", "--work", str(tmp_path / "bc"), "--episodes", "2"])
    script.main()
    bc = [json.loads(s) for s in capsys.readouterr().out.splitlines()]
    lengths = [e.length for e in Dataset(tmp_path / "bc" / "demos").episodes]
    assert [b["point"] for b in bc] == ["bc 1 demos", "bc 2 demos"] and [b["expert_labels"] for b in bc] == [lengths[0], sum(lengths)]
    assert all(len(b["members"]) == 2 for b in bc)


def test_plot_curves_overlays_outputs_and_finds_each_first_point(tmp_path, capsys):
    script = load_script("plot_curves")

    def row(method, labels, success, sampler="uniform"):
        return {"env": "fork", "method": method, "sampler": sampler, "expert_labels": labels, "success_rate": success,
                "mean_return": 0.0, "expert_success_rate": 1.0}

    def bench(*rows):
        return json.dumps({"bench": "dagger", "config": {}, "seeds": [0], "rows": list(rows)})

    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text("progress line\n" + bench(row("hg-dagger", 50, 0.5), row("hg-dagger", 80, 0.96),
                                           row("hg-dagger", 70, 0.99, "balanced:0.5")) + "\n")
    b.write_text(bench(row("bc", 100, 0.9), row("bc", 300, 0.95), row("dagger", 90, 0.2)))
    firsts = script.main([str(tmp_path / "f.png"), f"gate={a}:hg-dagger", f"gate balanced={a}:hg-dagger:balanced:0.5",
                          f"plain={b}:dagger", f"BC={b}:bc", "--half-bc", str(b)])
    assert firsts == [("gate", 80), ("gate balanced", 70), ("plain", None), ("BC", 300)]
    assert (tmp_path / "f.png").stat().st_size > 0
    assert capsys.readouterr().out.splitlines()[2] == "plain: never at 95% of the expert"
    with pytest.raises(SystemExit, match="has no rows with method 'mdn'"):
        script.main([str(tmp_path / "g.png"), f"x={a}:mdn"])
    with pytest.raises(SystemExit, match="is not LABEL=FILE:METHOD"):
        script.main([str(tmp_path / "g.png"), str(a)])
    c = tmp_path / "c.json"
    c.write_text(bench(row("bc", 100, 0.9)))
    with pytest.raises(SystemExit, match="never reaches 95%"):
        script.main([str(tmp_path / "g.png"), f"x={a}:hg-dagger", "--half-bc", str(c)])
    with pytest.raises(SystemExit, match="cannot read"):
        script.main([str(tmp_path / "g.png"), f"x={tmp_path / 'missing.json'}:bc"])
