"""Shared fixtures: small seeded Fork datasets made on the fly (nothing is downloaded)."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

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
