"""The fault-injection harness (benchmarks/crash.py): a bounded run of it passes over every command kind,
and its checks do catch a dataset or an export that differs from the reference."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import crash
from ilkit.data import Dataset
from ilkit.data.schema import DatasetInfo, Feature

SCRIPT = Path(crash.__file__)


def test_21_random_kills_over_every_command_lose_nothing_promised(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg"}
    p = subprocess.run([sys.executable, str(SCRIPT), "--trials", "21", "--seed", "1", "--json", "--workdir", str(tmp_path / "w")],
                       capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    rep = json.loads(p.stdout.strip().splitlines()[-1])
    assert rep["trials"] == 21 and rep["failed"] == 0
    kinds = {outcome.split()[1].rstrip(":") for outcome in rep["outcomes"]}
    assert kinds == set(crash.KINDS)  # every command was started, killed or not, checked and resumed
    assert sum(n for outcome, n in rep["outcomes"].items() if ": killed" in outcome) >= 10


def _dataset(root: Path, seed: int) -> Path:
    info = DatasetInfo(env_id="toy", fps=10.0, features={"observation.state": Feature("float32", (3,)),
                                                         "action": Feature("float32", (1,))})
    ds = Dataset.create(root, info)
    rng = np.random.default_rng(seed)
    for i in range(3):
        ds.add_episode(rng.normal(size=(4, 3)), rng.normal(size=(4, 1)), seed=i)
    return root


def test_the_checks_catch_what_differs(tmp_path):
    a, b = _dataset(tmp_path / "a", 0), _dataset(tmp_path / "b", 0)
    assert crash.check_dataset(a, b, complete=True) == (3, [])
    with pytest.raises(crash.Failure, match="episode 0: obs differs"):
        crash.check_dataset(a, _dataset(tmp_path / "c", 1), complete=False)
    (a / "meta" / "episodes.jsonl").write_text("".join((a / "meta" / "episodes.jsonl").read_text().splitlines(True)[:2]))
    assert crash.check_dataset(a, b, complete=False)[0] == 2  # a prefix is what a kill may leave
    with pytest.raises(crash.Failure, match="2 episodes, the reference has 3"):
        crash.check_dataset(a, b, complete=True)
    crash.same_tree(b, tmp_path / "b")
    (tmp_path / "b" / "meta" / "extra.json").write_text("{}")
    with pytest.raises(crash.Failure, match="files"):
        crash.same_tree(b, tmp_path / "c")
