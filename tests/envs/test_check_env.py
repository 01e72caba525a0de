"""Gymnasium's own ``check_env`` on every env the registry makes, as ``make_env`` returns it (not its
``.unwrapped``): the built-in envs and the adapters, state and pixel observations, and every ilkit
Gymnasium id as ``gymnasium.make`` builds it. Its render and close checks rebuild each env from its spec
(``ilkit.envs.adapter``), so they check that the spec is the env's own."""

import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

from ilkit.envs import ENVS, make_env
from ilkit.registration import IDS

PACKAGE = {"pusht": "gym_pusht", "lunarlander": "Box2D", "lunarlander-continuous": "Box2D", "metaworld": "metaworld"}
SMALL = {"track": {"horizon": 30}, "metaworld/reach-v3": {"max_steps": 20}}
PIXELS = {"fork", "fork-discrete", "track", "pusht", "metaworld/reach-v3"}
# MuJoCo's human mode opens a window (no display here; ``MetaWorldEnv.render`` is tested in test_metaworld.py)
NO_WINDOW = {"metaworld/reach-v3"}

CASES = [(name, obs) for name in [*ENVS, "metaworld/reach-v3"] for obs in ("state", "pixels") if obs == "state" or name in PIXELS]


def require(name: str) -> None:
    package = PACKAGE.get(name.split("/")[0])
    if package:
        pytest.importorskip(package)


def checked(env: gym.Env, render: bool = True) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # check_env's advice (a wrapped env, infinite bounds) is not a failure
        check_env(env, skip_render_check=not render)


@pytest.mark.parametrize("name, obs", CASES, ids=[f"{n}-{o}" for n, o in CASES])
def test_check_env_passes_on_what_make_env_returns(name, obs):
    require(name)
    kwargs = {**SMALL.get(name, {}), **({"obs": "pixels"} if obs == "pixels" else {})}
    if obs == "pixels" and name.startswith("metaworld"):
        kwargs["image_size"] = 32
    env = make_env(name, **kwargs)
    checked(env, render=name not in NO_WINDOW)
    spec = env.spec
    assert spec is not None and spec.id.startswith("ilkit/"), "every env ilkit makes has its ilkit id"
    assert all(spec.kwargs.get(k) == v for k, v in kwargs.items()), "the spec rebuilds this env, options included"
    env.close()


@pytest.mark.parametrize("gym_id", sorted(IDS))
def test_every_ilkit_id_makes_an_env_that_passes_check_env(gym_id):
    kwargs = {"task": "reach-v3", "max_steps": 20} if gym_id == "ilkit/MetaWorld-v0" else {}
    require({"ilkit/PushT-v0": "pusht", "ilkit/LunarLander-v0": "lunarlander", "ilkit/MetaWorld-v0": "metaworld"}.get(gym_id, ""))
    env = gym.make(gym_id, **kwargs)
    checked(env, render=gym_id != "ilkit/MetaWorld-v0")
    assert env.spec.id == gym_id
    remade = env.spec.make()  # the outer wrappers' spec rebuilds the same stack
    assert type(remade.unwrapped) is type(env.unwrapped) and str(remade) == str(env)
    env.close()
    remade.close()
