"""Small ilkit datasets built on the fly for the interop tests, and an exact comparison of two datasets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ilkit.data import ACTION, OBS, Dataset, DatasetInfo, Feature

IMAGE = "observation.image"
CAM = "observation.images.wrist"
KINDS = ["state", "image-discrete", "cameras-extras"]
"""state: float32 state, continuous actions; image-discrete: one camera, Discrete(3) actions, a float64
state; cameras-extras: two cameras and DAgger-style extra columns (float actions, a bool flag)."""


def build(root: Path, kind: str = "state", lengths: tuple[int, ...] = (4, 7, 5)) -> Dataset:
    """A dataset of ``kind`` (``KINDS``) with random values, every episode with its own metadata."""
    rng = np.random.default_rng(len(kind))
    discrete = kind == "image-discrete"
    features = {OBS: Feature("float64" if discrete else "float32", (3,)),
                ACTION: Feature("int64", (1,), choices=3) if discrete else Feature("float32", (2,))}
    if kind == "image-discrete":
        features[IMAGE] = Feature("uint8", (32, 32, 3), codec="zstd")
    if kind == "cameras-extras":
        features[IMAGE] = Feature("uint8", (32, 32, 3), codec="zstd")
        features[CAM] = Feature("uint8", (32, 40, 1), codec="zstd")
        features["action.expert"] = Feature("float32", (2,))
        features["expert_acted"] = Feature("bool", (1,))
    info = DatasetInfo(env_id="fork-discrete" if discrete else "fork", fps=10.0, features=features,
                       extra={"env_kwargs": {"perturb": 0.5}})
    ds = Dataset.create(root, info)
    sources = [("expert", "scripted"), ("human", "keyboard"), ("intervention", "gamepad")]
    for i, n in enumerate(lengths):
        extra = {}
        for name, feat in features.items():
            if name in (OBS, ACTION):
                continue
            if feat.dtype == "uint8":
                extra[name] = rng.integers(0, 256, (n, *feat.shape), dtype=np.uint8)
            elif feat.dtype == "bool":
                extra[name] = rng.integers(0, 2, (n, *feat.shape)).astype(bool)
            else:
                extra[name] = rng.normal(size=(n, *feat.shape)).astype(feat.dtype)
        action = rng.integers(0, 3, (n, 1)) if discrete else rng.normal(size=(n, 2)).astype(np.float32)
        source, interface = sources[i % len(sources)]
        ds.add_episode(rng.normal(size=(n, 3)).astype(features[OBS].dtype), action, rng.normal(size=n).astype(np.float32),
                       np.arange(n) == n - 1 if i != 1 else np.zeros(n, bool), np.arange(n) == n - 1 if i == 1 else np.zeros(n, bool),
                       source=source, interface=interface, success=[True, False, None][i % 3], seed=[3, None, 11][i % 3],
                       tags={"operator": f"op{i}", "note": {"nested": [i, 0.5]}}, extra=extra)
    return ds


def assert_same(a: Dataset, b: Dataset) -> None:
    """Same schema, same episode metadata, and every array equal value for value, in the same dtype."""
    assert b.info.to_json() == a.info.to_json()
    assert b.episodes == a.episodes
    for i in range(len(a)):
        x, y = a.load_episode(i), b.load_episode(i)
        for name in ("obs", "action", "reward", "terminated", "truncated"):
            u, v = getattr(x, name), getattr(y, name)
            assert u.dtype == v.dtype and np.array_equal(u, v), (i, name)
        assert x.extra.keys() == y.extra.keys()
        for name in x.extra:
            assert x.extra[name].dtype == y.extra[name].dtype and np.array_equal(x.extra[name], y.extra[name]), (i, name)
