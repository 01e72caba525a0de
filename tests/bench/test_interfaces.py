"""``ilkit bench interfaces`` and ``ilkit bench recorder`` end to end, tiny."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from ilkit.bench.interfaces import COLUMNS, InterfacesConfig
from ilkit.cli import app
from ilkit.errors import IlkitError
from ilkit.policies.config import PolicySpec


def test_bench_interfaces_rows_per_interface_and_the_expert(tmp_path):
    args = ["bench", "interfaces", "--envs", "fork", "--interfaces", "scripted,keyboard,puppet", "--demos", "2,3", "--episodes", "2",
            "--set", "train.steps=20", "--set", "policy.hidden=16", "--out", str(tmp_path), "--json"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    rows = json.loads(res.output.strip().splitlines()[-1])["rows"]
    assert [(r["interface"], r["demos"]) for r in rows] == [("expert", None), ("scripted", 2), ("scripted", 3), ("keyboard", 2),
                                                            ("keyboard", 3), ("puppet", 2), ("puppet", 3)]
    assert all(set(COLUMNS) <= set(r) for r in rows)
    assert rows[0]["success_rate"] == 1.0 and rows[3]["latency_steps"] == 2 and rows[1]["latency_steps"] == 0
    assert all(r["action_jerk"] >= 0 for r in rows[1:]) and 0 < rows[3]["kept"] <= 1
    again = CliRunner().invoke(app, args)  # demos are reused: same rows
    assert [r["demo_steps"] for r in json.loads(again.output.strip().splitlines()[-1])["rows"][1:]] == [r["demo_steps"] for r in rows[1:]]


def test_bench_interfaces_config_errors_are_one_line():
    with pytest.raises(IlkitError, match="'voice'"):
        InterfacesConfig(interfaces=["voice"])
    with pytest.raises(IlkitError, match="categorical"):  # a head for discrete actions, and fork's are continuous
        InterfacesConfig(policy=PolicySpec(head="categorical"))


def test_bench_recorder_reports_rates():
    res = CliRunner().invoke(app, ["bench", "recorder", "--envs", "fork", "--seconds", "0.5", "--json"])
    assert res.exit_code == 0, res.output
    (row,) = json.loads(res.output.strip().splitlines()[-1])["rows"]
    assert row["env"] == "fork" and row["target_fps"] == 10 and row["steps"] == 5 and row["display_fps"] > 0 and row["frame_ms"] > 0
