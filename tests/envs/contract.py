"""The checks every env adapter passes: Gymnasium's check_env plus seeding across seeds and instances."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

from ilkit.envs import make_env


def check_adapter(name: str, **kwargs) -> gym.Env:
    """Asserts the adapter's contract; returns one instance for further checks."""
    env = make_env(name, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # check_env's advice (wrapped env, infinite bounds) is not a failure
        # The render and close checks rebuild the env from its spec: tests/envs/test_check_env.py runs them.
        check_env(env, skip_render_check=True, skip_close_check=True)
    assert isinstance(env.observation_space, gym.spaces.Box)
    assert isinstance(env.action_space, (gym.spaces.Box, gym.spaces.Discrete))
    a, info = env.reset(seed=11)
    assert a.dtype == env.observation_space.dtype and env.observation_space.contains(a)
    assert info["is_success"] is False
    obs, reward, term, trunc, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and isinstance(reward, float)
    assert isinstance(term, bool) and isinstance(trunc, bool) and "is_success" in info
    b, _ = env.reset(seed=11)  # same seed after some history: same episode
    c, _ = env.reset(seed=12)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c), "a different seed must give a different first observation"
    other = make_env(name, **kwargs)  # and in another instance (each parallel worker has its own)
    np.testing.assert_array_equal(other.reset(seed=11)[0], a)
    other.close()
    return env
