"""The Gymnasium ids of ilkit's envs, registered by ``import ilkit`` without importing Gymnasium or any env.

``import ilkit`` must stay light (``ilkit --help`` loads neither numpy nor Gymnasium), yet
``gymnasium.make("ilkit/Fork-v0")`` must work after it. So ``register_on_import`` registers the ids at once
when Gymnasium is already imported, and otherwise right after Gymnasium's first import finishes: a finder on
``sys.meta_path`` that finds nothing itself, but wraps the loader of the ``gymnasium`` package so that
``register_envs`` runs once its ``__init__`` has. The ids name their entry points as strings, so registering
imports no env; ``gymnasium.make`` imports the env's module when it builds one.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from importlib.machinery import ModuleSpec
from types import ModuleType
from typing import Any, Sequence

FORK_MAX_STEPS = 200
"""``ilkit.envs.fork.MAX_STEPS``, written out because importing it would load the envs (a test keeps them equal)."""

IDS: dict[str, tuple[str, int | None]] = {
    "ilkit/Fork-v0": ("ilkit.envs.fork:ForkEnv", FORK_MAX_STEPS),
    "ilkit/ForkDiscrete-v0": ("ilkit.envs.fork:ForkDiscreteEnv", FORK_MAX_STEPS),
    "ilkit/Track-v0": ("ilkit.envs.track:TrackEnv", None),  # track's horizon is an env option
    # adapters (their optional package is imported when one is made; each ends its own episodes)
    "ilkit/PushT-v0": ("ilkit.envs.pusht:PushTEnv", None),
    "ilkit/LunarLander-v0": ("ilkit.envs.lunarlander:LunarLanderEnv", None),
    "ilkit/MetaWorld-v0": ("ilkit.envs.metaworld:MetaWorldEnv", None),  # needs task=..., e.g. task="reach-v3"
}
"""Gymnasium id -> (entry point, max_episode_steps)."""

BUILTIN_IDS = ("ilkit/Fork-v0", "ilkit/ForkDiscrete-v0", "ilkit/Track-v0")
"""The ids of the envs that need no optional package."""


def register_envs() -> None:
    """Registers every id of ``IDS`` with Gymnasium (imports it); ids already registered are left as they are."""
    import gymnasium as gym

    for gym_id, (entry, steps) in IDS.items():
        if gym_id not in gym.registry:
            gym.register(id=gym_id, entry_point=entry, max_episode_steps=steps)


def register_on_import() -> None:
    """``register_envs`` now if Gymnasium is imported, else as soon as it is (see the module docstring)."""
    if "gymnasium" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())


class _AfterGymnasium(importlib.abc.MetaPathFinder):
    """On the first import of ``gymnasium``: removes itself, lets the other finders find it, and wraps the loader."""

    def find_spec(self, name: str, path: Sequence[str] | None = None, target: ModuleType | None = None) -> ModuleSpec | None:
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            spec.loader = _RegisteringLoader(spec.loader)
        return spec


class _RegisteringLoader(importlib.abc.Loader):
    """Gymnasium's own loader, then ``register_envs``; the module keeps Gymnasium's loader as its ``__loader__``."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self.loader = loader

    def create_module(self, spec: ModuleSpec) -> ModuleType | None:
        return self.loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        module.__loader__ = self.loader
        if module.__spec__ is not None:
            module.__spec__.loader = self.loader
        self.loader.exec_module(module)
        register_envs()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.loader, name)
