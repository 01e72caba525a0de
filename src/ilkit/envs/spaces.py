"""Conversions between the (Da,) action arrays agents and datasets use and what ``env.step`` takes."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


def to_env_action(action: np.ndarray, space: gym.Space) -> Any:
    """A (Da,) array from an agent -> what ``env.step`` takes."""
    if isinstance(space, gym.spaces.Discrete):
        return int(np.asarray(action).reshape(-1)[0])
    return np.asarray(action, dtype=space.dtype).reshape(space.shape)


def from_env_action(action: Any, space: gym.Space) -> np.ndarray:
    """What an expert returns -> a (Da,) array as stored in datasets."""
    if isinstance(space, gym.spaces.Discrete):
        return np.array([int(np.asarray(action).reshape(-1)[0])], dtype=np.int64)
    return np.asarray(action, dtype=np.float32).reshape(-1)
