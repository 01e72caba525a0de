"""A real X window under Xvfb, driven by real input from xdotool: a fork episode from the keyboard and a
pusht episode from mouse drags, recorded by the ``ilkit record`` command as a person would run it.

``.ci/run`` installs ``xvfb`` and ``xdotool`` with apt-get where they are missing. Without both this
module skips and says so; with only one of them it fails (a half-installed setup should not pass silently).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ilkit.data import Dataset

XVFB, XDOTOOL = shutil.which("Xvfb"), shutil.which("xdotool")
if not XVFB and not XDOTOOL:
    pytest.skip("Xvfb and xdotool are not installed (apt-get install xvfb xdotool; .ci/run does)", allow_module_level=True)
pytest.importorskip("pygame")
ILKIT = [sys.executable, "-c", "from ilkit.cli import main; main()"]


@pytest.fixture(scope="module")
def display():
    assert XVFB and XDOTOOL, f"found only one of Xvfb ({XVFB}) and xdotool ({XDOTOOL}): install both"
    read, write = os.pipe()
    proc = subprocess.Popen([XVFB, "-displayfd", str(write), "-screen", "0", "1600x1200x24", "-nolisten", "tcp"],
                            pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


def x_env(display: str) -> dict[str, str]:
    env = dict(os.environ, DISPLAY=display, SDL_VIDEODRIVER="x11")
    env.pop("SDL_AUDIODRIVER", None)
    return env


def xdo(display: str, *args: str) -> str:
    return subprocess.run([XDOTOOL, *args], env=x_env(display), check=True, capture_output=True, text=True, timeout=30).stdout.strip()


def key_table(env: str, device: str) -> dict[str, str]:
    out = subprocess.run([*ILKIT, "record", env, "--device", device, "--keys", "--json"], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["keys"]


def start(display: str, args: list[str]) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([*ILKIT, "record", *args, "--json"], env=x_env(display), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    # by pid (SDL's WM_NAME is UTF-8, which xdotool's --name misses), and mapped (SDL makes a hidden window first)
    wid = xdo(display, "search", "--sync", "--onlyvisible", "--pid", str(proc.pid))
    xdo(display, "windowfocus", "--sync", wid.splitlines()[0])
    time.sleep(0.5)
    return proc, wid.splitlines()[0]


def finish(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def test_keyboard_records_a_fork_episode_in_a_real_window(display, tmp_path):
    keys = key_table("fork", "keyboard")
    proc, _ = start(display, ["fork", "--device", "keyboard", "--out", str(tmp_path / "d"), "--episodes", "1", "--fps", "20",
                              "--operator", "xdotool"])
    xdo(display, "key", keys["save"])  # start recording
    time.sleep(0.4)
    xdo(display, "keydown", keys["steer_left"])
    time.sleep(0.6)
    xdo(display, "keyup", keys["steer_left"])
    time.sleep(0.4)
    xdo(display, "key", keys["failure"])
    xdo(display, "key", keys["save"])
    rep = finish(proc)
    assert rep["saved"] == 1 and rep["episodes"] == 1
    ep = Dataset(tmp_path / "d").load_episode(0)
    assert ep.meta.interface == "keyboard" and ep.meta.source == "human" and ep.meta.success is False
    assert ep.meta.tags["operator"] == "xdotool" and ep.meta.tags["end_keys"][0] in ("save:n", "env:success")
    steer = ep.action[:, 0]
    assert (steer < -0.5).sum() >= 5 and np.all(np.isclose(steer, -0.6) | np.isclose(steer, 0.0))  # keys are on or off: the gain, or 0


def test_mouse_drags_the_pusht_target_in_a_real_window(display, tmp_path):
    from ilkit.envs.geometry import frame_geometry
    from ilkit.envs.registry import make_env

    env = make_env("pusht", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    geom = frame_geometry(env)
    scale = 2.0

    def window_px(world) -> tuple[int, int]:
        u, v = geom.to_pixel(np.asarray(world, float))
        return int(round((u + 0.5) * scale - 0.5)), int(round((v + 0.5) * scale - 0.5))

    keys = key_table("pusht", "mouse")
    proc, wid = start(display, ["pusht", "--device", "mouse", "--out", str(tmp_path / "d"), "--episodes", "1", "--fps", "10",
                                "--set", "scale=2"])
    agent = obs[:2].astype(float)
    toward = (np.array([256.0, 256.0]) - agent) / np.linalg.norm(np.array([256.0, 256.0]) - agent)
    path = [agent + 15.0 * i * toward for i in range(0, 8)]  # toward the table's centre, inside the frame
    for p in path:  # hovering on the agent starts recording; then the pointer leads it
        x, y = window_px(p)
        xdo(display, "mousemove", "--window", wid, str(x), str(y))
        time.sleep(0.25)
    time.sleep(0.3)
    xdo(display, "key", keys["save"])
    rep = finish(proc)
    assert rep["saved"] == 1
    ep = Dataset(tmp_path / "d").load_episode(0)
    assert ep.meta.interface == "mouse" and len(ep) >= 8
    final = path[-1]
    assert np.linalg.norm(ep.action[-1] - final) < 3.0  # the last target is where the pointer stopped (a window pixel is 1 unit)
    assert np.linalg.norm(ep.obs[-1][:2] - agent) > 40  # and the agent followed it
