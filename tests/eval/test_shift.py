"""``ilkit eval --shift``: the report over rollouts, and the command's JSON keys on a tiny fork run."""

import json
from types import SimpleNamespace

import numpy as np
from typer.testing import CliRunner

from ilkit.cli import app
from ilkit.data.support import Support
from ilkit.eval.shift import shift_report


def test_report_counts_exits_of_failed_episodes_only():
    obs = np.c_[np.linspace(0, 1, 50), np.zeros(50)].astype(np.float32)
    support = Support.fit(np.tile(obs, (4, 1)) + np.random.default_rng(0).normal(0, 0.01, (200, 2)), np.repeat(np.arange(4), 50))
    stay = SimpleNamespace(obs=obs, seed=1, success=True)
    leave = obs.copy()
    leave[30:, 1] = 5.0  # leaves the road at step 30
    fail = SimpleNamespace(obs=leave, seed=2, success=False)
    rep, dists = shift_report(support, [stay, fail])
    assert rep.first_exit_step_median == 30.0 and rep.failed_left_support == 1.0
    assert rep.out_of_support_fraction == (dists[1] > support.threshold).sum() / 100
    assert set(rep.distance_quantiles) == {"q50", "q90", "q99"} and rep.per_episode[0]["first_exit"] is None


def test_eval_shift_json(tmp_path):
    import ilkit

    demos = ilkit.collect.ensure_demos("fork", tmp_path / "demos", 4)
    ilkit.train(demos, tmp_path / "run", policy="mse", steps=20, batch_size=32)
    plot = tmp_path / "shift.png"
    res = CliRunner().invoke(app, ["eval", str(tmp_path / "run"), "--episodes", "3", "--shift", "--set", f"shift_plot={plot}", "--json"])
    assert res.exit_code == 0, res.output
    row = json.loads(res.output.strip().splitlines()[-1])
    assert 0 <= row["out_of_support_fraction"] <= 1 and set(row["distance_quantiles"]) == {"q50", "q90", "q99"}
    assert "first_exit_step_median" in row and plot.stat().st_size > 0
