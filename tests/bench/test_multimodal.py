"""``ilkit bench multimodal`` on tiny data: rows, files, targets logic, and the CLI's JSON line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ilkit.bench.multimodal import MultimodalConfig, check_targets, run_multimodal
from ilkit.envs import fork
from ilkit.envs.experts import ForkExpert
from ilkit.envs.fork import ForkEnv
from ilkit.errors import IlkitError
from ilkit.eval.plots import fork_decision_actions, fork_decision_state

KEYS = {"policy", "env", "success_rate", "collision_rate", "left_fraction", "right_fraction", "ms_per_decision",
        "train_seconds", "params", "head_kwargs"}


def test_decision_state_is_where_the_expert_swerves(fork_dataset):
    state = fork_decision_state()
    assert state.shape == (6,) and ForkExpert.DECIDE - 0.1 < state[5] < ForkExpert.DECIDE
    assert state[0] == state[2] == state[4] == 0.0  # centre line, straight, obstacle dead ahead: no side favoured
    actions = fork_decision_actions(fork_dataset)
    assert len(actions) == len(fork_dataset)
    assert np.all(np.abs(actions) > 0.8)  # full steering, one way or the other
    assert (actions < 0).any() and (actions > 0).any()
    # The expert itself: full steering to either side at this state, straight one step earlier, so the
    # figure shows the split, not the approach before it or a swerve already under way.
    expert = ForkExpert(ForkEnv(), noise=0.0)
    earlier = state + np.array([0, -1, 0, 0, 0, 1], np.float32) * fork.SPEED * fork.DT
    for side in (-1.0, 1.0):
        expert.side = side
        assert expert.steering(state) == side and abs(expert.steering(earlier)) < 0.05


def test_run_writes_rows_figures_and_results(tmp_path):
    cfg = MultimodalConfig(demos=3, steps=3, batch_size=16, hidden=16, depth=1, episodes=2, heads=("mse", "mdn", "categorical"),
                           head_kwargs={"mdn": {"components": 3}})
    result = run_multimodal(tmp_path, cfg, log=lambda m: None)
    rows = {r["policy"]: r for r in result["rows"]}
    assert rows["mdn"]["head_kwargs"] == {"components": 3} and rows["mse"]["head_kwargs"] == {}
    assert json.loads((tmp_path / "run-mdn" / "config.json").read_text())["policy"]["head_kwargs"] == {"components": 3}
    assert set(rows) == {"expert", "mse", "mdn", "categorical"}
    assert all(set(r) == KEYS for r in result["rows"])
    assert rows["categorical"]["env"] == "fork-discrete" and rows["mdn"]["env"] == "fork"
    assert rows["mdn"]["params"] > 0 and rows["mdn"]["ms_per_decision"] > 0
    assert rows["expert"]["success_rate"] == 1.0
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["rows"] == json.loads(json.dumps(result["rows"]))
    assert (tmp_path / "fork_histograms.png").stat().st_size > 0 and (tmp_path / "fork_rollouts.png").stat().st_size > 0


def test_targets_pass_and_fail():
    good = {"success_rate": 0.97, "left_fraction": 0.45, "right_fraction": 0.55}
    lopsided = {"success_rate": 1.0, "left_fraction": 0.8, "right_fraction": 0.2}
    rows = [{"policy": "mdn", **good}, {"policy": "flow", **lopsided}, {"policy": "mse", "collision_rate": 0.4}]
    t = {x["target"].split(":")[0]: x["passed"] for x in check_targets(rows)}
    assert t == {"mdn": True, "flow": False, "mse": True}


def test_unknown_head_is_an_error():
    with pytest.raises(IlkitError, match="unknown head"):
        MultimodalConfig(heads=("nope",))
    with pytest.raises(IlkitError, match="unknown head"):
        MultimodalConfig(heads=("mse",), head_kwargs={"arr": {"bins": 64}})
    assert MultimodalConfig().head_kwargs == {}  # every head runs with its own defaults unless asked


def test_cli_json_last_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "ilkit.cli", "bench", "multimodal", "--out", str(tmp_path), "--heads", "flow",
                           "--demos", "2", "--steps", "2", "--episodes", "2", "--chunk", "2", "--head-kwargs", "flow:integrator=midpoint", "--json"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["bench"] == "multimodal" and [r["policy"] for r in out["rows"]] == ["expert", "flow"]
    assert any("flow" in t["target"] for t in out["targets"])
    assert out["rows"][1]["head_kwargs"] == {"integrator": "midpoint"}
