"""The env registry: ilkit's Gymnasium ids are there wherever an env is made (and after ``import ilkit``)."""

import os
import subprocess
import sys

import pytest


def run_fresh(code: str) -> str:
    """stdout of ``code`` run in a fresh interpreter on this one's path (nothing imported before it)."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}).stdout.strip()


@pytest.mark.parametrize("code", [
    "from ilkit.envs import make_env; print(make_env('fork').spec.id)",
    "from ilkit.envs.registry import make_env; print(make_env('fork').spec.id)",
    "import gymnasium as gym, ilkit.envs; print(gym.make('ilkit/Fork-v0').spec.id)",
    "import gymnasium as gym; print(gym.make('ilkit.envs:ilkit/Fork-v0').spec.id)",
    "import ilkit, gymnasium as gym; print(gym.make('ilkit/Fork-v0').spec.id)",  # more in tests/test_registration.py
])
def test_fork_is_registered_on_every_path_that_makes_it(code):
    assert run_fresh(code) == "ilkit/Fork-v0"


def test_register_envs_is_idempotent_and_keeps_the_step_limits():
    import gymnasium as gym

    from ilkit.envs import BUILTIN_IDS, register_envs
    from ilkit.envs.fork import MAX_STEPS

    register_envs()
    register_envs()
    assert all(i in gym.registry for i in BUILTIN_IDS)
    assert gym.registry["ilkit/Fork-v0"].max_episode_steps == MAX_STEPS
    assert gym.registry["ilkit/Track-v0"].max_episode_steps is None, "track's horizon is an env option"


def test_an_env_that_cannot_render_says_so_in_one_line():
    import warnings

    from ilkit.envs.registry import make_env
    from ilkit.errors import IlkitError

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(IlkitError, match="cannot render 'rgb_array' frames"):
            make_env("track", render_mode="rgb_array")
