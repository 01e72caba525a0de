"""``ilkit.data.support``: nearest-demonstration distances, the held-out threshold, the projected index."""

import numpy as np
import pytest

from ilkit.data.support import Support, nearest_distance
from ilkit.errors import IlkitError


def demos(n_eps=10, steps=50, seed=0):
    rng = np.random.default_rng(seed)
    obs = np.concatenate([np.c_[np.linspace(0, 1, steps), rng.normal(0, 0.01, steps)] for _ in range(n_eps)])
    return obs.astype(np.float32), np.repeat(np.arange(n_eps), steps)


def test_nearest_distance_is_exact():
    rng = np.random.default_rng(1)
    z, known = rng.normal(size=(37, 3)), rng.normal(size=(101, 3))
    want = np.sqrt(((z[:, None] - known[None]) ** 2).sum(-1)).min(1)
    np.testing.assert_allclose(nearest_distance(z, known, block=50), want, rtol=1e-9, atol=1e-9)


def test_threshold_separates_demo_states_from_far_ones():
    obs, ep = demos()
    s = Support.fit(obs, ep)
    on = s.distance(obs[:50] + 0.001)
    off = s.distance(np.c_[np.linspace(0, 1, 20), np.full(20, 0.5)].astype(np.float32))  # 50 std units off the line
    assert (on <= s.threshold).mean() > 0.9 and (off > s.threshold).all()
    pixel = s.distance({"state": obs[:5], "image": np.zeros((5, 4, 4, 3), np.uint8)})  # dicts: the state part
    np.testing.assert_allclose(pixel, s.distance(obs[:5]))


def test_projection_beyond_the_exact_limit_keeps_far_states_far():
    rng = np.random.default_rng(2)
    obs = rng.normal(size=(3000, 40)).astype(np.float32)
    ep = np.repeat(np.arange(30), 100)
    s = Support.fit(obs, ep, exact_limit=1000, projection_dim=8)
    assert s.projection is not None and s.known.shape == (3000, 8)
    assert (s.distance(obs[:100] + 10.0) > s.threshold).all()


def test_bad_input_is_one_line():
    obs, ep = demos(n_eps=1)
    for args in ((obs, ep), (obs, ep[:-1]), (obs[:0], ep[:0])):
        with pytest.raises(IlkitError) as e:
            Support.fit(*args)
        assert "\n" not in str(e.value)
    s = Support.fit(*demos())
    with pytest.raises(IlkitError, match="states of 3 numbers"):
        s.distance(np.zeros((2, 3)))
