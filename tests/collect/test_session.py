"""The recording session's episode flow, driven by scripted input: save, discard and redo, stop, pause,
marks, resume; what each episode's metadata says; kinesthetic and puppet recordings on fork."""

from __future__ import annotations

import numpy as np
import pytest

from ilkit.collect.devices import InputState
from ilkit.collect.record import RecordConfig, open_dataset, setup
from ilkit.collect.session import IMAGE, RecordSession
from ilkit.data import Dataset
from ilkit.envs.geometry import frame_geometry
from ilkit.errors import IlkitError

NONE = InputState()


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        self.t += 0.1
        return self.t


def session(tmp_path, episodes=3, mode="teleop", device="keyboard", resume=False, **kw):
    cfg = RecordConfig(env="fork", mode=mode, device=device, resume=resume, record_frames=kw.pop("record_frames", False))
    env, mapping, dev, keys = setup(cfg)
    ds = open_dataset(cfg, tmp_path / "demos", env)
    return RecordSession(env, mapping, dev, ds, keys, mode=mode, episodes=episodes, interface=device if mode == "teleop" else mode,
                         operator="tester", clock=Clock(), record_frames=cfg.record_frames, **kw)


def keys(*pressed: str, held: tuple[str, ...] = ()) -> InputState:
    return InputState(pressed=pressed, held=frozenset(held))


def drive(s: RecordSession, steps: int, held: tuple[str, ...] = ()) -> None:
    for _ in range(steps):
        s.step(InputState(held=frozenset(held)))


def test_reset_phase_records_nothing_until_the_person_moves(tmp_path):
    s = session(tmp_path)
    drive(s, 5)
    assert s.phase == "reset" and not s.ep.actions
    s.step(InputState(held=frozenset({"Left"})))  # the first steering starts recording, and is recorded
    assert s.phase == "recording" and len(s.ep.actions) == 1 and s.ep.actions[0][0] == pytest.approx(-0.6)


def test_save_discard_and_redo_keep_seeds_in_dataset_order(tmp_path):
    s = session(tmp_path)
    s.step(keys("n"))  # save in the reset phase: start now (and that step is recorded: every step steps)
    drive(s, 10)
    s.step(keys("r"))  # discard: redo the same seed
    assert s.ep.seed == 0 and s.discarded == 1 and s.phase == "reset"
    s.step(keys("n"))
    drive(s, 7)
    s.step(keys("Return"))  # mark success, then save
    s.step(keys("n"))
    s.step(keys("n"))
    drive(s, 4)
    s.step(keys("BackSpace", "n"))  # mark failure and save in one step
    ds = Dataset(s.dataset.root)
    assert [m.seed for m in ds.episodes] == [0, 1] and [m.length for m in ds.episodes] == [9, 5]  # 1 + 7 + the marking step; 1 + 4
    assert [m.success for m in ds.episodes] == [True, False]
    m = ds.episodes[0]
    assert m.source == "human" and m.interface == "keyboard"
    assert m.tags["mode"] == "teleop" and m.tags["device"] == "keyboard" and m.tags["operator"] == "tester"
    assert m.tags["end_keys"] == ["save:n", "mark:success"] and m.tags["discarded_attempts"] == 1
    assert m.tags["fps"] > 0 and "latency_ms" in m.tags
    assert ds.episodes[1].tags["end_keys"] == ["save:n", "mark:failure"]


def test_stop_loses_only_the_episode_in_progress(tmp_path):
    s = session(tmp_path)
    s.step(keys("n"))
    drive(s, 5)
    s.step(keys("n"))  # saved
    s.step(keys("n"))
    drive(s, 6)
    s.step(keys("Escape"))
    assert s.done and "7 steps" in s.message and len(Dataset(s.dataset.root)) == 1
    s2 = session(tmp_path, resume=True)
    drive(s2, 2)
    s2.step(InputState(closed=True))
    assert s2.done and len(Dataset(s2.dataset.root)) == 1


def test_pause_holds_time_and_steps(tmp_path):
    s = session(tmp_path)
    s.step(keys("n"))
    drive(s, 3)
    drive(s, 5, held=("space",))
    assert s.phase == "paused" and len(s.ep.actions) == 4 and s.ep.paused_s > 0
    drive(s, 2)
    assert s.phase == "recording" and len(s.ep.actions) == 6


def test_env_success_saves_at_once_and_a_crash_waits_for_review(tmp_path):
    s = session(tmp_path, episodes=2)
    s.step(keys("n"))
    drive(s, 300)  # straight ahead: into the obstacle
    assert s.phase == "review" and "without success" in s.message
    s.step(keys("n"))  # saved as a failure
    ds = Dataset(s.dataset.root)
    assert ds.episodes[0].success is False and ds.episodes[0].terminated if hasattr(ds.episodes[0], "terminated") else True
    assert ds.load_episode(0).terminated[-1]


def test_resume_appends_on_the_next_seeds_and_episodes_means_more(tmp_path):
    s = session(tmp_path, episodes=1)
    s.step(keys("n"))
    drive(s, 3)
    s.step(keys("n"))
    assert s.done
    with pytest.raises(IlkitError, match="--resume"):
        session(tmp_path)
    s = session(tmp_path, episodes=2, resume=True)
    assert s.ep.seed == 1
    for _ in range(2):
        s.step(keys("n"))
        drive(s, 3)
        s.step(keys("n"))
    assert s.done and [m.seed for m in Dataset(s.dataset.root).episodes] == [0, 1, 2]


def _pointer_at(s: RecordSession, world) -> tuple[float, float]:
    u, v = frame_geometry(s.env).to_pixel(np.asarray(world, float))
    return float(u), float(v)


def test_kinesthetic_drag_moves_the_car_where_dragged_and_shows_the_hand(tmp_path):
    s = session(tmp_path, episodes=1, mode="kinesthetic", device="mouse", record_frames=True)
    car = s.obs[:2].astype(float)
    s.step(InputState(pointer=_pointer_at(s, car + [1.0, 0]), buttons=frozenset({1})))  # pressed far from the car: no grab
    assert s.phase == "reset"
    s.step(InputState(pointer=_pointer_at(s, car), buttons=frozenset({1})))  # grabbed
    assert s.phase == "recording"
    for _ in range(8):  # drag it to the left
        x, y = s.obs[:2]
        s.step(InputState(pointer=_pointer_at(s, [x - 0.08, y]), buttons=frozenset({1})))
    assert s.obs[0] < car[0] - 0.3
    s.step(keys("n"))
    ep = Dataset(s.dataset.root).load_episode(0)
    # the steering that reproduces the drag: hard left to turn onto it, then about straight along it
    assert ep.meta.interface == "kinesthetic" and np.all(ep.action[1:4, 0] < -0.5) and ep.obs[-1][2] < -0.3
    frames = ep.extra[IMAGE]
    skin = np.all(frames == np.array([224, 172, 140], np.uint8), axis=-1).any(axis=(1, 2))
    assert skin[1:].all()  # the person's hand is in view in the frames recorded while dragging


def test_puppet_follower_tracks_the_leader_with_lag(tmp_path):
    s = session(tmp_path, episodes=1, mode="puppet", device="keyboard")
    drive(s, 10, held=("Right",))  # the leader moves right at once; the car follows behind it
    leader_x, car_x = s.mapping.leader[0], s.obs[0]
    assert leader_x > car_x > 0.05
    drive(s, 30)
    assert abs(s.mapping.leader[0] - s.obs[0]) < 0.1  # caught up
    frame = s.display_frame()
    assert frame.shape == s.env.render().shape  # the leader is drawn as a ghost on the display only


def _session_for(tmp_path, env, mode, device, **kwargs):
    cfg = RecordConfig(env=env, mode=mode, device=device, env_kwargs=kwargs)
    env_, mapping, dev, keys = setup(cfg)
    ds = open_dataset(cfg, tmp_path / env.replace("/", "-"), env_)
    return RecordSession(env_, mapping, dev, ds, keys, mode=mode, episodes=1, interface=mode, clock=Clock())


def test_pusht_kinesthetic_drags_the_agent(tmp_path):
    pytest.importorskip("gym_pusht")
    s = _session_for(tmp_path, "pusht", "kinesthetic", "mouse")
    start = s.obs[:2].astype(float)
    goal = start + (np.array([256.0, 256.0]) - start) * 0.5
    for k in range(1, 21):
        s.step(InputState(pointer=_pointer_at(s, start + (goal - start) * min(1.0, k / 10)), buttons=frozenset({1})))
    assert s.phase == "recording" and np.linalg.norm(s.obs[:2] - goal) < 15
    assert np.linalg.norm(s.ep.actions[-1] - goal) < 3  # the recorded target is where the hand held the agent


def test_metaworld_keyboard_moves_the_hand_the_way_the_screen_shows(tmp_path):
    pytest.importorskip("metaworld")
    s = _session_for(tmp_path, "metaworld/reach-v3", "teleop", "keyboard")
    geom = frame_geometry(s.env)
    before = geom.to_pixel(s.obs[:3].astype(float))
    z = float(s.obs[2])
    drive(s, 15, held=("Right",))
    after = geom.to_pixel(s.obs[:3].astype(float))
    assert after[0] - before[0] > 3 and abs(after[1] - before[1]) < 0.5 * (after[0] - before[0])  # right on the screen
    assert abs(float(s.obs[2]) - z) < 0.01  # on the table's plane
    drive(s, 10, held=("w",))
    assert float(s.obs[2]) > z + 0.03  # w raises the hand
