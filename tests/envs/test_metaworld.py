import numpy as np
import pytest

from ilkit.envs import make_env, make_expert
from ilkit.errors import IlkitError
from tests.envs.contract import check_adapter


@pytest.fixture(scope="module")
def reach():
    env = check_adapter("metaworld/reach-v3")
    yield env
    env.close()


def run_expert(env, expert, seed: int, limit: int = 500) -> tuple[dict, int]:
    obs, info = env.reset(seed=seed)
    for t in range(limit):
        action = expert.act(obs)
        assert env.action_space.contains(action), "expert actions are clipped to the action space"
        obs, _, term, trunc, info = env.step(action)
        if term or trunc:
            break
    return info, t + 1


def test_adapter_contract_and_seeded_goals(reach):
    assert reach.observation_space.shape == (39,) and reach.action_space.shape == (4,)
    goals = {tuple(reach.reset(seed=s)[0][-3:].round(4)) for s in range(5)}
    assert len(goals) == 5, "every seed draws its own goal"


@pytest.mark.parametrize("task", ["reach-v3", "push-v3", "drawer-close-v3"])
def test_scripted_expert_succeeds_and_ends_the_episode(task, reach):
    env = reach if task == "reach-v3" else make_env(f"metaworld/{task}")
    expert = make_expert(f"metaworld/{task}", env)
    for seed in (0, 1):
        info, steps = run_expert(env, expert, seed)
        assert info["is_success"] and info["success"] == 1.0 and steps < 500


def test_continue_after_success():
    env = make_env("metaworld/reach-v3", end_on_success=False, max_steps=120)
    info, steps = run_expert(env, make_expert("metaworld/reach-v3", env), seed=0)
    env.close()
    assert steps == 120 and info["is_success"], "success is remembered while the episode goes on"


def test_unknown_task_and_bad_limit_are_one_line():
    with pytest.raises(IlkitError, match="unknown Meta-World task 'pushh-v3'"):
        make_env("metaworld/pushh-v3")
    with pytest.raises(IlkitError, match="max_steps must be in"):
        make_env("metaworld/reach-v3", max_steps=501)


def test_relative_observation_appends_goal_and_object_offsets():
    full = make_env("metaworld/reach-v3")
    rel = make_env("metaworld/reach-v3", obs="relative")
    assert rel.observation_space.shape == (48,)
    a, _ = full.reset(seed=3)
    b, _ = rel.reset(seed=3)
    assert rel.observation_space.contains(b)
    assert np.array_equal(a, b[:39]), "the first 39 dimensions are the full observation"
    hand, obj, goal = a[0:3], a[4:7], a[36:39]
    np.testing.assert_allclose(b[39:], np.concatenate([goal - hand, obj - hand, goal - obj]), atol=1e-6)
    info, steps = run_expert(rel, make_expert("metaworld/reach-v3", rel), seed=3)
    assert info["is_success"] and steps < 500, "the expert reads the first 39 dimensions"
    full.close()
    rel.close()
    with pytest.raises(IlkitError, match="obs must be one of full, relative, pixels, got 'rel'"):
        make_env("metaworld/reach-v3", obs="rel")


def reach_obs(hand, prev, goal) -> np.ndarray:
    obs = np.zeros(39, dtype=np.float32)
    obs[0:3], obs[18:21], obs[36:39] = hand, prev, goal
    return obs


def test_reach_risk_fires_on_a_stop_or_a_retreat_short_of_the_goal_only():
    from ilkit.envs.metaworld import ReachExpert

    reach_risk = ReachExpert.risk

    goal = np.array([0.0, 0.8, 0.2])
    short = goal + [0.0, 0.0, 0.02]  # the hand 2 cm above the goal: fingertips 2.5 cm below it, inside
    far = goal - [0.0, 0.1, 0.0]
    assert reach_risk(reach_obs(far, far, goal)) is False, "the first frame after reset has not moved yet"
    assert reach_risk(reach_obs(far, far - [0.0, 0.0001, 0.0], goal)) is True, "stopped 10 cm short"
    assert reach_risk(reach_obs(far, far - [0.0, 0.005, 0.0], goal)) is False, "moving toward the goal"
    assert reach_risk(reach_obs(far, far + [0.0, 0.005, 0.0], goal)) is True, "moving away from it"
    assert reach_risk(reach_obs(short, short - [0.0, 0.0001, 0.0], goal)) is False, "stopped, but the fingertips are in"
    below = goal - [0.0, 0.0, 0.02]  # the hand 2 cm *below* the goal leaves the fingertips 6.5 cm from it
    assert reach_risk(reach_obs(below, below - [0.0, 0.0001, 0.0], goal)) is True


def test_reach_risk_never_fires_on_the_expert_and_only_reach_has_one(reach):
    from ilkit.algos.dagger.gates import expert_risk
    from ilkit.envs.metaworld import MetaWorldExpert, ReachExpert
    from ilkit.envs.registry import env_spec

    reach_risk = ReachExpert.risk
    assert env_spec("metaworld/reach-v3").risk is reach_risk and env_spec("metaworld/push-v3").risk is None
    expert = make_expert("metaworld/reach-v3", reach)
    assert isinstance(expert, ReachExpert) and expert_risk(expert) is reach_risk
    push = make_env("metaworld/push-v3")
    assert type(make_expert("metaworld/push-v3", push)) is MetaWorldExpert and env_spec("metaworld/push-v3").expert is MetaWorldExpert
    with pytest.raises(IlkitError, match="ReachExpert supervises metaworld/reach-v3, not metaworld/push-v3"):
        ReachExpert(push)
    push.close()
    for seed in (0, 1, 1000):
        obs, _ = reach.reset(seed=seed)
        fired = [reach_risk(obs)]
        for _ in range(500):
            obs, _, term, trunc, info = reach.step(expert.act(obs))
            fired.append(reach_risk(obs))
            if term or trunc:
                break
        assert info["is_success"] and not any(fired), f"seed {seed}"
        # the same start, the hand left where it is: the stop is seen within a few steps
        obs, _ = reach.reset(seed=seed)
        stopped = [reach_risk(reach.step(np.zeros(4, dtype=np.float32))[0]) for _ in range(5)]
        assert any(stopped), f"seed {seed}"


def test_reach_action_cost_is_the_distance_left_to_the_goal_in_full_steps(reach):
    from ilkit.algos.dagger.gates import regret_deviation
    from ilkit.envs.metaworld import ReachExpert

    reach_action_cost = ReachExpert.action_cost

    goal = np.array([0.0, 0.8, 0.2])
    far = reach_obs(goal - [0.0, 0.1, 0.0], goal - [0.0, 0.1, 0.0], goal)  # 10 cm short along y: 10 full steps
    toward, sideways = np.array([0.0, 1.0, 0.0, 0.0]), np.array([0.2, 1.0, 0.0, 0.0])
    assert reach_action_cost(far, np.zeros(4)) == pytest.approx(10.0, rel=1e-5)
    assert reach_action_cost(far, toward) == pytest.approx(9.0, rel=1e-5)
    assert reach_action_cost(far, [0.0, 3.0, 0.0, 0.0]) == pytest.approx(9.0, rel=1e-5), "clipped as the env clips"
    assert reach_action_cost(far, -toward) == pytest.approx(11.0, rel=1e-5)
    expert = make_expert("metaworld/reach-v3", reach)
    assert expert.action_cost is reach_action_cost
    regret = regret_deviation(expert, discrete=False)
    assert regret(far, sideways, toward) == pytest.approx(0.0022, abs=1e-4), "0.2 sideways far away gives up little"
    assert regret(far, -toward, toward) == pytest.approx(2.0, rel=1e-5), "turning back gives up two steps"
    push = make_env("metaworld/push-v3")
    with pytest.raises(IlkitError, match="has no action_cost"):
        regret_deviation(make_expert("metaworld/push-v3", push), discrete=False)
    push.close()
