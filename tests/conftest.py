"""Shared fixtures: small seeded Fork datasets made on the fly (nothing is downloaded), and another
process that holds a folder's writer lock."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
if not os.environ.get("DISPLAY"):  # MuJoCo picks its GL backend when first imported (a test's importorskip("metaworld"))
    os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from ilkit.collect import collect  # noqa: E402
from ilkit.data import Dataset  # noqa: E402


@pytest.fixture(scope="session")
def fork_dataset(tmp_path_factory) -> Dataset:
    """20 expert episodes on fork (about 2,100 steps)."""
    root = tmp_path_factory.mktemp("data") / "fork"
    collect("fork", root, 20, seed=0)
    return Dataset(root)


@pytest.fixture(scope="session")
def fork_discrete_dataset(tmp_path_factory) -> Dataset:
    root = tmp_path_factory.mktemp("data") / "fork-discrete"
    collect("fork-discrete", root, 10, seed=0)
    return Dataset(root)


HOLDER = textwrap.dedent(
    """
    import sys, time
    from ilkit.data.lock import holding
    with holding(sys.argv[1], "test folder"):
        print("held", flush=True)
        time.sleep(120)
    """
)


@pytest.fixture
def lock_holder():
    """``lock_holder(path)`` starts a process that holds ``path``'s writer lock (``ilkit.data.lock``) and
    returns it once the lock is held; it is killed after the test."""
    procs: list[subprocess.Popen] = []

    def start(path) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(path)], stdout=subprocess.PIPE, text=True)
        procs.append(proc)
        assert proc.stdout.readline().strip() == "held"
        return proc

    yield start
    for proc in procs:
        proc.kill()
        proc.wait()
