"""Track-v0: horizon option, the expert follows the road, and an open-loop bias drifts."""

import numpy as np
import pytest

from ilkit.envs.registry import make_env, make_expert
from ilkit.errors import IlkitError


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


def test_noise_is_seeded_and_the_expert_corrects_it():
    env = make_env("track", horizon=200, noise=0.3)
    expert = make_expert("track", env)
    a, _ = rollout(env, expert.act, seed=3)
    b, _ = rollout(env, expert.act, seed=3)
    assert np.array_equal(a, b) and np.abs(a).max() > 0.01  # reproducible, and the noise does move the car
    assert np.abs(a).max() < 0.1  # feedback keeps the error stationary: about DT * noise / sqrt(1 - 0.25)


def test_noise_without_feedback_is_a_random_walk():
    env = make_env("track", horizon=400, noise=0.3)
    finals = np.array([rollout(env, lambda o: np.array([o[1]], np.float32), seed=s)[0][-1] for s in range(40)])
    assert np.std(finals) == pytest.approx(0.1 * 0.3 * np.sqrt(400), rel=0.35)  # std grows like sqrt(T)


def test_negative_noise_is_refused():
    with pytest.raises(IlkitError, match="env 'track': bad --env-kwargs {'noise': -1} \\(noise must be >= 0"):
        make_env("track", noise=-1)
