"""``ilkit bench delay``: its smoothness measures, its config checks, and a tiny end-to-end run."""

import json
import sys

import numpy as np
import pytest

from ilkit.bench import delay
from ilkit.bench.delay import DelayConfig, grid, jumps
from ilkit.errors import IlkitError


def test_jumps_split_the_step_changes_at_chunk_switches_from_the_others():
    a = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 4.0], [3.0, 5.0], [3.0, 5.0]])  # ||.|| = 5, 0, 1, 0 at t = 1..4
    b = np.array([[9.0, 9.0]])  # one step: no change; and nothing between episodes counts
    every, switch, within = jumps([a, b], 2)
    assert every == pytest.approx(6 / 4)
    assert switch == pytest.approx((0 + 0) / 2)  # t = 2, 4
    assert within == pytest.approx((5 + 1) / 2)  # t = 1, 3
    assert jumps([a], 1)[1] == pytest.approx(6 / 4)


def test_grid_puts_each_delay_in_a_column():
    rows = [{"policy": "flow", "executor": "rtc:8", "delay": d, "success_rate": s} for d, s in ((0, 1.0), (4, 0.5))]
    assert grid(rows) == [{"policy": "flow", "executor": "rtc:8", "D=0": 1.0, "D=4": 0.5}]


@pytest.mark.parametrize("kwargs, message", [
    ({"policies": ("nope",)}, "policy 'nope' is not a head"),
    ({"delays": (-1,)}, "delays must be >= 0"),
    ({"delays": (9,)}, "needs D <= M"),
    ({"executors": ("receding:4",), "delays": (2,)}, "does not model an inference delay"),
    ({"episodes": 0}, "episodes must be >= 1"),
])
def test_config_validation(kwargs, message):
    with pytest.raises(IlkitError, match=message):
        DelayConfig(**kwargs)


def test_bench_delay_cli_tiny(tmp_path, monkeypatch, capsys):
    from ilkit.cli import main

    monkeypatch.setattr(sys, "argv", ["ilkit", "bench", "delay", "--policies", "flow,mse", "--delays", "0,2", "--episodes", "2",
                                      "--set", "chunk=4", "--set", "demos=3", "--set", "steps=3", "--set", "hidden=16",
                                      "--set", "depth=1", "--set", "num_envs=2", "--out", str(tmp_path), "--json"])
    with pytest.raises(SystemExit) as e:
        main()
    out = capsys.readouterr().out
    assert e.value.code in (0, None)
    obj = json.loads(out.strip().splitlines()[-1])
    assert obj["bench"] == "delay" and set(obj["rows"][0]) == set(delay.COLUMNS)
    cells = {(r["policy"], r["executor"], r["delay"]) for r in obj["rows"]}
    assert len(obj["rows"]) == len(cells) == 4 * 2 + 3 * 2  # mse has no rtc rows
    assert ("flow", "rtc:2", 2) in cells and not any(p == "mse" and x.startswith("rtc") for p, x, _ in cells)
    assert obj["skipped"] == ["mse rtc: the head has no sampler to inpaint"]
    assert (tmp_path / "bench.json").is_file()
