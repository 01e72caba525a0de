"""``import ilkit`` registers the Gymnasium ids without loading Gymnasium or any env, in either import order;
the lazy API names (PEP 562) load their modules on first use only."""

import os
import subprocess
import sys

import pytest

from ilkit import registration


def run_fresh(code: str) -> list[str]:
    """The lines ``code`` prints in a fresh interpreter on this one's path (nothing imported before it)."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    return out.stdout.split()


def test_gymnasium_make_works_after_a_bare_import_ilkit():
    lines = run_fresh("import sys, ilkit\n"
                      "print('gymnasium' in sys.modules)\n"
                      "import gymnasium\n"
                      "print('ilkit.envs' in sys.modules, type(gymnasium.__loader__).__module__.startswith('ilkit'))\n"
                      "env = gymnasium.make('ilkit/Fork-v0')\n"
                      "print(env.spec.id, env.spec.max_episode_steps, env.reset(seed=0)[0].shape)\n")
    # gymnasium is loaded only when the user imports it; the ids cost no env import; gymnasium keeps its loader
    assert lines == ["False", "False", "False", "ilkit/Fork-v0", "200", "(6,)"]


def test_ids_are_registered_when_gymnasium_came_first():
    out = run_fresh("import gymnasium, ilkit\nprint(','.join(sorted(i for i in gymnasium.registry if i.startswith('ilkit/'))))")
    assert out == [",".join(sorted(registration.IDS))]


def test_the_written_out_fork_limit_is_the_envs():
    from ilkit.envs.fork import MAX_STEPS

    assert registration.FORK_MAX_STEPS == MAX_STEPS


@pytest.mark.parametrize("gym_id", sorted(registration.IDS))
def test_every_entry_point_names_an_env_class(gym_id):
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    creator = load_env_creator(gym.spec(gym_id).entry_point)  # imports the module, not its optional package
    assert isinstance(creator, type) and issubclass(creator, gym.Env)


def test_api_names_load_on_first_use_only():
    lines = run_fresh("import sys, ilkit\n"
                      "print('torch' in sys.modules, sorted(set(ilkit.__all__) - set(dir(ilkit))))\n"
                      "ilkit.train\n"
                      "print('torch' in sys.modules, ilkit.collect.__name__, ilkit.Dataset.__module__, callable(ilkit.collect.collect))\n")
    assert lines == ["False", "[]", "True", "ilkit.collect", "ilkit.data.dataset", "True"]
    import ilkit

    assert {"collect", "Dataset", "train", "evaluate", "dagger", "load_policy"} <= set(ilkit.__all__)
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        ilkit.nonsense  # noqa: B018
