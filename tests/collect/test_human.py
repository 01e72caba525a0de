"""The person at a human gate: one input sample per step, hold and toggle, stop, pause, pacing, frame drops, a real window."""

import os

import numpy as np
import pytest

from ilkit.collect.devices import InputState
from ilkit.collect.human import HumanExpert, HumanGate, HumanSupervisor, OperatorStopped
from ilkit.envs.registry import make_env
from ilkit.errors import IlkitError

FORK_GAIN = 0.6  # fork's keyboard gain: Left held steers -0.6


class FakeScreen:
    """Returns a scripted list of input states, then idle ones; keeps what it was shown."""

    def __init__(self, states: list[InputState]) -> None:
        self.states, self.polls, self.shown = list(states), 0, []

    def poll(self) -> InputState:
        s = self.states[self.polls] if self.polls < len(self.states) else InputState()
        self.polls += 1
        return s

    def show(self, frame: np.ndarray, lines: list[str]) -> None:
        self.shown.append((frame.shape, lines))


class FakeClock:
    def __init__(self) -> None:
        self.now, self.sleeps = 0.0, []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += s


def held(*keys: str, pressed: tuple[str, ...] = ()) -> InputState:
    return InputState(held=frozenset(keys), pressed=pressed)


def supervised(states, device="keyboard", mode="hold", env_name="fork"):
    """A supervisor of a fork env on a scripted screen, on a fake clock (no real sleeping; drawing takes no time)."""
    env = make_env(env_name, render_mode="rgb_array")
    screen = FakeScreen(states)
    clock = FakeClock()
    sup = HumanSupervisor(env_name, env, device, fps=10.0, mode=mode, window=screen, clock=clock, sleep=clock.sleep)
    sup.attach(env)
    return sup, env, screen


def drive(sup, env, steps, seed=0):
    """Steps the env with the person's actions, asking expert then gate each step; returns (actions, in_control)."""
    expert, gate = HumanExpert(sup), HumanGate(sup)
    obs, _ = env.reset(seed=seed)
    expert.reset(seed=seed)
    gate.reset()
    actions, control = [], []
    for _ in range(steps):
        a = expert.act(obs)
        control.append(gate.update(obs, a, a))
        actions.append(a)
        obs, *_ = env.step(a)
    return np.array(actions), np.array(control)


def test_hold_mode_hands_control_to_the_person_while_space_is_held():
    states = [held("space", "Left", pressed=("space",) if i == 3 else ()) if 3 <= i < 6 else InputState() for i in range(8)]
    sup, env, screen = supervised(states)
    actions, control = drive(sup, env, 8)
    assert np.flatnonzero(control).tolist() == [3, 4, 5] and screen.polls == 8  # one sample per step
    np.testing.assert_allclose(actions[3:6, 0], -FORK_GAIN)
    np.testing.assert_allclose(actions[[0, 1, 2, 6, 7], 0], 0.0)  # no key: the person's reading is straight ahead
    assert sup.takeovers_rollout == 1 and sup.takeovers_round == 1
    whos = [lines[2] for _, lines in screen.shown]
    assert whos[3] == "!PERSON in control" and whos[2] == whos[6] == "!learner in control"
    assert any("take over    space (hold)" in line for line in screen.shown[0][1])
    assert HumanExpert(sup).kind == "human" and HumanExpert(sup).interface == "keyboard"


def test_toggle_mode_a_press_takes_over_and_the_next_hands_back():
    # a tap inside one poll (pressed, never seen held) toggles too; holding after a press does not toggle again
    states = [InputState()] * 2 + [held("space", pressed=("space",)), held("space"), held("Left")] + [InputState(pressed=("space",))] \
        + [InputState()] * 2
    sup, env, _ = supervised(states, mode="toggle")
    actions, control = drive(sup, env, 8)
    assert np.flatnonzero(control).tolist() == [2, 3, 4]
    assert actions[4, 0] == pytest.approx(-FORK_GAIN)
    assert sup.takeovers_rollout == 1


def test_a_new_rollout_hands_a_toggled_control_back_to_the_learner():
    sup, env, _ = supervised([InputState(pressed=("space",))], mode="toggle")
    _, control = drive(sup, env, 2)
    assert control.tolist() == [True, True]
    _, control = drive(sup, env, 2, seed=1)
    assert control.tolist() == [False, False] and sup.rollout == 2 and sup.takeovers_round == 1


@pytest.mark.parametrize("stop", [InputState(pressed=("Escape",)), InputState(pressed=("q",)), InputState(closed=True)])
def test_the_stop_key_or_a_closed_window_raises_before_the_step_acts(stop):
    sup, env, screen = supervised([InputState(), stop, InputState()])
    with pytest.raises(OperatorStopped) as e:
        drive(sup, env, 3)
    assert screen.polls == 2 and sup.step == 1 and "\n" not in str(e.value)
    assert isinstance(e.value, IlkitError)


def test_pause_holds_the_rollout_until_released():
    states = [InputState(), held("p"), held("p"), held("Left")]
    sup, env, screen = supervised(states)
    actions, _ = drive(sup, env, 2)
    assert screen.polls == 4 and sup.step == 2  # the paused samples are not steps
    assert [lines[2] for _, lines in screen.shown[1:3]] == ["!PAUSED", "!PAUSED"]
    assert actions[1, 0] == pytest.approx(-FORK_GAIN)


def test_the_gate_reads_the_sample_the_expert_took_at_this_step():
    sup, env, _ = supervised([])
    gate = HumanGate(sup)
    obs, _ = env.reset(seed=0)
    with pytest.raises(RuntimeError, match="before this step's HumanExpert.act"):
        gate.update(obs, np.zeros(1), np.zeros(1))
    HumanExpert(sup).act(obs)
    assert gate.update(obs, np.zeros(1), np.zeros(1)) is False
    with pytest.raises(RuntimeError):
        gate.update(obs, np.zeros(1), np.zeros(1))


def test_mouse_button_one_and_pad_rb_take_over():
    mouse = [InputState(buttons=frozenset({1, 3})), InputState(buttons=frozenset({3}))]  # button 3 (the gripper) never takes over
    sup, env, _ = supervised(mouse, device="mouse")
    _, control = drive(sup, env, 2)
    assert control.tolist() == [True, False]
    pad = [InputState(axes=(0.9, 0.0), pad_buttons=frozenset({5})), InputState(axes=(0.9, 0.0))]
    sup, env, _ = supervised(pad, device="gamepad")
    actions, control = drive(sup, env, 2)
    assert control.tolist() == [True, False] and actions[0, 0] > 0


def test_settings_an_env_refuses_fail_at_construction():
    lander = make_env("lunarlander")
    with pytest.raises(IlkitError, match="--device mouse points at a target"):
        HumanSupervisor("lunarlander", lander, "mouse", window=FakeScreen([]))
    fork = make_env("fork")
    for kw, message in ((dict(mode="sometimes"), "--gate-mode"), (dict(fps=0.0), "--fps must be > 0"), (dict(device="joystick"), "--device")):
        with pytest.raises(IlkitError, match=message):
            HumanSupervisor("fork", fork, **{"device": "keyboard", "window": FakeScreen([]), **kw})
    assert HumanSupervisor("fork", fork, window=FakeScreen([])).fps == 10.0  # the env's rate (fork: 10 steps a second)


def test_pacing_keeps_fps_and_slow_frames_are_dropped_not_waited_for():
    clock = FakeClock()

    class SlowScreen(FakeScreen):
        def __init__(self):
            super().__init__([])
            self.times = []

        def poll(self):
            self.times.append(clock.now)
            return super().poll()

        def show(self, frame, lines):
            super().show(frame, lines)
            clock.now += 0.25  # drawing takes 2.5 control periods

    env = make_env("fork", render_mode="rgb_array")
    screen = SlowScreen()
    sup = HumanSupervisor("fork", env, fps=10.0, window=screen, clock=clock, sleep=clock.sleep)
    sup.attach(env)
    drive(sup, env, 12)
    gaps = np.diff(screen.times)
    assert len(screen.times) == 12 and gaps.min() >= 0.1 - 1e-9  # never faster than fps
    assert gaps.max() <= 0.25 + 1e-9  # a slow frame delays one step by its own cost, no more
    assert len(screen.shown) == 3  # a frame only once twice its cost has passed since the last: steps 0, 4, 8


def test_a_real_window_drives_a_few_steps(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    pygame = pytest.importorskip("pygame")
    env = make_env("fork", render_mode="rgb_array")
    sup = HumanSupervisor("fork", env, fps=1e4)  # opens its own pygame window at the first frame
    sup.attach(env)
    expert, gate = HumanExpert(sup), HumanGate(sup)
    obs, _ = env.reset(seed=0)
    expert.reset(seed=0)
    try:
        expert.act(obs)  # the window opens here
        assert not gate.update(obs, np.zeros(1), np.zeros(1))
        for key in (pygame.K_SPACE, pygame.K_LEFT):
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0, unicode="", scancode=0))
        a = expert.act(obs)
        assert gate.update(obs, a, a) and a[0] == pytest.approx(-FORK_GAIN)
        pygame.event.post(pygame.event.Event(pygame.KEYUP, key=pygame.K_SPACE, mod=0, unicode="", scancode=0))
        expert.act(obs)
        assert not gate.update(obs, a, a)
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_ESCAPE, mod=0, unicode="", scancode=0))
        with pytest.raises(OperatorStopped, match="Escape"):
            expert.act(obs)
    finally:
        sup.close()
    assert sup.window is None and os.environ["SDL_VIDEODRIVER"] == "dummy"
