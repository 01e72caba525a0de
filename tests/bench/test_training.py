"""``ilkit bench training`` end to end, tiny: two heads, the loader and one quality ladder on fork."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from ilkit.bench.training import TrainingBenchConfig, loader_row, synthetic_steps
from ilkit.cli import app
from ilkit.errors import IlkitError


def tiny(tmp_path, success: float) -> list[str]:
    quality = {"env": "fork", "head": "mse", "demos": 3, "chunk": 4, "hidden": 16, "depth": 1, "success": success,
               "budgets": [2, 40], "episodes": 4}
    return ["--heads", "mse,categorical", "--set", "chunks=[1,4]", "--set", "hidden=16", "--set", "depth=1", "--set", "batch=8",
            "--set", "steps=3", "--set", "warmup=1", "--set", "loader_steps=500", "--set", "loader_batches=3",
            "--set", f"quality=[{json.dumps(quality)}]", "--set", f"out={tmp_path}"]


def test_rows_of_every_part_and_a_ladder_that_stops_when_reached(tmp_path):
    res = CliRunner().invoke(app, ["bench", "training", *tiny(tmp_path, 0.5), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output.strip().splitlines()[-1])
    rows = out["rows"]
    heads = [(r["policy"], r["chunk"]) for r in rows if r["part"] == "heads"]
    assert heads == [("mse", 1), ("mse", 4), ("categorical", 1), ("categorical", 4), ("mse (reference size)", 1)]
    assert all(r["samples_per_s"] > 0 and r["params"] > 0 for r in rows if r["part"] == "heads")
    assert [r["batch"] for r in rows if r["part"] == "heads"][-1] == 32  # the reference row keeps imitation's batch
    assert [(r["chunk"], r["n_obs"]) for r in rows if r["part"] == "loader"] == [(1, 1), (1, 2), (4, 1), (4, 2)]
    quality = [r for r in rows if r["part"] == "quality"]
    assert [r["steps"] for r in quality] in ([2], [2, 40]) and quality[0]["success_rate"] >= 0
    reached = [r for r in quality if r["reached"]]
    assert out["quality"][0]["steps"] == (reached[0]["steps"] if reached else None)
    assert out["loader_target"]["status"] in ("PASS", "FAIL") and out["wall_seconds"] > 0


@pytest.mark.parametrize("successes, tried, steps", [([0.5, 0.9, 1.0], [10, 20], 20), ([0.1, 0.2, 0.3], [10, 20, 30], None)])
def test_the_ladder_stops_at_the_first_budget_that_reaches_the_target(tmp_path, monkeypatch, successes, tried, steps):
    import ilkit.eval
    from ilkit.bench import training

    rates = iter(successes)

    class Report:
        def __init__(self):
            self.success_rate = next(rates)

    monkeypatch.setattr(ilkit.eval, "evaluate_policy", lambda *a, **k: (Report(), []))
    cfg = TrainingBenchConfig(heads=[], reference={}, loader_steps=300, loader_batches=1, batch=8, out=tmp_path,
                              quality=[{"env": "fork", "head": "mse", "demos": 2, "chunk": 1, "hidden": 8, "depth": 1,
                                        "success": 0.9, "budgets": [10, 20, 30], "episodes": 2}])
    rows, summary = training.run_training(cfg)
    quality = [r for r in rows if r["part"] == "quality"]
    assert [r["steps"] for r in quality] == tried and [r["reached"] for r in quality] == [False] * (len(tried) - 1) + [steps is not None]
    assert summary["quality"][0]["steps"] == steps
    assert all(b["seconds_to_quality"] > a["seconds_to_quality"] for a, b in zip(quality, quality[1:]))  # the time adds up
    text = training.render_text(rows, summary)
    assert ("not reached" in text) == (steps is None)


def test_the_loader_gathers_every_window_it_counts():
    cfg = TrainingBenchConfig(loader_steps=1000, loader_batches=4, batch=16)
    row = loader_row(cfg, 4, 2)
    assert row["windows_per_s"] > 0 and row["us_per_batch"] > 0
    steps = synthetic_steps(450, 200, 3, 2, None, 0)
    assert [m.length for m in steps.metas] == [200, 200, 50] and steps.episode[-1] == 2 and steps.obs.shape == (450, 3)
    assert synthetic_steps(10, 5, 3, 2, 4, 0).action.shape == (10, 1)  # discrete actions, one column


@pytest.mark.parametrize("kwargs, message", [({"heads": ["nope"]}, "head 'nope' is not one of"),
                                             ({"chunks": [0]}, "chunks and loader_n_obs"),
                                             ({"quality": [{"budgets": [500, 100]}]}, "budgets for fork must ascend"),
                                             ({"quality": [{"success": 1.5}]}, "success in (0, 1]"),
                                             ({"batch": 0}, "batch must be >= 1")])
def test_config_errors_are_one_line(kwargs, message):
    with pytest.raises(IlkitError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[").replace("]", r"\]")):
        TrainingBenchConfig(**kwargs)
