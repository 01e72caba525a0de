"""ilkit: an imitation-learning toolkit.

Collect demonstrations, store them as crash-safe episode datasets, train behaviour-cloning policies whose
output distribution fits the data, execute action chunks, fight compounding error, evaluate honestly.

The Python API (``ilkit.api``; docs/guide/python.md)::

    ilkit.collect.collect(env, out, episodes)   the ``ilkit.collect`` package: record expert demos
    ilkit.Dataset(path)                          an episode dataset
    ilkit.train(dataset, out, policy=..., ...)   behaviour cloning
    ilkit.evaluate(run_or_policy, env, ...)      seeded evaluation
    ilkit.dagger(env, out, ...)                  DAgger / HG-DAgger
    ilkit.load_policy(run)                       a saved policy

``import ilkit`` loads nothing but this module and ``ilkit.registration`` (no Gymnasium, no env, no torch):
the names above import their modules on first use. It registers the Gymnasium ids ``ilkit/Fork-v0``,
``ilkit/ForkDiscrete-v0``, ``ilkit/Track-v0`` and the adapters' ``ilkit/PushT-v0``, ``ilkit/LunarLander-v0``,
``ilkit/MetaWorld-v0`` (``ilkit.registration``), so ``gymnasium.make("ilkit/Fork-v0")`` works after it.
"""

import importlib as _importlib
from typing import Any as _Any

from ilkit import registration as _registration

__version__ = "0.1.0"

_API = {"collect": "ilkit.collect", "Dataset": "ilkit.data", "train": "ilkit.api", "evaluate": "ilkit.api",
        "dagger": "ilkit.api", "load_policy": "ilkit.policies"}
"""Lazy attribute -> the module that holds it (``ilkit.collect`` is that package itself)."""

__all__ = ["Dataset", "collect", "dagger", "evaluate", "load_policy", "train"]

_registration.register_on_import()


def __getattr__(name: str) -> _Any:
    """Imports the API name's module on first use (PEP 562); ``collect`` is the ``ilkit.collect`` package."""
    if name not in _API:
        raise AttributeError(f"module 'ilkit' has no attribute {name!r}")
    module = _importlib.import_module(_API[name])
    value = module if name == "collect" else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
