"""obs="pixels": every env's Dict space and observations, seeding, what the images show, and the scripted
experts acting from pixel-observation envs (they read the full state from their env)."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ilkit.envs import make_env, make_expert
from ilkit.envs.spaces import IMAGE, STATE, image_keys, is_pixel_space
from ilkit.errors import IlkitError

# name, env kwargs, expected state shape, image shape, package
ENVS = [
    ("fork", {}, (2,), (96, 44, 3), None),
    ("fork-discrete", {"image_size": 64}, (2,), (64, 29, 3), None),
    ("track", {"horizon": 30}, (1,), (64, 64, 3), None),
    ("pusht", {}, (2,), (96, 96, 3), "gym_pusht"),
    ("metaworld/reach-v3", {"image_size": 32, "max_steps": 20}, (4,), (32, 32, 3), "metaworld"),
]


def pixel_env(name, kwargs, package, **more):
    if package:
        pytest.importorskip(package)
    return make_env(name, obs="pixels", **kwargs, **more)


def is_blue(px) -> bool:
    r, g, b = (int(c) for c in px)
    return b > r + 60 and b > g + 30


@pytest.mark.parametrize("name, kwargs, state_shape, image_shape, package", ENVS, ids=[e[0] for e in ENVS])
def test_space_observations_and_seeding(name, kwargs, state_shape, image_shape, package):
    env = pixel_env(name, kwargs, package)
    space = env.observation_space
    assert is_pixel_space(space) and image_keys(space) == [IMAGE] and set(space.spaces) == {STATE, IMAGE}
    assert space[STATE].shape == state_shape and space[STATE].dtype == np.float32
    assert space[IMAGE].shape == image_shape and space[IMAGE].dtype == np.uint8
    if not name.startswith("metaworld"):  # check_env's resets and steps are slow with MuJoCo; the rest is below
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_env(env, skip_render_check=True, skip_close_check=True)  # those two: tests/envs/test_check_env.py
    a, info = env.reset(seed=11)
    assert not info.get("is_success", False) and space.contains(a)  # track says it at the end only
    assert a[STATE].dtype == np.float32 and a[IMAGE].dtype == np.uint8 and a[IMAGE].flags.c_contiguous
    images = [a[IMAGE]]
    for _ in range(3):
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
        assert space.contains(obs) and isinstance(reward, float)
        images.append(obs[IMAGE])
    assert not np.array_equal(images[0], images[-1]), "the picture follows the state"
    assert images[0] is not images[1] and np.array_equal(images[0], a[IMAGE]), "each step returns a fresh image"
    b, _ = env.reset(seed=11)
    c, _ = env.reset(seed=12)
    np.testing.assert_array_equal(a[IMAGE], b[IMAGE])
    np.testing.assert_array_equal(a[STATE], b[STATE])
    assert not np.array_equal(a[IMAGE], c[IMAGE]), "another seed, another picture"
    other = pixel_env(name, kwargs, package)
    np.testing.assert_array_equal(other.reset(seed=11)[0][IMAGE], a[IMAGE])
    other.close()
    env.close()


@pytest.mark.parametrize("name, package", [("fork", None), ("track", None), ("pusht", "gym_pusht"),
                                           ("metaworld/reach-v3", "metaworld")])
def test_nonsense_obs_is_one_line(name, package):
    if package:
        pytest.importorskip(package)
    with pytest.raises(IlkitError) as e:
        make_env(name, obs="nonsense")
    assert "obs must be one of" in str(e.value) and "pixels" in str(e.value) and "\n" not in str(e.value)


def test_fork_image_shows_car_and_obstacle_where_they_are():
    env = make_env("fork", obs="pixels")
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(np.array([0.8], np.float32))  # off the centre line
    painter, base = env.unwrapped._painter, env.unwrapped
    u, v = np.round(painter.pixel(*base._state[:2])).astype(int)
    assert is_blue(obs[IMAGE][v, u]), "the car's pixel is blue"
    u, v = np.round(painter.pixel(*base.obstacle)).astype(int)
    assert tuple(obs[IMAGE][v, u]) == (200, 50, 50), "the obstacle's centre is red"
    assert obs[STATE][0] == pytest.approx(base._state[2]) and obs[STATE][1] == 1.0, "state: heading, speed"
    # the car moving by a fraction of a pixel changes the picture (anti-aliased, not snapped to the grid)
    before = obs[IMAGE]
    after = env.step(np.array([0.0], np.float32))[0][IMAGE]
    assert np.count_nonzero(np.any(before != after, axis=-1)) >= 2


def test_track_image_is_centred_on_the_car_and_shows_the_lane():
    env = make_env("track", obs="pixels", noise=0.0)
    obs, _ = env.reset(seed=0)
    painter = env.unwrapped._painter
    u, v = (int(round(p)) for p in painter.car_pixel)
    assert is_blue(obs[IMAGE][v, u]) and is_blue(obs[IMAGE][v, u + 1]), "the car straddles the middle columns"
    for _ in range(5):
        obs, *_ = env.step(np.array([1.0], np.float32))  # drive off the centre line to the right
    err = env.unwrapped.state_observation(obs)[0]
    row = obs[IMAGE][v + 2].astype(int)  # just below the car: the lane under it
    grey = np.flatnonzero((np.abs(row - (90, 90, 95)) <= 2).all(axis=1))
    lane_centre = (grey.min() + grey.max()) / 2
    assert err > 0.3 and lane_centre == pytest.approx(painter.car_pixel[0] - err * painter.scale, abs=1.0)


def drive(env, expert, seed, limit=500):
    """The expert through one episode: (final info, actions)."""
    obs, _ = env.reset(seed=seed)
    expert.reset(seed=seed)
    actions = []
    for _ in range(limit):
        a = expert.act(obs)
        actions.append(np.asarray(a, np.float64).reshape(-1))
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    return info, np.array(actions)


@pytest.mark.parametrize("name, kwargs, package", [
    ("fork", {}, None), ("fork-discrete", {}, None), ("track", {"horizon": 60, "noise": 0.2}, None),
    ("metaworld/reach-v3", {"image_size": 32}, "metaworld"),
])
def test_scripted_experts_act_from_pixel_envs_as_from_state_envs(name, kwargs, package):
    env = pixel_env(name, kwargs, package)
    info, actions = drive(env, make_expert(name, env), seed=3)
    assert info["is_success"]
    state_env = make_env(name, **{k: v for k, v in kwargs.items() if k != "image_size"})
    _, state_actions = drive(state_env, make_expert(name, state_env), seed=3)
    np.testing.assert_array_equal(actions, state_actions)  # the same episode, action for action
    env.close()
    state_env.close()


def test_an_expert_bound_to_another_env_is_one_line():
    a, b = make_env("fork", obs="pixels"), make_env("fork", obs="pixels")
    expert = make_expert("fork", a)
    with pytest.raises(IlkitError, match="no observation yet"):
        expert.act(b.reset(seed=0)[0])  # a was never reset (the parallel runner's probe env)
    a.reset(seed=1)
    with pytest.raises(IlkitError, match="not this env's last one"):
        expert.act(b.step(np.array([0.9], np.float32))[0])
    track_a, track_b = make_env("track", obs="pixels"), make_env("track", obs="pixels")
    track_a.reset(seed=0)  # the same state (track's is a constant speed), another road: the image tells them apart
    with pytest.raises(IlkitError, match="not this env's last one"):
        make_expert("track", track_a).act(track_b.reset(seed=1)[0])
    with pytest.raises(IlkitError, match="ForkExpert.risk reads a state observation"):
        type(expert).risk(b.reset(seed=0)[0])


def test_pusht_pixels_keep_the_state_envs_dynamics_and_render():
    pytest.importorskip("gym_pusht")
    pix = make_env("pusht", obs="pixels", render_mode="rgb_array", size=96)
    state = make_env("pusht", render_mode="rgb_array", size=96)
    p, pinfo = pix.reset(seed=4)
    s, sinfo = state.reset(seed=4)
    assert pinfo["coverage"] == sinfo["coverage"]
    np.testing.assert_array_equal(p[STATE], s[:2])
    np.testing.assert_array_equal(pix.get_wrapper_attr("state_observation")(p), s)
    u, v = np.round((s[:2] + 0.5) * 96 / 512 - 0.5).astype(int)
    assert is_blue(p[IMAGE][v, u]), "the agent's pixel is blue"
    for _ in range(3):
        action = s[:2] + np.float32(30.0)
        p, _, _, _, pinfo = pix.step(action)
        s, _, _, _, sinfo = state.step(action)
        assert pinfo["coverage"] == sinfo["coverage"] and pinfo["is_success"] == sinfo["is_success"]
        np.testing.assert_array_equal(p[STATE], s[:2])
    np.testing.assert_array_equal(pix.render(), state.render())
    assert make_env("pusht", obs="pixels").render() is None, "no render_mode, no frame"
    expert = make_expert("pusht", pix)  # the push planner reads the state of the env it is bound to
    expert.reset(seed=3)
    pix_obs, _ = pix.reset(seed=3)
    state_obs, _ = state.reset(seed=3)
    twin = make_expert("pusht", state)
    twin.reset(seed=3)
    np.testing.assert_array_equal(expert.act(pix_obs), twin.act(state_obs))


def test_metaworld_render_is_unchanged_beside_the_pixel_camera():
    pytest.importorskip("metaworld")
    pix = make_env("metaworld/reach-v3", obs="pixels", image_size=32, render_mode="rgb_array", size=64)
    state = make_env("metaworld/reach-v3", render_mode="rgb_array", size=64)
    pix.reset(seed=2)
    state.reset(seed=2)
    for _ in range(2):
        action = np.array([0.5, 0.2, -0.1, 0.0], np.float32)
        p, *_ = pix.step(action)
        s, *_ = state.step(action)
        np.testing.assert_array_equal(pix.render(), state.render())  # both GL contexts in use, each frame right
    np.testing.assert_array_equal(p[STATE], s[:4])
    np.testing.assert_array_equal(pix.get_wrapper_attr("state_observation")(p), s)
    arm = (p[IMAGE][..., 0] > 120) & (p[IMAGE][..., 1] < 60)
    assert arm.sum() > 10, "the red arm is in the picture"
    pix.close()
    state.close()


def test_space_helpers_name_the_cameras():
    box = gym.spaces.Box(-1, 1, (3,), np.float32)
    cam = gym.spaces.Box(0, 255, (8, 8, 3), np.uint8)
    two = gym.spaces.Dict({STATE: box, "image.wrist": cam, IMAGE: cam, "depth": gym.spaces.Box(0, 1, (8, 8))})
    assert image_keys(two) == [IMAGE, "image.wrist"] and is_pixel_space(two)
    assert not is_pixel_space(box) and image_keys(box) == []
    assert not is_pixel_space(gym.spaces.Dict({STATE: box, IMAGE: gym.spaces.Box(0, 1, (8, 8, 3))})), "float image"
    assert not is_pixel_space(gym.spaces.Dict({IMAGE: cam})), "no state"


@pytest.mark.parametrize("name, package", [("fork", None), ("pusht", "gym_pusht")])
def test_person_in_view_covers_the_agent_and_mask_hides_it_alike(name, package):
    """person=hand draws skin over the agent's pixel; person=mask paints the same region black whether the
    hand is there or not, so masked demos and masked evaluation see the same pictures."""
    from ilkit.envs.render import MASK, SKIN

    views = {p: pixel_env(name, {}, package, person=p).reset(seed=3)[0][IMAGE] for p in ("none", "hand", "mask")}
    env = pixel_env(name, {}, package)
    env.reset(seed=3)
    base = env.unwrapped
    if name == "fork":
        u, v = base._painter.pixel(*base._state[:2])
    else:
        u, v = (np.asarray(base.agent.position) + 0.5) * 96 / 512 - 0.5
    at = (int(round(v)), int(round(u)))
    assert tuple(views["hand"][at]) == SKIN and tuple(views["mask"][at]) == MASK
    changed = (views["hand"] != views["none"]).any(-1)
    masked = (views["mask"] != views["none"]).any(-1)
    assert 0 < changed.sum() < changed.size / 4
    assert (masked <= changed).all() and masked.sum() >= 0.9 * changed.sum(), "the mask is the hand-and-arm silhouette"
    env.close()


def test_person_needs_pixels_and_a_known_mode():
    for kwargs in ({"person": "hand"}, {"obs": "pixels", "person": "glove"}):
        with pytest.raises(IlkitError) as e:
            make_env("fork", **kwargs)
        assert "person must be one of none, hand, mask" in str(e.value) and "\n" not in str(e.value)
