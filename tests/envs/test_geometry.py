import numpy as np
import pytest

from ilkit.envs import make_env
from ilkit.envs.geometry import ForkGeometry, PushTGeometry, frame_geometry
from ilkit.errors import IlkitError


def centroid(mask: np.ndarray) -> np.ndarray:
    """(u, v) mean of the True pixels of an (H, W) mask."""
    rows, cols = np.nonzero(mask)
    assert len(rows), "the colour is not in the frame"
    return np.array([cols.mean(), rows.mean()])


def colour(frame: np.ndarray, rgb, tol: int = 0) -> np.ndarray:
    return np.all(np.abs(frame.astype(int) - rgb) <= tol, axis=-1)


def test_fork_pixels_are_draw_forks():
    env = make_env("fork", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([0.8], np.float32))  # swerve so the car is off the centre line
    geometry, frame = frame_geometry(env), env.render()
    assert isinstance(geometry, ForkGeometry) and geometry.frame_shape == frame.shape[:2]
    car, obstacle = env.unwrapped._state[:2], env.unwrapped.obstacle
    u, v = np.round(geometry.to_pixel(car)).astype(int)
    assert tuple(frame[v, u]) == (60, 120, 230), "the car's pixel has the car's colour"
    # the discs are centred on their rounded pixel, so their centroids are that pixel exactly
    np.testing.assert_array_equal(centroid(colour(frame, (60, 120, 230))), np.round(geometry.to_pixel(car)))
    np.testing.assert_array_equal(centroid(colour(frame, (200, 50, 50))), np.round(geometry.to_pixel(obstacle)))
    points = np.random.default_rng(0).uniform([-2.5, -0.5], [2.5, 10.5], size=(4, 5, 2))
    assert geometry.to_pixel(points).shape == (4, 5, 2)
    np.testing.assert_allclose(geometry.to_world(geometry.to_pixel(points)), points, atol=1e-12)
    np.testing.assert_allclose(geometry.to_pixel([[-2.5, 10.5], [2.5, -0.5]]), [[0, 0], [200, 440]])


def test_envs_without_a_geometry_and_bad_inputs_are_one_line():
    with pytest.raises(IlkitError, match="env TrackEnv has no frame geometry: only fork, pusht"):
        frame_geometry(make_env("track"))
    geometry = frame_geometry(make_env("fork-discrete"))
    with pytest.raises(IlkitError, match="world must have shape \\(..., 2\\), got \\(3,\\)"):
        geometry.to_pixel(np.zeros(3))
    with pytest.raises(IlkitError, match="a pixel is already a world point, drop z"):
        geometry.to_world(np.zeros(2), z=0.1)


def test_pusht_table_to_frame_is_the_resize_without_a_flip():
    pytest.importorskip("gym_pusht")
    env = make_env("pusht", render_mode="rgb_array")  # 256 x 256
    # agent low-left, block high-right: a flipped or unscaled map would land far from the disc
    obs, _ = env.reset(seed=0, options={"reset_to_state": [120.0, 380.0, 380.0, 150.0, 0.3]})
    geometry, frame = frame_geometry(env), env.render()
    assert isinstance(geometry, PushTGeometry) and geometry.frame_shape == frame.shape[:2] == (256, 256)
    agent = geometry.to_pixel(obs[:2])
    np.testing.assert_allclose(agent, [59.75, 189.75])
    u, v = np.round(agent).astype(int)
    assert tuple(frame[v, u]) == (78, 126, 255), "the agent's pixel is inside the disc (its light RoyalBlue core)"
    disc = colour(frame, (78, 126, 255), tol=3) | colour(frame, (65, 105, 225), tol=3)
    np.testing.assert_allclose(centroid(disc), agent, atol=0.5)
    points = np.random.default_rng(0).uniform(0, 512, size=(7, 2))
    np.testing.assert_allclose(geometry.to_world(geometry.to_pixel(points)), points, atol=1e-9)
    np.testing.assert_allclose(geometry.to_pixel([[-0.5, -0.5], [511.5, 511.5]]), [[-0.5, -0.5], [255.5, 255.5]])
    env.close()


def hand_marker(frame: np.ndarray) -> np.ndarray:
    """Centroid of the magenta marker ``test_metaworld_*`` puts on the hand."""
    f = frame.astype(int)
    return centroid((f[..., 0] > 150) & (f[..., 2] > 150) & (f[..., 1] < 90))


def test_metaworld_projection_lands_on_the_rendered_hand():
    pytest.importorskip("metaworld")
    env = make_env("metaworld/push-v3", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    base = env.unwrapped
    geometry = frame_geometry(env)
    h, w = geometry.frame_shape
    hand, table = obs[:3].astype(np.float64), np.array([0.0, 0.6, 0.0])
    for p in (hand, table):
        u, v = geometry.to_pixel(p)
        assert 0 <= u < w and 0 <= v < h
    # A magenta ball at the hand body's origin (the observed hand): find it in frames with the hand in two corners
    # of its reach. Each lies 15-30 px from the frame's centre lines, so a wrong flip, mirror or axis misses it.
    marker = base.model.site("endEffector").id
    base.model.site_pos[marker] = 0.0
    base.model.site_size[marker] = 0.015
    base.model.site_rgba[marker] = (1.0, 0.0, 1.0, 1.0)
    seen, projected = [], []
    for action, steps in (((-1, -1, 1, 0), 15), ((1, 1, -1, 0), 30)):
        for _ in range(steps):
            obs, *_ = env.step(np.array(action, np.float32))
        frame = env.render()
        assert frame.shape[:2] == geometry.frame_shape
        seen.append(hand_marker(frame))
        projected.append(geometry.to_pixel(obs[:3]))
        np.testing.assert_allclose(projected[-1], seen[-1], atol=1.5)
    moved, predicted = seen[1] - seen[0], projected[1] - projected[0]
    assert np.linalg.norm(moved) > 20 and moved @ predicted > 0.95 * np.linalg.norm(moved) * np.linalg.norm(predicted)
    env.close()


def test_metaworld_pixel_rays_meet_the_plane_through_the_hand():
    pytest.importorskip("metaworld")
    env = make_env("metaworld/push-v3")
    obs, _ = env.reset(seed=1)
    geometry = frame_geometry(env)
    hand = obs[:3].astype(np.float64)
    points = np.random.default_rng(0).uniform([-0.4, 0.4, 0.0], [0.4, 0.9, 0.3], size=(3, 4, 3))
    pixels = geometry.to_pixel(points)
    assert pixels.shape == (3, 4, 2)
    np.testing.assert_allclose(geometry.to_world(pixels, z=points[..., 2]), points, atol=1e-6)
    np.testing.assert_allclose(geometry.to_world(geometry.to_pixel(hand)), hand, atol=1e-6)  # z: the hand's height
    on_table = geometry.to_world(np.array([[20.0, 100.0], [140.0, 150.0]]), z=0.0)
    np.testing.assert_allclose(on_table[:, 2], 0.0, atol=1e-12)
    assert np.isnan(geometry.to_pixel(np.array([3.0, -1.0, 2.0]))).all(), "behind the camera"
    assert np.isnan(geometry.to_world(np.array([80.0, 150.0]), z=5.0)).all(), "a downward ray never meets a plane above"
    env.close()
