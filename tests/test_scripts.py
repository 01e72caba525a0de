"""The analysis scripts under scripts/ run on a small policy (they are not part of the package)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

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
