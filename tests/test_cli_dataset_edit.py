"""``ilkit edit`` and ``ilkit replay`` end to end, through a subprocess (as tests/test_cli.py runs commands)."""

from pathlib import Path

import pytest

from ilkit.collect import collect
from ilkit.data import Dataset

from tests.test_cli import ilkit, last_json


@pytest.fixture
def demos(tmp_path) -> Path:
    collect("fork", tmp_path / "demos", 3, seed=0)
    return tmp_path / "demos"


def files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("value, message", [
    ("1,7", "dataset {root}: no episode 7 (it has 3: 0..2); nothing was deleted"),
    ("1,x", "--delete-episodes '1,x': expected comma-separated int values"),
])
def test_a_wrong_index_exits_2_with_one_line_and_deletes_nothing(demos, value, message):
    before = files(demos)
    proc = ilkit("edit", str(demos), "--delete-episodes", value, ok=False)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.splitlines() == [f"ilkit edit: error: {message.format(root=demos)}"]
    assert files(demos) == before


def test_edit_and_replay_print_a_line_or_one_json_object(demos):
    out = last_json(ilkit("edit", str(demos), "--delete-episodes", "0", "--json"))
    assert out == {"kept": 2, "deleted": [0], "steps_before": out["steps_before"], "steps_after": out["steps_after"],
                   "path": str(demos), "swap": "exchange"}
    assert [m.seed for m in Dataset(demos).episodes] == [1, 2] and out["steps_after"] == Dataset(demos).num_steps
    text = ilkit("edit", str(demos), "--delete-episodes", "1").stdout.strip()
    assert text == f"deleted episode 1 from {demos}: 1 episode ({Dataset(demos).num_steps} of {out['steps_after']} steps) left, renumbered from 0"
    rep = last_json(ilkit("replay", str(demos), "--episode", "0", "--json"))
    assert rep["seed"] == 1 and rep["replayable"] and rep["first_divergence"] is None and rep["env_end"] == "same"
    assert set(rep) == {"path", "episode", "seed", "replayable", "reason", "actions", "steps_recorded", "steps_replayed",
                        "first_divergence", "max_abs_diff", "divergence_dims", "recorded_success", "replayed_success",
                        "env_end", "video"}
    line = ilkit("replay", str(demos), "--episode", "0").stdout.strip()
    assert line.startswith("episode 0 (seed 1): replayed") and "no divergence" in line and "\n" not in line
    bad = ilkit("replay", str(demos), "--episode", "4", ok=False)
    assert bad.returncode == 2 and bad.stderr.splitlines() == [f"ilkit replay: error: dataset {demos}: no episode 4 (it has 1)"]
