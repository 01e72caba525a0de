"""Built-in envs, adapters to external ones, and their experts.

Importing this package registers the built-in Gymnasium ids (``register_envs``); optional packages
(Meta-World, gym-pusht, Box2D) load only when their env is made. Every built-in env but lunarlander also
gives image observations with ``obs="pixels"`` (``ilkit.envs.spaces``; per env: ``ilkit.envs.registry``).
"""

import gymnasium as gym

from ilkit.envs.fork import MAX_STEPS as _FORK_STEPS

BUILTIN_IDS = ("ilkit/Fork-v0", "ilkit/ForkDiscrete-v0", "ilkit/Track-v0")


def register_envs() -> None:
    """Registers ``BUILTIN_IDS`` with Gymnasium; ids already registered are left as they are (idempotent)."""
    for gym_id, entry, steps in (("ilkit/Fork-v0", "ilkit.envs.fork:ForkEnv", _FORK_STEPS),
                                 ("ilkit/ForkDiscrete-v0", "ilkit.envs.fork:ForkDiscreteEnv", _FORK_STEPS),
                                 ("ilkit/Track-v0", "ilkit.envs.track:TrackEnv", None)):  # track's horizon is an env option
        if gym_id not in gym.registry:
            gym.register(id=gym_id, entry_point=entry, max_episode_steps=steps)


register_envs()

from ilkit.envs.registry import ENVS, PREFIXES, EnvSpec, env_spec, make_env, make_expert  # noqa: E402

__all__ = ["BUILTIN_IDS", "ENVS", "PREFIXES", "EnvSpec", "env_spec", "make_env", "make_expert", "register_envs"]
