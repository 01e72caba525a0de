import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ilkit.envs import make_env, make_expert
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_expert


@pytest.mark.parametrize("gym_id", ["ilkit/Fork-v0", "ilkit/ForkDiscrete-v0"])
def test_check_env(gym_id):
    check_env(gym.make(gym_id).unwrapped)


@pytest.mark.parametrize("name", ["fork", "fork-discrete"])
def test_expert_succeeds_and_splits_sides(name):
    report, _ = evaluate_expert(name, 100, seed=123)
    assert report.success_rate >= 0.98
    assert 0.35 <= report.left_fraction <= 0.65 and report.left_fraction + report.right_fraction == pytest.approx(1)


def test_expert_labels_follow_a_learner_that_committed_to_the_other_side():
    from ilkit.envs.experts import ForkExpert

    def label(side, x, heading, y=4.0):  # obstacle at (0, 5): y = 4 is inside the swing
        expert = ForkExpert(make_env("fork"))
        expert.side = side
        return expert.steering(np.array([x, y, heading, 1.0, -x, 5.0 - y]))

    # Centred and straight: the state is ambiguous and the label follows the episode's side (two modes).
    assert label(-1.0, 0.0, 0.0) < -0.5 and label(1.0, 0.0, 0.0) > 0.5
    # Left of centre and heading left: both sides' labels steer left (one mode), and mirrored.
    assert label(-1.0, -0.05, -0.3) < -0.5 and label(1.0, -0.05, -0.3) < -0.5
    assert label(-1.0, 0.05, 0.3) > 0.5 and label(1.0, 0.05, 0.3) > 0.5
    # Near the obstacle's line and leaning either way, on either half, the label follows the lean (one mode) ...
    assert label(1.0, 0.05, -0.05) < -0.5 and label(-1.0, -0.05, 0.05) > 0.5
    # ... and a lean under LEAN_HEADING is no lean: the episode's side decides.
    small = ForkExpert.LEAN_HEADING / 2
    assert label(1.0, 0.0, -small) > 0.5 and label(-1.0, 0.0, small) < -0.5
    # Heading back toward the centre while on its own side's half (as the expert does after passing) keeps the side.
    assert label(1.0, 0.2, -0.3, y=5.2) > 0.5 and label(-1.0, -0.2, 0.3, y=5.2) < -0.5
    # Before the swing, a heading is corrected toward the centre line whatever the side.
    assert label(1.0, -0.05, -0.3, y=2.0) == label(-1.0, -0.05, -0.3, y=2.0)
    assert label(1.0, -0.05, -0.3, y=2.0) > 0.5
    # Just before the decision point (within EARLY of it), a car already swerving is let through to that side.
    early = 5.0 - ForkExpert.DECIDE - ForkExpert.EARLY / 2
    assert label(1.0, -0.05, -0.3, y=early) < -0.5 and label(-1.0, -0.05, -0.3, y=early) < -0.5
    assert label(1.0, 0.05, 0.3, y=early) > 0.5 and label(-1.0, 0.05, 0.3, y=early) > 0.5
    # ... but one driving straight there is still on the approach: no swerve yet, whatever the side.
    assert abs(label(1.0, 0.0, 0.0, y=early)) < 0.1 and label(1.0, 0.0, 0.0, y=early) == label(-1.0, 0.0, 0.0, y=early)


def test_the_experts_own_demos_never_use_the_learner_state_rules(monkeypatch):
    from ilkit.envs.experts import ForkExpert

    def own_actions(seed):
        env = make_env("fork")
        expert = ForkExpert(env)
        obs, _ = env.reset(seed=seed)
        expert.reset(seed=seed)
        actions, done = [], False
        while not done:
            a = expert.act(obs)
            actions.append(float(a[0]))
            obs, _, term, trunc, _ = env.step(a)
            done = term or trunc
        return actions

    with_rules = [own_actions(s) for s in range(20)]
    monkeypatch.setattr(ForkExpert, "EARLY", -100.0)  # the early-swerve window never opens
    monkeypatch.setattr(ForkExpert, "COMMIT_HEADING", 100.0)  # no heading ever counts as committed
    monkeypatch.setattr(ForkExpert, "LEAN_HEADING", 100.0)  # ... or as leaning
    assert [own_actions(s) for s in range(20)] == with_rules


def test_seeding_is_reproducible():
    env = make_env("fork")
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    c, _ = env.reset(seed=6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_driving_straight_hits_the_obstacle():
    env = make_env("fork")
    env.reset(seed=0)
    for _ in range(200):
        _, r, term, trunc, info = env.step(np.zeros(1, np.float32))
        if term or trunc:
            break
    assert term and info["collision"] and not info["is_success"] and r < 0


def test_render_and_perturbation():
    env = make_env("fork", render_mode="rgb_array", perturb=1.0)
    env.reset(seed=1)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    expert = make_expert("fork", env)
    expert.reset(seed=0)
    obs, _ = env.reset(seed=1)
    seen = None
    for _ in range(200):
        obs, _, term, trunc, info = env.step(expert.act(obs))
        seen = seen or info["perturbation"]
        if term or trunc:
            break
    assert seen in ("push", "obstacle")


def drive_expert(seed: int, **env_kwargs):
    """The scripted expert through one episode: (info at the end, x before and after each step, obstacle x)."""
    env = make_env("fork", **env_kwargs)
    expert = make_expert("fork", env)
    expert.reset(seed=seed)
    obs, _ = env.reset(seed=10_000 + seed)
    xs = []
    for _ in range(200):
        before = float(obs[0])
        obs, _, term, trunc, info = env.step(expert.act(obs))
        xs.append((before, float(obs[0]), float(obs[5])))
        if term or trunc:
            break
    return info, xs, float(env.unwrapped.obstacle[0])


def test_gust_lands_after_the_decision_toward_the_obstacle_and_the_expert_recovers():
    from ilkit.envs.experts import ForkExpert

    successes = 0
    for seed in range(20):
        info, xs, ox = drive_expert(seed, gust=1.0)
        assert info["perturbation"] == "gust"
        # the step with the gust: a lateral jump far larger than one step's travel (SPEED * DT = 0.1)
        (t,) = [i for i, (a, b, _) in enumerate(xs) if abs(b - a) > 0.2]
        before, after, dy = xs[t]
        assert 0 < dy < ForkExpert.DECIDE  # after the expert has swerved, before the obstacle
        assert abs(after - ox) < abs(before - ox) and (after - ox) * (before - ox) > 0  # toward the line, not across
        successes += info["is_success"]
    assert successes >= 19  # the closed-loop expert steers around it
    clean, _, _ = drive_expert(3)
    assert clean["perturbation"] is None  # gust=0 (the default): no gust


def test_gust_zero_leaves_episodes_as_they_were():
    np.testing.assert_array_equal(np.array(drive_expert(4, gust=0.0)[1]), np.array(drive_expert(4)[1]))
    with pytest.raises(IlkitError, match="gust must be a probability"):
        make_env("fork", gust=1.5)


def test_unknown_env_is_one_line():
    with pytest.raises(IlkitError, match="unknown env 'nope'"):
        make_env("nope")
