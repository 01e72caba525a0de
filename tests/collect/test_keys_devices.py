"""Key tables never collide with an env's steering keys; devices turn input states into commands."""

from __future__ import annotations

import numpy as np
import pytest

from ilkit.collect.devices import GamepadDevice, InputState, KeyboardDevice, MouseDevice
from ilkit.collect.keys import EPISODE_KEYS, key_table
from ilkit.collect.record import key_table_for
from ilkit.errors import IlkitError


@pytest.mark.parametrize("env,device", [("fork", "keyboard"), ("fork-discrete", "keyboard"), ("pusht", "keyboard"),
                                        ("pusht", "mouse"), ("lunarlander", "keyboard"), ("lunarlander-continuous", "gamepad"),
                                        ("fork", "gamepad")])
@pytest.mark.parametrize("gated", [False, True])
def test_no_episode_key_steers_and_every_action_has_a_key(env, device, gated):
    table = key_table_for(env, device, gated=gated)
    steering = set(table.controls.values()) | ({table.intervene} if table.intervene else set())
    bound = [k for keys in table.episode.values() for k in keys]
    assert not steering & set(bound) and len(bound) == len(set(bound))
    assert set(table.episode) == set(EPISODE_KEYS) and all(table.episode.values())
    js = table.to_json()
    assert {"save", "discard", "stop", "pause", "success", "failure", "intervene"} <= set(js)
    if gated:
        assert table.intervene is not None and table.episode["pause"] != ("space",) if device == "keyboard" else True


def test_fork_saves_with_n_because_it_steers_with_the_arrows():
    js = key_table_for("fork", "keyboard").to_json()
    assert js["save"] == "n" and js["discard"] == "r" and js["steer_right"] == "Right" and js["pause"] == "space"
    assert key_table_for("pusht", "mouse").to_json()["save"] == "Right"  # nothing steers with the arrows there
    gated = key_table_for("fork", "keyboard", gated=True).to_json()
    assert gated["intervene"] == "space" and gated["pause"] == "p"


def test_an_action_with_every_key_taken_is_an_error():
    with pytest.raises(IlkitError, match="'success'"):
        key_table({"x": "Return"}, "keyboard")


def test_keyboard_holds_quantize_and_gain_scales():
    dev = KeyboardDevice(("left", "right", "raise", "lower"), grip=True, gain=0.5)
    assert np.allclose(dev.poll(InputState(held=frozenset({"Right"}))).move, [0.5, 0, 0])
    assert np.allclose(dev.poll(InputState(held=frozenset({"Left", "Right"}))).move, 0)  # opposite keys cancel
    cmd = dev.poll(InputState(held=frozenset({"w"}), pressed=("plus", "g")))
    assert cmd.gain == pytest.approx(0.625) and cmd.move[2] == pytest.approx(0.625) and cmd.grip == 1.0
    for _ in range(20):
        dev.poll(InputState(pressed=("equal",)))  # Shift and = arrives as equal: still gain up, capped at 1
    assert dev.gain == 1.0


def test_mouse_and_gamepad_commands():
    mouse = MouseDevice()
    cmd = mouse.poll(InputState(pointer=(10.0, 20.0), buttons=frozenset({1}), wheel=2))
    assert cmd.engaged and cmd.pointer == (10.0, 20.0) and cmd.wheel == 2
    assert mouse.poll(InputState(buttons=frozenset({3}))).grip == 1.0 and mouse.poll(InputState(buttons=frozenset({3}))).grip == 1.0
    pad = GamepadDevice(dead_zone=0.2)
    assert np.allclose(pad.poll(InputState(axes=(0.1, 0.0, 0, 0, 0))).move, 0)  # inside the dead zone
    m = pad.poll(InputState(axes=(0.6, -1.0, 0, 0, 0.5), pad_buttons=frozenset({5}))).move
    assert m[0] == pytest.approx(0.5) and m[1] == pytest.approx(1.0) and m[2] == pytest.approx(-0.375)
    with pytest.raises(IlkitError, match="dead zone"):
        GamepadDevice(dead_zone=1.0)


def test_refused_modes_and_devices_are_one_line():
    with pytest.raises(IlkitError, match="kinesthetic needs an agent"):
        key_table_for("lunarlander", "mouse", "kinesthetic")
    with pytest.raises(IlkitError, match="no target to point at"):
        key_table_for("lunarlander", "mouse")
    with pytest.raises(IlkitError, match="use --device mouse"):
        key_table_for("fork", "keyboard", "kinesthetic")
    with pytest.raises(IlkitError, match="no teleop mapping"):
        key_table_for("track", "keyboard")


def test_cli_key_table_json_and_the_gamepads_pygame_sees():
    import json

    from typer.testing import CliRunner

    from ilkit.cli import app

    res = CliRunner().invoke(app, ["record", "fork", "--device", "gamepad", "--keys", "--json"])
    assert res.exit_code == 0, res.output
    obj = json.loads(res.output.strip().splitlines()[-1])
    assert obj["keys"]["save"] == "Right" and isinstance(obj["gamepads"], list)  # the pad steers with sticks, not arrows
    out = CliRunner().invoke(app, ["record", "fork", "--device", "keyboard", "--keys"]).output
    assert "steer_left   Left" in out and "gamepads" not in out
