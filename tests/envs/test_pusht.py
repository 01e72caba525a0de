import numpy as np
import pytest

from ilkit.envs import make_env, make_expert
from ilkit.envs.pusht_expert import GOAL, PushTExpert
from tests.envs.contract import check_adapter

pytest.importorskip("gym_pusht")


def test_adapter_contract_and_coverage():
    env = check_adapter("pusht")
    assert env.observation_space.shape == (5,) and env.action_space.shape == (2,)
    obs, info = env.reset(seed=0)
    assert 0.0 <= info["coverage"] <= 1.0
    # Park the agent where it is: the block does not move and coverage stays what it was.
    _, reward, term, _, info2 = env.step(obs[:2].astype(np.float32))
    assert info2["coverage"] == pytest.approx(info["coverage"], abs=1e-6) and not term and not info2["is_success"]


def test_render_and_the_registered_expert():
    env = make_env("pusht", render_mode="rgb_array", size=96)
    env.reset(seed=0)
    assert env.render().shape == (96, 96, 3)
    expert = make_expert("pusht", env)
    assert isinstance(expert, PushTExpert) and expert.kind == "scripted" and expert.interface == "scripted"
    np.testing.assert_array_equal(env.unwrapped.goal_pose, GOAL)  # the pose the planner steers to


def _episode(seed: int, steps: int = 300) -> tuple[list[np.ndarray], dict, PushTExpert]:
    env = make_env("pusht")
    expert = make_expert("pusht", env)
    obs, info = env.reset(seed=seed)
    expert.reset(seed=seed)
    actions = []
    for _ in range(steps):
        actions.append(expert.act(obs))
        obs, _, term, _, info = env.step(actions[-1])
        if term:
            break
    return actions, info, expert


@pytest.mark.parametrize("seed", [1002, 1010])
def test_the_expert_succeeds_within_the_step_limit(seed):
    actions, info, expert = _episode(seed)
    assert info["is_success"] and info["coverage"] > 0.95 and len(actions) < 300
    a = np.stack(actions)
    assert a.dtype == np.float32 and a.shape[1] == 2 and (a >= 0).all() and (a <= 512).all()
    # Its simulator predicts the env: a plan (one push) is replayed, not remade every step.
    assert expert.plans < len(actions) / 4


def test_the_expert_is_deterministic_given_the_seed():
    first, _, _ = _episode(1003, steps=40)
    again, _, _ = _episode(1003, steps=40)
    np.testing.assert_array_equal(np.stack(first), np.stack(again))


def _state(env) -> tuple:
    u = env.unwrapped
    return (tuple(u.agent.position), tuple(u.agent.velocity), tuple(u.block.position), u.block.angle,
            tuple(u.block.velocity), u.block.angular_velocity, u.space.current_time_step, u.n_contact_points)


def test_planning_leaves_the_env_untouched():
    env = make_env("pusht")
    expert = make_expert("pusht", env)
    obs, _ = env.reset(seed=1001)
    expert.reset(seed=1001)
    for _ in range(12):  # into contact with the block, where the state has velocities
        before = _state(env)
        action = expert.act(obs)
        assert _state(env) == before
        obs, *_ = env.step(action)
    stranger = np.array([100.0, 400.0, 300.0, 200.0, 1.0], np.float32)  # not the env's state: planned from obs alone
    before = _state(env)
    assert expert.act(stranger).shape == (2,) and _state(env) == before
