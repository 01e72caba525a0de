"""The recorder in a browser (``ilkit.collect.web``): the page's messages become the window's input states;
the server refuses requests without the token or from another site; the human gate runs behind it; and
headless Chromium, driven by Selenium, records a fork episode from key presses and a pusht episode from
a mouse drag through ``ilkit record --ui web``, as a person would.

The browser tests need Debian's ``chromium`` and ``chromedriver`` (``.ci/run`` installs them); without
both they skip and say so, with only one of them they fail. Selenium never downloads a driver here: the
service and the binary are given, and ``SE_OFFLINE`` keeps selenium-manager offline.
``ILKIT_WEB_SCREENSHOT=docs/guide/img/recorder-web.png`` also saves the fork page there (the guide's image).
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from ilkit.collect.web import WebScreen, browser_keysym, sdl_pad
from ilkit.data import Dataset

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None)
CHROMEDRIVER = shutil.which("chromedriver") or ("/usr/bin/chromedriver" if os.path.exists("/usr/bin/chromedriver") else None)
ILKIT = [sys.executable, "-c", "from ilkit.cli import main; main()"]


def request(url: str, body: dict | None = None, headers: dict[str, str] | None = None) -> tuple[int, bytes]:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers={**({"Content-Type": "application/json"} if body is not None else {}),
                                                          **(headers or {})})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


# ---- the server, without a browser ----
def test_browser_keys_are_the_windows_keysyms():
    assert [browser_keysym(k, c) for k, c in (("ArrowRight", "ArrowRight"), ("ArrowLeft", "ArrowLeft"), (" ", "Space"), ("Escape", "Escape"), ("Enter", "Enter"),
                                              ("N", "KeyN"), ("=", "Equal"), ("+", "Equal"), ("+", "NumpadAdd"), ("Backspace", "Backspace"))] == [
        "Right", "Left", "space", "Escape", "Return", "n", "equal", "plus", "KP_Add", "BackSpace"]


def test_a_standard_gamepad_reads_as_sdls_xbox_layout():
    axes, held = sdl_pad([0.5, -0.25, 0.1, 0.9], [1.0, 0, 0, 0, 0, 1.0, 0.0, 0.5] + [0.0] * 9)
    assert axes == (0.5, -0.25, -1.0, 0.1, 0.9, 0.0)  # LX LY LT RX RY RT; triggers from [0, 1] to [-1, 1]
    assert held == {0, 5}  # A and RB, as the gamepad device reads them


def test_page_messages_become_input_states():
    s = WebScreen("t", (50, 100), scale=2.0, port=0, announce=lambda line: None)
    try:
        s.feed({"client": "a", "hello": True, "events": [
            {"t": "down", "key": "ArrowLeft", "code": "ArrowLeft"}, {"t": "down", "key": "ArrowLeft", "code": "ArrowLeft"},
            {"t": "move", "x": 21, "y": 41, "w": 200, "h": 100}, {"t": "button", "b": 0, "down": True}, {"t": "wheel", "clicks": 1.0}]})
        st = s.poll()
        assert st.pressed == ("Left",) and st.held == {"Left"} and st.buttons == {1} and st.wheel == 1.0  # a repeat is no new press
        assert st.pointer == (10.25, 20.25)  # pixel centres at scale 2, as the window's (21 + 0.5) / 2 - 0.5
        s.feed({"client": "a", "events": [{"t": "down", "key": "+", "code": "Equal"}, {"t": "up", "key": "=", "code": "Equal"},
                                          {"t": "move", "x": 500, "y": 41, "w": 200, "h": 100}]})
        st = s.poll()
        assert st.pressed == ("plus",) and st.held == {"Left"} and st.wheel == 0.0 and st.pointer is None  # Shift let go first: still released
        assert s.feed({"client": "b", "hello": True})["active"] and not s.feed({"client": "a"})["active"]  # the newest page drives
        assert not s.poll().held and not s.poll().buttons  # a new page starts with nothing held
        s.feed({"client": "b", "events": [{"t": "down", "key": "Up", "code": "ArrowUp"}]})
        s._last_seen -= 2.0  # the page went quiet (a dropped tunnel)
        assert not s.poll().held
        with pytest.raises(ValueError, match="unknown event"):
            s.feed({"client": "b", "events": [{"t": "jump"}]})
    finally:
        s.close(linger=0)


def test_a_non_loopback_host_needs_the_token_and_posts_need_the_pages_origin():
    lines: list[str] = []
    s = WebScreen("t", (50, 100), host="0.0.0.0", port=0, wait=False, announce=lines.append)
    try:
        base = f"http://127.0.0.1:{s.port}/"
        assert s.token and f"?token={s.token}" in lines[0] and "anyone with this URL" in lines[0]
        assert request(base)[0] == 403 and request(base + "?token=wrong")[0] == 403
        status, body = request(base + f"?token={s.token}")
        assert status == 200 and b"<canvas" in body and s.token.encode() in body
        assert request(base + "frame?after=0")[0] == 403
        msg = {"client": "a", "hello": True}
        assert request(base + "input", msg)[0] == 403
        assert request(base + f"input?token={s.token}", msg, {"Origin": "http://evil.example"})[0] == 403
        status, body = request(base + f"input?token={s.token}", msg)
        assert status == 200 and json.loads(body)["active"]
    finally:
        s.close(linger=0)
    local = WebScreen("t", (50, 100), port=0, wait=False, announce=lines.append)
    try:
        assert local.token is None and f"ssh -L {local.port}:127.0.0.1:{local.port} HOST" in lines[1]
        assert request(f"http://127.0.0.1:{local.port}/")[0] == 200
        assert request(f"http://127.0.0.1:{local.port}/", headers={"Host": "evil.example"})[0] == 403  # DNS rebinding
    finally:
        local.close(linger=0)


def test_the_human_gate_runs_behind_the_web_page():
    from ilkit.collect.human import HumanExpert, HumanGate, HumanSupervisor
    from ilkit.envs.registry import make_env

    env = make_env("fork", render_mode="rgb_array")
    sup = HumanSupervisor("fork", env, fps=1e4, ui="web", port=0)
    sup.attach(env)
    expert, gate = HumanExpert(sup), HumanGate(sup)
    obs, _ = env.reset(seed=0)
    expert.reset(seed=0)
    first = threading.Thread(target=expert.act, args=(obs,))
    first.start()  # opens the page's server, then waits for a page
    try:
        for _ in range(200):
            if sup.window is not None:
                break
            time.sleep(0.05)
        url = f"http://127.0.0.1:{sup.window.port}/input"
        assert first.is_alive()  # nothing runs unseen
        assert request(url, {"client": "p", "hello": True})[0] == 200
        first.join(timeout=10)
        assert not gate.update(obs, np.zeros(1), np.zeros(1))
        request(url, {"client": "p", "events": [{"t": "down", "key": " ", "code": "Space"}, {"t": "down", "key": "ArrowLeft", "code": "ArrowLeft"}]})
        for _ in range(30):  # a frame (and its overlay) is drawn once twice its cost has passed since the last
            a = expert.act(obs)
            assert gate.update(obs, a, a) and a[0] < 0  # the person holds Space and steers left
            if any("PERSON in control" in line for line in json.loads(request(url, {"client": "p"})[1])["lines"]):
                break
            time.sleep(0.05)
        else:
            pytest.fail("the page's overlay never said the person is in control")
    finally:
        sup.close()
        env.close()


def test_dagger_routes_gate_ui_web_to_the_supervisor(tmp_path):
    from ilkit.algos.dagger import DaggerConfig, DaggerRun
    from ilkit.config import from_dict
    from ilkit.errors import IlkitError

    cfg = from_dict(DaggerConfig, {"env": "fork", "gate": {"kind": "human", "ui": "web", "port": 0}, "num_envs": 1}, "settings")
    run = DaggerRun(cfg, tmp_path / "run")
    assert run.supervisor is not None and (run.supervisor.ui, run.supervisor.port) == ("web", 0)
    with pytest.raises(IlkitError, match="need gate.kind human"):
        from_dict(DaggerConfig, {"env": "fork", "gate": {"kind": "auto", "ui": "web"}}, "settings")


# ---- a real browser ----
@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM and not CHROMEDRIVER:
        pytest.skip("chromium and chromedriver are not installed (apt-get install chromium chromium-driver; .ci/run does)")
    assert CHROMIUM and CHROMEDRIVER, f"found only one of chromium ({CHROMIUM}) and chromedriver ({CHROMEDRIVER}): install both"
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    os.environ.setdefault("SE_OFFLINE", "true")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1100,800"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=options)
    yield driver
    driver.quit()


def start(args: list[str]) -> tuple[subprocess.Popen, str]:
    """``ilkit record ... --ui web --set port=0 --json`` and the URL it prints."""
    proc = subprocess.Popen([*ILKIT, "record", *args, "--ui", "web", "--set", "port=0", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, SDL_VIDEODRIVER="dummy"))
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: lines.put(proc.stderr.readline()), daemon=True).start()
    line = lines.get(timeout=60)
    if not line.startswith("open http://127.0.0.1:"):
        proc.kill()
        pytest.fail(f"ilkit record --ui web printed {line!r}, not its URL: {proc.communicate()[1]}")
    return proc, line.split()[1]


def finish(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def open_page(driver, url: str):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(url)
    canvas = driver.find_element(By.ID, "view")
    WebDriverWait(driver, 30).until(lambda d: int(canvas.get_attribute("data-seq") or 0) > 0)  # a frame is drawn
    return canvas


def panel(driver) -> str:
    return driver.execute_script("return document.getElementById('panel').innerText")


def wait_panel(driver, *words: str) -> str:
    """The panel's text once it shows every word (its lines come by the input loop, apart from the frames)."""
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.support.ui import WebDriverWait

    try:
        WebDriverWait(driver, 30).until(lambda d: all(w in panel(d) for w in words))
    except TimeoutException:
        pytest.fail(f"the page's panel never showed {words}: {panel(driver)!r}")
    return panel(driver)


def test_key_presses_in_chromium_record_a_fork_episode(browser, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    proc, url = start(["fork", "--mode", "teleop", "--device", "keyboard", "--out", str(tmp_path / "d"), "--episodes", "1", "--fps", "20",
                       "--operator", "chromium"])
    try:
        open_page(browser, url)
        wait_panel(browser, "RESETTING", "save")  # the overlay and the key table
        ActionChains(browser).send_keys("n").perform()  # start recording
        time.sleep(0.4)
        ActionChains(browser).key_down(Keys.ARROW_LEFT).pause(0.6).key_up(Keys.ARROW_LEFT).perform()
        wait_panel(browser, "RECORDING")
        shot = os.environ.get("ILKIT_WEB_SCREENSHOT")
        browser.save_screenshot(shot or str(tmp_path / "page.png"))
        ActionChains(browser).send_keys(Keys.BACKSPACE).pause(0.3).send_keys("n").perform()  # mark a failure, save
        rep = finish(proc)
    finally:
        proc.kill()
    assert rep["saved"] == 1 and rep["episodes"] == 1
    ep = Dataset(tmp_path / "d").load_episode(0)
    assert ep.meta.interface == "keyboard" and ep.meta.source == "human" and ep.meta.success is False
    assert ep.meta.tags["operator"] == "chromium" and ep.meta.tags["end_keys"][0] == "save:n"
    steer = ep.action[:, 0]
    assert (steer < -0.5).sum() >= 5 and np.all(np.isclose(steer, -0.6) | np.isclose(steer, 0.0))  # keys on or off: the gain, or 0


def test_a_mouse_drag_in_chromium_records_a_pusht_episode(browser, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    from ilkit.envs.geometry import frame_geometry
    from ilkit.envs.registry import make_env

    env = make_env("pusht", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    geom = frame_geometry(env)
    h, w = env.render().shape[:2]
    proc, url = start(["pusht", "--device", "mouse", "--out", str(tmp_path / "d"), "--episodes", "1", "--fps", "10"])
    try:
        canvas = open_page(browser, url)
        rect = browser.execute_script("const r = arguments[0].getBoundingClientRect(); return [r.width, r.height];", canvas)

        def css(world) -> np.ndarray:  # offset from the canvas centre, in CSS pixels (Selenium's origin)
            u, v = geom.to_pixel(np.asarray(world, float))
            return np.round([(u + 0.5) * rect[0] / w - 0.5 - rect[0] / 2, (v + 0.5) * rect[1] / h - 0.5 - rect[1] / 2]).astype(int)

        agent = obs[:2].astype(float)
        toward = (np.array([256.0, 256.0]) - agent) / np.linalg.norm(np.array([256.0, 256.0]) - agent)
        path = [agent + 15.0 * i * toward for i in range(8)]
        at = css(path[0])
        chain = ActionChains(browser).move_to_element_with_offset(canvas, int(at[0]), int(at[1])).pause(0.4).click_and_hold()
        for p in path[1:]:
            step, at = css(p) - at, css(p)
            chain = chain.move_by_offset(int(step[0]), int(step[1])).pause(0.25)
        chain.pause(0.3).release().perform()
        ActionChains(browser).send_keys(Keys.ARROW_RIGHT).perform()  # save
        rep = finish(proc)
    finally:
        proc.kill()
    assert rep["saved"] == 1
    ep = Dataset(tmp_path / "d").load_episode(0)
    assert ep.meta.interface == "mouse" and len(ep) >= 8
    assert np.linalg.norm(ep.action[-1] - path[-1]) < 3.0  # the last target is where the drag ended (a CSS pixel is < 1 unit)
    assert np.linalg.norm(ep.obs[-1][:2] - agent) > 40  # and the agent followed it
