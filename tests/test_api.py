"""The Python API (``ilkit.api``, re-exported by ``import ilkit``): settings reach the right part of each
command's config, bad ones are one line, and train / evaluate / dagger do what their commands do."""

import json

import pytest

import ilkit
from ilkit.algos.bc import BCConfig, EnsembleConfig, TrainConfig
from ilkit.algos.dagger import DaggerConfig
from ilkit.policies import PolicySpec
from ilkit.api import configure
from ilkit.errors import IlkitError


def test_settings_reach_their_part_and_the_top_level_wins():
    cfg = configure(BCConfig, None, {"policy": "mdn", "chunk": 8, "steps": 5, "batch_size": 4, "seed": 3, "members": 2}, "t",
                    {"policy": PolicySpec, "train": TrainConfig, "ensemble": EnsembleConfig})
    assert (cfg.policy.head, cfg.policy.chunk, cfg.train.steps, cfg.train.batch_size, cfg.train.seed, cfg.ensemble.members) == \
        ("mdn", 8, 5, 4, 3, 2)
    base = DaggerConfig(rounds=7)
    d = configure(DaggerConfig, base, {"seed": 4, "steps": 9, "gate": {"kind": "auto", "tau": 0.2}}, "d",
                  {"policy": PolicySpec, "train": TrainConfig})
    assert (d.seed, d.train.seed, d.train.steps, d.rounds, d.gate.kind, d.gate.tau) == (4, base.train.seed, 9, 7, "auto", 0.2)


@pytest.mark.parametrize("settings, message", [
    ({"batch": 64}, "unknown setting batch"),
    ({"steps": 0}, "steps and batch_size must be >= 1"),
    ({"policy": "nonsense"}, "unknown policy 'nonsense'"),
])
def test_bad_settings_are_one_line(fork_dataset, settings, message):
    with pytest.raises(IlkitError, match=message) as e:
        ilkit.train(fork_dataset, **settings)
    assert "\n" not in str(e.value)


def test_train_saves_a_run_that_evaluate_and_load_policy_read(fork_dataset, tmp_path):
    policy, result = ilkit.train(fork_dataset, tmp_path / "run", policy="mse", steps=3, batch_size=8, progress=False)
    assert len(result.losses) == 3
    saved = json.loads((tmp_path / "run" / "train.json").read_text())
    assert saved["train"]["steps"] == 3 and saved["policy"]["head"] == "mse", "the resolved config, as ilkit train saves it"
    assert ilkit.load_policy(tmp_path / "run").config.head == "mse"
    report, episodes = ilkit.evaluate(tmp_path / "run", episodes=2, seed=5)  # the training env, from the run
    assert (report.env, report.agent, report.seed, [e.seed for e in episodes]) == ("fork", "policy:mse", 5, [5, 6])
    same, _ = ilkit.evaluate(policy, "fork", episodes=2, seed=5)
    assert same.mean_return == pytest.approx(report.mean_return), "a loaded policy and its run directory evaluate alike"
    with pytest.raises(IlkitError, match="already exists and is not empty"):
        ilkit.train(fork_dataset, tmp_path / "run", steps=3)
    with pytest.raises(IlkitError, match="either a RUN directory or --expert"):
        ilkit.evaluate(tmp_path / "run", "fork", expert="scripted")


def test_evaluate_the_expert_and_a_short_dagger_run(tmp_path):
    expert, episodes = ilkit.evaluate(env="fork", expert="scripted", episodes=2, render_episodes=1)
    assert expert.success_rate == 1.0 and episodes[0].frames and not episodes[1].frames
    rows = ilkit.dagger("fork", tmp_path / "dg", rounds=1, demos=2, per_round=1, eval_episodes=2, num_envs=1,
                        train={"steps": 3, "batch_size": 8, "progress": False})
    assert [r["round"] for r in rows] == [0, 1] and (tmp_path / "dg" / "dagger.json").is_file()
    with pytest.raises(IlkitError, match="already holds a DAgger run"):
        ilkit.dagger("fork", tmp_path / "dg", rounds=1)
