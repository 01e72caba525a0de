"""Disk full and unwritable outputs: one line, exit 2, and nothing half-written presented as complete.

A full disk is simulated with a file-size limit (RLIMIT_FSIZE) in a child process, with SIGXFSZ ignored
so that the write past the limit fails with EFBIG as a full disk's fails with ENOSPC. An unwritable
--out is a path under a regular file: the tests run as root, where a read-only folder stops nothing."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys

import numpy as np

from ilkit.data import Dataset
from ilkit.data.schema import DatasetInfo, Feature

ILKIT = [sys.executable, "-c", "from ilkit.cli import main; main()"]


def _limited(limit: int):
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # (an ignored signal stays ignored across exec)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def _ilkit(*args: str, limit: int | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([*ILKIT, *args], capture_output=True, text=True, env=env, timeout=180,
                          preexec_fn=_limited(limit) if limit else None)


def _one_line(p: subprocess.CompletedProcess) -> str:
    lines = [line for line in p.stderr.splitlines() if not line.startswith("ilkit: warning:")]
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    return lines[0]


def test_an_episode_that_does_not_fit_leaves_the_dataset_as_it_was(tmp_path):
    info = DatasetInfo(env_id="toy", fps=10.0, features={"observation.state": Feature("float32", (4,)), "action": Feature("float32", (2,))})
    ds = Dataset.create(tmp_path / "d", info)
    rng = np.random.default_rng(0)
    for _ in range(2):
        ds.add_episode(rng.normal(size=(10, 4)), rng.normal(size=(10, 2)))
    script = f"""
import resource, signal, numpy as np
from ilkit.data import Dataset
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
rng = np.random.default_rng(1)
Dataset({str(tmp_path / 'd')!r}).add_episode(rng.normal(size=(5000, 4)), rng.normal(size=(5000, 2)))
"""
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and "IlkitError: dataset " in p.stderr.splitlines()[-1]
    assert "episode 2: cannot write it (File too large); the dataset keeps its 2 committed episodes" in p.stderr
    again = Dataset(tmp_path / "d")
    assert len(again) == 2 and again.problems == [] and sorted(os.listdir(tmp_path / "d" / "data")) == [
        "episode_000000.parquet", "episode_000001.parquet"]
    again.add_episode(rng.normal(size=(3, 4)), rng.normal(size=(3, 2)))  # and the next writer goes on cleanly
    assert len(Dataset(tmp_path / "d")) == 3


def test_collect_on_a_full_disk_is_one_line_and_keeps_the_committed_episodes(tmp_path):
    out = tmp_path / "demos"
    # an episode file is ~8.2 kB and a log line ~170 B: episodes.jsonl is the file that reaches 9 kB, mid-line
    p = _ilkit("collect", "fork", "--out", str(out), "--episodes", "60", limit=9_000)
    line = _one_line(p)
    assert line.startswith(f"ilkit collect: error: dataset {out} episode ") and "File too large" in line
    ds = Dataset(out)
    kept = int(line.split(" episode ")[1].split(":")[0])
    assert 40 < len(ds) == kept < 60 and ds.problems == []  # the torn log line was cut back
    assert all(ds.load_episode(i).meta.seed == i for i in range(len(ds)))


def test_train_on_a_full_disk_leaves_no_checkpoint_that_looks_complete(fork_dataset, tmp_path):
    run = tmp_path / "run"
    p = _ilkit("train", str(fork_dataset.root), "--out", str(run), "--steps", "4", "--set", "train.checkpoint_every=2",
               "--set", "policy.hidden=512", "--set", "train.progress=false", limit=1_000_000)
    line = _one_line(p)
    assert line.startswith(f"ilkit train: error: run {run}: cannot write the training checkpoint train_state.safetensors at step 2")
    assert sorted(x.name for x in run.iterdir()) == ["resume.json", "train.json"]  # no policy, no temporary file


def test_an_out_under_a_file_is_one_line(fork_dataset, tmp_path):
    (tmp_path / "file").write_text("not a folder")
    for args in (["collect", "fork", "--episodes", "1"], ["train", str(fork_dataset.root), "--steps", "1"],
                 ["export", "lerobot", str(fork_dataset.root)]):
        line = _one_line(_ilkit(*args, "--out", str(tmp_path / "file" / "out")))
        assert line.startswith(f"ilkit {args[0]}") and ("Not a directory" in line or "File exists" in line), line
