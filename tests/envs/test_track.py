"""Track-v0: horizon option, the expert follows the road, and an open-loop bias drifts."""

import numpy as np
import pytest

from ilkit.envs.registry import make_env, make_expert


def rollout(env, policy, seed=0):
    obs, _ = env.reset(seed=seed)
    errs, done, info = [], False, {}
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        errs.append(info["lateral_error"])
        assert r == pytest.approx(-info["lateral_error"] ** 2)
        done = term or trunc
    return np.array(errs), info


@pytest.mark.parametrize("horizon", [7, 60])
def test_episode_lasts_exactly_the_horizon(horizon):
    env = make_env("track", horizon=horizon)
    errs, info = rollout(env, make_expert("track", env).act)
    assert len(errs) == horizon and "is_success" in info


def test_expert_stays_in_lane_and_seeds_change_the_road():
    env = make_env("track", horizon=200)
    errs, info = rollout(env, make_expert("track", env).act)
    assert info["is_success"] and np.abs(errs).max() < 0.05
    assert env.reset(seed=0)[0][1] != env.reset(seed=1)[0][1]  # each seed its own road


def test_feed_forward_with_a_small_bias_drifts_without_feedback():
    env = make_env("track", horizon=200)
    errs, info = rollout(env, lambda o: np.array([o[1] + 0.1], np.float32))  # slope + eps, no correction
    assert errs[-1] == pytest.approx(0.1 * 0.1 * 200, rel=0.05) and not info["is_success"]
    expert = make_expert("track", env)
    errs, _ = rollout(env, lambda o: expert.act(o) + 0.1)  # the same eps with feedback stays bounded
    assert np.abs(errs).max() < 0.05
