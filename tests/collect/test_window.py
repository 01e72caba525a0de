"""The pygame window headless (SDL's dummy driver): events posted to pygame's queue become input states,
and ``ilkit record``'s loop records from them."""

from __future__ import annotations

import numpy as np
import pytest

pygame = pytest.importorskip("pygame")

from ilkit.collect.record import RecordConfig, record  # noqa: E402
from ilkit.collect.window import Window, keysym  # noqa: E402
from ilkit.data import Dataset  # noqa: E402


def test_keysyms_are_xdotool_names():
    pygame.init()
    assert [keysym(k) for k in (pygame.K_RIGHT, pygame.K_SPACE, pygame.K_ESCAPE, pygame.K_RETURN, pygame.K_n, pygame.K_EQUALS)] == [
        "Right", "space", "Escape", "Return", "n", "equal"]


def test_poll_tracks_held_keys_pointer_and_buttons():
    w = Window("test", (100, 50), scale=2.0)
    try:
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_LEFT, mod=0, unicode="", scancode=0))
        pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=(21, 41), rel=(0, 0), buttons=(0, 0, 0)))
        pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=(21, 41), button=1))
        s = w.poll()
        assert s.pressed == ("Left",) and s.held == {"Left"} and s.buttons == {1} and s.pointer == (10.25, 20.25)  # pixel centres: (21 + 0.5) / 2 - 0.5
        pygame.event.post(pygame.event.Event(pygame.KEYUP, key=pygame.K_LEFT, mod=0, unicode="", scancode=0))
        pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=(500, 41), rel=(0, 0), buttons=(0, 0, 0)))
        s = w.poll()
        assert s.pressed == () and not s.held and s.pointer is None  # outside the frame (over the panel)
        w.show(np.zeros((50, 100, 3), np.uint8), ["hello", "!warning"])
        pygame.event.post(pygame.event.Event(pygame.QUIT))
        assert w.poll().closed
    finally:
        w.close()


class Scripted(Window):
    """A window that posts pygame events at given control steps before polling."""

    script: dict[int, list] = {}

    def poll(self):
        self.n = getattr(self, "n", 0) + 1
        for e in self.script.get(self.n, []):
            pygame.event.post(e)
        return super().poll()


def key(kind, k):
    return pygame.event.Event(kind, key=k, mod=0, unicode="", scancode=0)


def test_record_loop_saves_a_steered_episode_and_a_screenshot(tmp_path, monkeypatch):
    import ilkit.collect.window as window

    Scripted.script = {2: [key(pygame.KEYDOWN, pygame.K_n)], 3: [key(pygame.KEYDOWN, pygame.K_RIGHT)],
                       8: [key(pygame.KEYUP, pygame.K_RIGHT)], 12: [key(pygame.KEYDOWN, pygame.K_RETURN)],
                       13: [key(pygame.KEYDOWN, pygame.K_n)]}
    monkeypatch.setattr(window, "Window", Scripted)
    rep = record(RecordConfig(env="fork", episodes=1, fps=200, operator="pygame-events"), tmp_path / "d",
                 screenshot=tmp_path / "shot.png", max_steps=100)
    assert rep.saved == 1 and rep.episodes_in_dataset == 1 and (tmp_path / "shot.png").stat().st_size > 1000
    ep = Dataset(tmp_path / "d").load_episode(0)
    assert ep.meta.success is True and ep.meta.tags["end_keys"] == ["save:n", "mark:success"]
    assert len(ep) == 11 and np.allclose(ep.action[1:6, 0], 0.6) and np.allclose(ep.action[6:, 0], 0.0)
