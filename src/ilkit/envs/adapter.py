"""The base of the adapters to external envs (gym-pusht's PushT, Meta-World, Gymnasium's LunarLander).

An adapter builds the env it adapts and wraps it: ``gym.Wrapper`` gives the attribute forwarding and
``unwrapped`` (the external env, which the experts read). It is not a wrapper one applies to a given env,
though, so its ``spec`` is its own: its Gymnasium id (``ilkit.registration``) and the arguments it was built
with (``gymnasium.utils.RecordConstructorArgs``). ``spec.make()`` (Gymnasium's ``check_env`` render and close
checks, ``gymnasium.make`` of a saved spec) therefore rebuilds the adapter from those arguments, instead of
the external env with the adapter applied to it as a wrapper (which cannot be done: it takes no env).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec


class Adapter(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """``Adapter(env, **arguments)``: ``env`` the external env just built, ``arguments`` the subclass's
    constructor arguments (all of them, by name), which its ``spec`` rebuilds it from."""

    gym_id: ClassVar[str]
    """The adapter's Gymnasium id (registered by ``ilkit.registration``)."""

    def __init__(self, env: gym.Env, **arguments: Any) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, **arguments)
        gym.Wrapper.__init__(self, env)

    @property
    def spec(self) -> EnvSpec:
        """The adapter as ``gymnasium.make`` would have built it bare (no step limit, checker or order wrapper
        of its own; those wrap it from outside and add themselves to this spec)."""
        return EnvSpec(id=self.gym_id, entry_point=f"{type(self).__module__}:{type(self).__name__}",
                       kwargs=dict(self._saved_kwargs), max_episode_steps=None, order_enforce=False,
                       disable_env_checker=True)
