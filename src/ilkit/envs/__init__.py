"""Built-in envs, adapters to external ones, and their experts."""

import gymnasium as gym

from ilkit.envs.fork import MAX_STEPS as _FORK_STEPS

for _id, _entry in (("ilkit/Fork-v0", "ilkit.envs.fork:ForkEnv"), ("ilkit/ForkDiscrete-v0", "ilkit.envs.fork:ForkDiscreteEnv")):
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, max_episode_steps=_FORK_STEPS)

if "ilkit/Track-v0" not in gym.registry:
    gym.register(id="ilkit/Track-v0", entry_point="ilkit.envs.track:TrackEnv")  # horizon is an env option

from ilkit.envs.registry import ENVS, PREFIXES, EnvSpec, env_spec, make_env, make_expert  # noqa: E402

__all__ = ["ENVS", "PREFIXES", "EnvSpec", "env_spec", "make_env", "make_expert"]
