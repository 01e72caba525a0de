"""ENV names used by every command, mapped to Gymnasium constructors and their scripted experts.

Fixed names live in ``ENVS``; families such as ``metaworld/<task>`` register a prefix in ``PREFIXES``.
Any other registered Gymnasium id also works (without an expert).

Observations: a float32 Box by default; with the env option ``obs="pixels"`` (``--env-kwargs obs=pixels``)
a Dict of ``state`` (float32, proprioception only) and ``image`` (H, W, 3 uint8, one camera), as
``ilkit.envs.spaces`` describes:

    env                         state (float32)             image (uint8)           option for its size
    fork, fork-discrete         (2,) heading, speed         96 x 44, whole road     image_size (height)
    track                       (1,) forward speed          64 x 64, car-centred    image_size
    pusht                       (2,) agent x, y             96 x 96, gym-pusht's    image_size
    metaworld/<task>            (4,) hand xyz, gripper      84 x 84, ``camera``     image_size

Scripted experts act on pixel-observation envs too: they read the full state from the env they are bound
to (``ilkit.envs.experts.expert_state``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Callable

import gymnasium as gym

from ilkit.envs.experts import ForkExpert
from ilkit.envs.track import TrackExpert
from ilkit.errors import IlkitError

ExpertFactory = Callable[[gym.Env], Any]


@dataclass(frozen=True)
class EnvSpec:
    """How to build one named env and (if it has one) its scripted expert."""

    name: str
    make: Callable[..., gym.Env]
    expert: ExpertFactory | None = None
    """The expert's class (or a function that builds it from the env): ``expert(env)``."""
    kwargs: dict[str, Any] = field(default_factory=dict)
    success_key: str = "is_success"

    @property
    def risk(self) -> Callable[[Any], bool] | None:
        """The expert's risky-state predicate on one observation (HG-DAgger's auto gate takes over when it
        fires): its class's ``risk`` (see ``ilkit.envs.experts``), None where it has none."""
        risk = getattr(self.expert, "risk", None)
        return risk if callable(risk) else None


def _gym_maker(gym_id: str) -> Callable[..., gym.Env]:
    return lambda **kw: gym.make(gym_id, **kw)


def _lazy(module: str, attr: str) -> Callable[..., Any]:
    """``module.attr`` imported on first call: optional packages load only for the envs that use them."""
    def call(*args: Any, **kwargs: Any) -> Any:
        return getattr(importlib.import_module(module), attr)(*args, **kwargs)

    return call


ENVS: dict[str, EnvSpec] = {
    "fork": EnvSpec("fork", _gym_maker("ilkit/Fork-v0"), ForkExpert),
    "fork-discrete": EnvSpec("fork-discrete", _gym_maker("ilkit/ForkDiscrete-v0"), ForkExpert),
    "track": EnvSpec("track", _gym_maker("ilkit/Track-v0"), TrackExpert),
    "lunarlander": EnvSpec("lunarlander", _lazy("ilkit.envs.lunarlander", "make_lunarlander"),
                           _lazy("ilkit.envs.lunarlander", "LunarLanderExpert"), {"continuous": False}),
    "lunarlander-continuous": EnvSpec("lunarlander-continuous", _lazy("ilkit.envs.lunarlander", "make_lunarlander"),
                                      _lazy("ilkit.envs.lunarlander", "LunarLanderExpert"), {"continuous": True}),
    "pusht": EnvSpec("pusht", _lazy("ilkit.envs.pusht", "make_pusht"), _lazy("ilkit.envs.pusht_expert", "PushTExpert")),
}
# prefix -> function(rest_of_name) -> EnvSpec, e.g. "metaworld/" -> spec for "push-v3"
PREFIXES: dict[str, Callable[[str], EnvSpec]] = {
    "metaworld/": _lazy("ilkit.envs.metaworld", "spec_for"),
}


def env_spec(name: str) -> EnvSpec:
    """Resolves an ENV name; unknown names are a one-line error listing what exists."""
    if name in ENVS:
        return ENVS[name]
    for prefix, resolve in PREFIXES.items():
        if name.startswith(prefix):
            return resolve(name[len(prefix):])
    if name in gym.registry:
        return EnvSpec(name, _gym_maker(name))
    known = ", ".join(sorted(ENVS) + [p + "<task>" for p in PREFIXES])
    raise IlkitError(f"unknown env {name!r}: use one of {known}, or a registered Gymnasium id")


def make_env(name: str, *, render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    """Builds env ``name``; ``kwargs`` override the spec's defaults (e.g. ``perturb=0.5`` for fork)."""
    spec = env_spec(name)
    try:
        return spec.make(render_mode=render_mode, **{**spec.kwargs, **kwargs})
    except (TypeError, ValueError) as e:
        if kwargs:
            raise IlkitError(f"env {name!r}: bad --env-kwargs {kwargs} ({e})") from None
        if render_mode is not None and "render" in str(e):
            raise IlkitError(f"env {name!r} cannot render {render_mode!r} frames ({e})") from None
        raise


def make_expert(name: str, env: gym.Env, kind: str = "scripted") -> Any:
    """The expert of env ``name`` bound to ``env``; only ``scripted`` exists until teleop lands."""
    if kind != "scripted":
        raise IlkitError(f"expert {kind!r} is not available: use --expert scripted")
    spec = env_spec(name)
    if spec.expert is None:
        raise IlkitError(f"env {name!r} has no scripted expert")
    return spec.expert(env)


def parse_env_kwargs(items: list[str] | None, option: str = "--env-kwargs") -> dict[str, Any]:
    """Parses ``key=value`` pairs; values are read as JSON when possible (numbers, booleans), else strings.
    ``option`` names the CLI option in the error (``--env-kwargs``, ``--head-kwargs``)."""
    import json

    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise IlkitError(f"{option} {item!r}: expected key=value")
        key, value = item.split("=", 1)
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out
