"""``ilkit bench speed`` end to end, tiny: two heads, chunk 2, batch 1 and 3, small networks."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from ilkit.bench.speed import COLUMNS, SpeedConfig, count_flops, make_policy
from ilkit.cli import app
from ilkit.errors import IlkitError

TINY = ["--heads", "mse,flow", "--set", "chunks=[2]", "--set", "batches=[1,3]", "--set", "steps=[1,3]", "--set", "obs_dim=5",
        "--set", "action_dim=2", "--set", "hidden=16", "--set", "depth=1", "--set", "repeats=3", "--set", "matmul_size=128",
        "--set", "target.hidden=16", "--set", "target.depth=1", "--set", "target.chunk=2", "--set", "target.steps=2",
        "--set", "target.max_ms=100000"]


def test_bench_speed_rows_targets_and_lerobot_skip(tmp_path):
    missing = tmp_path / "no-venv" / "python"
    res = CliRunner().invoke(app, ["bench", "speed", *TINY, "--set", f"lerobot_python={missing}", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output.strip().splitlines()[-1])
    rows = out["rows"]
    assert all(set(COLUMNS) <= set(r) for r in rows)
    keys = [(r["policy"], r["batch"], r["steps"]) for r in rows]
    assert keys == [("mse", 1, None), ("mse", 3, None), ("flow", 1, 1), ("flow", 1, 3), ("flow", 3, 1), ("flow", 3, 3),
                    ("flow (1x16)", 1, 2)]
    assert all(r["system"] == "ilkit" and r["chunk"] == 2 for r in rows)
    for r in rows:
        assert r["ms_per_decision"] > 0 and r["ms_per_step"] == pytest.approx(r["ms_per_decision"] / 2, rel=1e-3, abs=1e-4)
        assert r["params"] > 0 and r["flops"] > 0 and r["flop_bound_ratio"] > 0
    flow = {(r["batch"], r["steps"]): r["flops"] for r in rows if r["policy"] == "flow"}
    assert flow[(1, 3)] > flow[(1, 1)] and 2 * flow[(1, 1)] < flow[(3, 1)] <= 3 * flow[(1, 1)]  # FLOPs grow with steps and rows
    assert out["gflops"] > 0 and str(missing) in out["lerobot_skipped"] and "pip install" in out["lerobot_skipped"]
    status = {t["name"].split()[0]: t["status"] for t in out["targets"]}
    assert status["flow"] == "PASS" and list(status.values()).count("SKIP") == 2  # no LeRobot rows to compare


def test_bench_speed_text_has_a_table_and_target_lines(tmp_path):
    res = CliRunner().invoke(app, ["bench", "speed", *TINY, "--set", f"lerobot_python={tmp_path / 'none'}"])
    assert res.exit_code == 0, res.output
    assert "ms_per_decision" in res.output and "PASS flow (1x16)" in res.output and "LeRobot rows skipped" in res.output


def test_flop_count_matches_the_linear_layers():
    cfg = SpeedConfig(obs_dim=5, action_dim=2, hidden=16, depth=1)
    policy = make_policy(cfg, "mse", 3, 16, 1)
    import torch

    flops = count_flops(lambda: policy.predict_action_chunk(torch.zeros(4, 1, 5)))
    linears = [m for m in policy.modules() if isinstance(m, torch.nn.Linear)]
    assert flops == sum(2 * 4 * m.in_features * m.out_features for m in linears)


@pytest.mark.parametrize("kwargs, message", [({"heads": ["nope"]}, "head 'nope' is not one of"),
                                             ({"chunks": [0]}, "chunks must be a non-empty list"),
                                             ({"executed": 0}, "executed must be >= 1")])
def test_bench_speed_config_errors_are_one_line(kwargs, message):
    with pytest.raises(IlkitError, match=message):
        SpeedConfig(**kwargs)


def test_lerobot_runner_stands_alone():
    import ast

    from ilkit.bench.speed import RUNNER

    tree = ast.parse(RUNNER.read_text())  # it runs under LeRobot's interpreter: no ilkit imports
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module]
    assert names and not any(n.split(".")[0] == "ilkit" for n in names)
