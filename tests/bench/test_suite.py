import json

import pytest
from typer.testing import CliRunner

from ilkit.algos.bc import TrainConfig
from ilkit.bench.suite import METAWORLD_TASKS, SuiteConfig, run_task, targets
from ilkit.cli import app
from ilkit.errors import IlkitError
from ilkit.policies.config import PolicySpec

ROW_KEYS = {"env", "policy", "demos", "success_rate", "mean_return", "expert_success_rate", "expert_mean_return",
            "train_seconds", "eval_episodes"}


def row(env, demos, success=1.0, ret=100.0, expert_ret=100.0, seconds=10.0):
    return {"env": env, "demos": demos, "success_rate": success, "mean_return": ret, "expert_mean_return": expert_ret,
            "return_ratio": ret / expert_ret, "train_seconds": seconds}


def test_targets_pass_fail_and_not_measured():
    good = [row(t, 10, success=0.92) for t in METAWORLD_TASKS]
    assert targets(good)[0]["result"] == "pass"
    assert targets([{**r, "success_rate": 0.85} for r in good])[0]["result"] == "fail"
    assert targets([{**good[0], "train_seconds": 601.0}] + good[1:])[0]["result"] == "fail"  # over 10 minutes
    assert targets(good[:2])[0]["result"].startswith("not measured")  # not all five tasks
    assert targets([row(t, 50) for t in METAWORLD_TASKS])[0]["result"].startswith("not measured")  # the target is at 10 demos
    lunar = targets([row("lunarlander", 50, ret=190.0, expert_ret=200.0)])[0]
    assert lunar["result"] == "pass" and "0.950" in lunar["measured"]
    assert targets([row("lunarlander", 50, ret=189.0, expert_ret=200.0)])[0]["result"] == "fail"
    assert targets([row("lunarlander", 20, ret=200.0, expert_ret=200.0)])[0]["result"].startswith("not measured")


def test_cli_suite_runs_small_and_prints_json_last(tmp_path):
    args = ["bench", "suite", "--tasks", "lunarlander-continuous", "--demos", "2", "--steps", "20", "--episodes", "2",
            "--hidden", "32", "--depth", "1", "--ensemble", "2", "--out", str(tmp_path), "--json"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert out["bench"] == "suite" and len(out["rows"]) == 1
    r = out["rows"][0]
    assert ROW_KEYS <= set(r) and r["env"] == "lunarlander-continuous" and r["demos"] == 2 and r["eval_episodes"] == 2
    assert r["expert_success_rate"] == 1.0 and r["train_seconds"] > 0 and r["ensemble"] == 2
    assert len(list(tmp_path.glob("lunarlander-continuous/run-*-e2/member-*"))) == 2
    assert out["targets"][0]["result"].startswith("not measured")


def test_suite_needs_a_registered_head_for_the_action_type(tmp_path):
    with pytest.raises(IlkitError, match="bench suite: unknown policy 'nope'"):  # the config refuses it, before any task runs
        SuiteConfig(tasks=["lunarlander"], discrete_policy="nope", out=str(tmp_path))
    with pytest.raises(IlkitError, match="policy 'categorical' needs discrete actions, not continuous ones"):
        SuiteConfig(tasks=["lunarlander"], policy=PolicySpec(head="categorical"), out=str(tmp_path))
    assert not (tmp_path / "lunarlander").exists(), "nothing is collected before the check"


def test_metaworld_relative_view_collects_trains_and_evaluates_under_it(tmp_path):
    from ilkit.data import Dataset
    from ilkit.envs.metaworld import RELATIVE_POLICY_DIMS
    from ilkit.policies.checkpoint import read_config

    cfg = SuiteConfig(tasks=["metaworld/reach-v3"], demos=1, train=TrainConfig(steps=5), episodes=1,
                      policy=PolicySpec(hidden=16, depth=1), metaworld_obs="relative", out=str(tmp_path))
    r = run_task("metaworld/reach-v3", cfg)
    assert r["observation"] == "relative" and r["expert_success_rate"] == 1.0
    demos = Dataset(tmp_path / "metaworld-reach-v3" / "demos-obs-relative")
    assert demos.info.obs.shape == (48,) and demos.info.extra["env_kwargs"] == {"obs": "relative"}
    (run,) = (tmp_path / "metaworld-reach-v3").glob("run-*-relative")
    saved = read_config(run)
    assert saved["policy"]["obs_dims"] == list(RELATIVE_POLICY_DIMS)
    assert saved["dataset"]["env_kwargs"] == {"obs": "relative"}, "ilkit eval RUN gets the same env"
    with pytest.raises(IlkitError, match="--metaworld-obs must be one of full, relative, got 'abs'"):
        SuiteConfig(metaworld_obs="abs")
