"""``ilkit bench steps``: rows per (head, method, steps), resumption by key, config errors, the CLI."""

import json
import sys

import pytest

from ilkit.bench import steps as bench
from ilkit.bench.steps import StepsConfig, render_text, run_steps
from ilkit.config import from_dict
from ilkit.errors import IlkitError


def tiny(tmp_path, **more):
    data = {"cases": [{"env": "fork", "demos": 2}], "steps": [1, 3], "reflow_steps": [1], "episodes": 2, "num_envs": 2,
            "timing_repeats": 3, "out": str(tmp_path / "run"),
            "policy": {"chunk": 4, "hidden": 16, "depth": 1, "execute": "open-loop", "head_kwargs": {"hidden": 32, "depth": 1}},
            "train": {"steps": 3, "batch_size": 8}, "reflow": {"pairs": 1, "teacher_steps": 2, "train": {"steps": 2, "batch_size": 8}},
            **more}
    return from_dict(StepsConfig, data, "test")


def test_rows_resumption_and_the_runs_behind_them(tmp_path, monkeypatch):
    cfg = tiny(tmp_path)
    rows, summary = run_steps(cfg)
    assert [(r["head"], r["method"], r["steps"]) for r in rows] == [
        ("flow", "sampler", 1), ("flow", "sampler", 3), ("diffusion", "sampler", 1), ("diffusion", "sampler", 3),
        ("flow", "reflow", 1)]
    assert summary["reused"] == 0 and all(r["env"] == "fork" and r["episodes"] == 2 for r in rows)
    assert all(0 <= r["success_rate"] <= 1 and r["ms_per_decision"] > 0 and r["collision_rate"] is not None for r in rows)
    assert len({r["key"] for r in rows}) == len(rows)
    root = tmp_path / "run" / "fork"
    student = json.loads(next(root.glob("flow-reflow-*/config.json")).read_text())
    teacher = next(p for p in root.glob("flow-*") if "reflow" not in p.name)
    assert student["distill"]["teacher"] == str(teacher.resolve()) and student["distill"]["pairs"] == 1
    saved = json.loads((tmp_path / "run" / "results.json").read_text())
    assert saved["bench"] == "steps" and saved["rows"] == rows
    assert "fork" in render_text(rows, summary, cfg) and "reflow" in render_text(rows, summary, cfg)

    def fail(*a, **k):
        raise AssertionError("a finished run was trained again")

    monkeypatch.setattr(bench, "train_on_dataset", fail)
    again, summary = run_steps(cfg)
    assert again == rows and summary["reused"] == len(rows)
    monkeypatch.setattr(bench, "distill", fail)
    cfg.steps = [1, 2]  # a new step count: only its rows are evaluated, from the runs on disk
    again, summary = run_steps(cfg)
    assert summary["reused"] == 3 and [r["steps"] for r in again if r["method"] == "sampler"] == [1, 2, 1, 2]
    monkeypatch.undo()
    cfg = tiny(tmp_path, steps=[1, 2], reflow={"pairs": 2, "teacher_steps": 2, "train": {"steps": 2, "batch_size": 8}})
    monkeypatch.setattr(bench, "train_on_dataset", fail)  # other reflow settings redo the student only
    again, summary = run_steps(cfg)
    assert summary["reused"] == 4 and len(list(root.glob("flow-reflow-*"))) == 2


@pytest.mark.parametrize("change, message", [
    ({"heads": ["mse"]}, "heads must be distinct names of flow, diffusion"),
    ({"heads": ["diffusion"]}, "reflow_steps distil the flow policy"),
    ({"steps": []}, "steps must be a non-empty list of integers >= 1"),
    ({"reflow_steps": [0]}, "reflow_steps must be a list of integers >= 1"),
    ({"cases": []}, "cases is empty"),
    ({"cases": [{"env": "fork"}, {"env": "fork"}]}, "each env once in cases"),
    ({"cases": [{"env": "nowhere"}]}, "unknown env 'nowhere'"),
    ({"cases": [{"env": "fork", "policy": {"chunk": 0}}]}, "case 'fork' policy"),
    ({"cases": [{"env": "fork", "reflow": {"pairs": 0}}]}, "distill: pairs must be an integer >= 1"),
    ({"cases": [{"env": "fork", "metaworld_obs": "half"}]}, "--metaworld-obs must be one of"),
    ({"episodes": 0}, "episodes, num_envs and timing_repeats must be >= 1"),
])
def test_config_errors_are_one_line(tmp_path, change, message):
    with pytest.raises(IlkitError) as e:
        tiny(tmp_path, **change)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_bench_steps_cli_tiny(tmp_path, monkeypatch, capsys):
    from ilkit.cli import main

    cfg = tmp_path / "steps.json"
    data = {k: v for k, v in json.loads(json.dumps(bench.to_dict(tiny(tmp_path)))).items() if k not in ("out", "steps")}
    cfg.write_text(json.dumps({**data, "heads": ["flow"], "reflow_steps": []}))
    monkeypatch.setattr(sys, "argv", ["ilkit", "bench", "steps", "--config", str(cfg), "--steps", "2", "--out", str(tmp_path / "cli"),
                                      "--json"])
    with pytest.raises(SystemExit) as e:
        main()
    assert e.value.code in (0, None)
    obj = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert obj["bench"] == "steps" and [(r["head"], r["method"], r["steps"]) for r in obj["rows"]] == [("flow", "sampler", 2)]
    assert (tmp_path / "cli" / "bench.json").is_file()
