"""Built-in envs, adapters to external ones, and their experts.

Importing this package registers ilkit's Gymnasium ids (``ilkit.registration``; ``import ilkit`` arranges that
too, without loading any env); optional packages (Meta-World, gym-pusht, Box2D) load only when their env is
made. Every built-in env but lunarlander also
gives image observations with ``obs="pixels"`` (``ilkit.envs.spaces``; per env: ``ilkit.envs.registry``).
"""

from ilkit.registration import BUILTIN_IDS, IDS, register_envs

register_envs()  # already done where ``import ilkit`` came before Gymnasium; idempotent

from ilkit.envs.registry import ENVS, PREFIXES, EnvSpec, env_spec, make_env, make_expert  # noqa: E402

__all__ = ["BUILTIN_IDS", "ENVS", "IDS", "PREFIXES", "EnvSpec", "env_spec", "make_env", "make_expert", "register_envs"]
