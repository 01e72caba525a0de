"""Conversions between the (Da,) action arrays agents and datasets use and what ``env.step`` takes, and the
pixel-observation convention every built-in env follows.

Pixel observations (env option ``obs="pixels"``) are a ``gymnasium.spaces.Dict``::

    {"state": Box((d,), float32),          # proprioception: what the agent knows of itself (per env)
     "image": Box((H, W, 3), uint8)}       # one camera, HWC; a second camera would be "image.<name>"

``state`` never holds what the task is about (obstacle, road, block, goal): that comes from the image.
A scripted expert still needs the full state; it reads it from the env it is bound to
(``ilkit.envs.experts.expert_state``), never from the observation.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ilkit.errors import IlkitError

STATE = "state"
IMAGE = "image"
OBS_TYPES = ("state", "pixels")
"""The ``obs`` option of the built-in envs: low-dimensional state (a Box), or pixels (a Dict, above)."""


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


# ---- observations: one array, or a dict of a low-dimensional state and camera images ------------------
Obs = Any
"""One observation (or a batch of them): an array, or a dict ``{"state": ..., "image": ..., "image.<cam>": ...}``."""


def obs_features(space: gym.Space) -> dict[str, str]:
    """Env observation key -> dataset feature name. A Box observation is one key, ``""`` ->
    ``observation.state``; a Dict one maps ``state`` -> ``observation.state``, ``image`` ->
    ``observation.image`` and ``image.<cam>`` -> ``observation.images.<cam>`` (LeRobot's names)."""
    from ilkit.data.schema import OBS

    if not isinstance(space, gym.spaces.Dict):
        return {"": OBS}
    return {key: feature_name(key) for key in space.spaces}


def feature_name(key: str) -> str:
    """A Dict observation's key -> its dataset feature name (``state`` -> ``observation.state``, ``image`` ->
    ``observation.image``, ``image.<cam>`` -> ``observation.images.<cam>``); ValueError for any other key."""
    from ilkit.data.schema import IMAGE, OBS

    if key == "state":
        return OBS
    if key == "image":
        return IMAGE
    if key.startswith("image.") and len(key) > len("image."):
        return "observation.images." + key[len("image."):]
    raise ValueError(f"observation key {key!r}: a Dict observation holds 'state', 'image' and 'image.<camera>'")


def split_obs(obs: Obs, names: dict[str, str]) -> dict[str, np.ndarray]:
    """An observation (or a batch, or a stacked episode) keyed by dataset feature name (``obs_features``)."""
    if "" in names:
        return {names[""]: np.asarray(obs)}
    return {names[k]: np.asarray(obs[k]) for k in names}


def stack_obs(items: list[Obs]) -> Obs:
    """Stacks observations along a new first axis (per key for dict observations)."""
    if items and isinstance(items[0], dict):
        return {k: np.stack([o[k] for o in items]) for k in items[0]}
    return np.stack(items)


def obs_at(batch: Obs, i: int) -> Obs:
    """Row ``i`` of a stacked batch (per key for dict observations)."""
    if isinstance(batch, dict):
        return {k: v[i] for k, v in batch.items()}
    return batch[i]


def zeros_like_obs(obs: Obs) -> Obs:
    if isinstance(obs, dict):
        return {k: np.zeros_like(v) for k, v in obs.items()}
    return np.zeros_like(obs)


def copy_obs(obs: Obs) -> Obs:
    if isinstance(obs, dict):
        return {k: np.array(v, copy=True) for k, v in obs.items()}
    return np.array(obs, copy=True)


def check_obs_type(obs: str, choices: tuple[str, ...] = OBS_TYPES) -> str:
    """``obs`` if it is one of ``choices``, else a ValueError naming them (``make_env`` makes it one line)."""
    if obs not in choices:
        raise ValueError(f"obs must be one of {', '.join(choices)}, got {obs!r}")
    return obs


def pixel_space(state: gym.spaces.Box, height: int, width: int) -> gym.spaces.Dict:
    """The Dict space of pixel observations: ``state`` (float32) and one (H, W, 3) uint8 ``image``."""
    return gym.spaces.Dict({
        STATE: gym.spaces.Box(state.low.astype(np.float32), state.high.astype(np.float32), dtype=np.float32),
        IMAGE: gym.spaces.Box(0, 255, shape=(int(height), int(width), 3), dtype=np.uint8),
    })


def image_keys(space: gym.Space) -> list[str]:
    """The camera keys of a pixel-observation space (``image`` first, then ``image.<name>`` sorted); [] for others."""
    if not isinstance(space, gym.spaces.Dict):
        return []
    return sorted((k for k in space.spaces if k == IMAGE or k.startswith(IMAGE + ".")), key=lambda k: (k != IMAGE, k))


def is_pixel_space(space: gym.Space) -> bool:
    """True for a Dict with a float ``state`` Box and at least one (H, W, 3) uint8 image Box."""
    if not isinstance(space, gym.spaces.Dict) or not isinstance(space.spaces.get(STATE), gym.spaces.Box):
        return False
    cams = [space[k] for k in image_keys(space)]
    return bool(cams) and all(isinstance(c, gym.spaces.Box) and c.dtype == np.uint8 and len(c.shape) == 3
                              and c.shape[2] == 3 for c in cams)


def check_last_obs(last: dict[str, np.ndarray] | None, seen: Any, env: str) -> None:
    """Raises IlkitError unless ``seen`` (a pixel observation, or None for no check) is the one the env returned
    last, ``last``: equal arrays under every key.

    An expert of a pixel-observation env reads the full state from the env it is bound to; this catches an
    expert bound to another env than the one that produced the observation (or to one never reset)."""
    if last is None:
        raise IlkitError(f"{env}: the expert's env has no observation yet: bind the expert to the env it observes "
                         "(make_expert(name, env)) and reset that env")
    if seen is not None and not all(k in seen and np.array_equal(seen[k], v) for k, v in last.items()):
        raise IlkitError(f"{env}: the observation is not this env's last one: bind the expert to the env that "
                         "produced it (make_expert(name, env))")
