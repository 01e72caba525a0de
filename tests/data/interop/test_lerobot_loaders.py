"""Acceptance: LeRobot's own ``LeRobotDataset`` loads ``export_lerobot``'s folders and reads back every value:
LeRobot 0.3 the v2.1 layout, LeRobot 0.4 the v3.0 layout, each in its own virtual environment
(``bash scripts/setup-lerobot.sh 0.3|0.4``; ILKIT_LEROBOT03_PYTHON / ILKIT_LEROBOT04_PYTHON point elsewhere).
The loader runs ``lerobot_checker.py`` there (it never imports ilkit) and prints what it read as JSON."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ilkit.data import Dataset
from ilkit.data.interop.lerobot import export_lerobot

from .test_lerobot import IMAGE, make_dataset

REPO = Path(__file__).resolve().parents[3]
CHECKER = Path(__file__).with_name("lerobot_checker.py")
LOADERS = {"v2.1": ("ILKIT_LEROBOT03_PYTHON", ".venv-lerobot", "0.3"), "v3.0": ("ILKIT_LEROBOT04_PYTHON", ".venv-lerobot4", "0.4")}


def lerobot_python(version: str) -> Path:
    var, venv, series = LOADERS[version]
    py = Path(os.environ.get(var) or REPO / venv / "bin" / "python")
    if not py.is_file():
        pytest.skip(f"no LeRobot {series} interpreter at {py}: run `bash scripts/setup-lerobot.sh {series}` (or set {var})")
    return py


def load_with_lerobot(version: str, roots: list[Path], tmp_path: Path) -> list[dict]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(HF_HOME=str(tmp_path / "hf"), HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([str(lerobot_python(version)), str(CHECKER), *map(str, roots)], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def check_frames(ds: Dataset, got: dict) -> None:
    """Every frame LeRobot read equals the ilkit dataset's step, value for value."""
    steps = [(ep, t) for ep in ds.iter_episodes() for t in range(len(ep))]
    assert (got["num_episodes"], got["num_frames"], got["fps"], got["tasks"]) == (len(ds), len(steps), 20, [ds.info.env_id])
    assert {"observation.state", "action", "next.reward"} <= set(got["stats_keys"])
    assert got["dtypes"]["observation.velocity"] == "torch.float32" and got["dtypes"]["next.done"] == "torch.bool"
    for i, ((ep, t), frame) in enumerate(zip(steps, got["frames"], strict=True)):
        f32 = lambda key: np.asarray(frame[key], np.float32).reshape(-1)  # noqa: E731
        assert f32("observation.state").tobytes() == ep.obs[t].tobytes(), i
        assert np.asarray(frame["action"], ep.action.dtype).reshape(-1).tobytes() == ep.action[t].tobytes(), i
        # (LeRobot's loader makes tensors with torch.tensor(list): float64 features arrive as float32)
        assert f32("observation.velocity").tobytes() == ep.extra["observation.velocity"][t].astype(np.float32).tobytes()
        assert f32("next.reward")[0] == ep.reward[t] and frame["next.done"] == bool(ep.terminated[t] or ep.truncated[t])
        assert (frame["next.terminated"], frame["next.truncated"]) == (bool(ep.terminated[t]), bool(ep.truncated[t]))
        assert (frame["episode_index"], frame["frame_index"], frame["index"], frame["task"]) == (ep.meta.index, t, i, ds.info.env_id)
        assert f32("timestamp")[0] == np.float32(t / 20)
        if IMAGE in ep.extra:
            assert np.array_equal(np.asarray(frame[IMAGE], np.uint8), ep.extra[IMAGE][t]), i
        # delta_timestamps {"action": [0, 1/fps]}: the next action, padded past the episode's end
        last = t == len(ep) - 1
        nxt = np.asarray(got["next_action"][i], ep.action.dtype).reshape(2, -1)
        assert nxt[1].tobytes() == ep.action[t if last else t + 1].tobytes() and got["next_action_is_pad"][i] == [False, last]


@pytest.mark.parametrize("version, series", [("v2.1", "0.3"), ("v3.0", "0.4")])
def test_lerobot_loads_the_export(tmp_path, version, series):
    lerobot_python(version)  # skip before building anything
    sets = [make_dataset(tmp_path / "continuous", images=True), make_dataset(tmp_path / "discrete", discrete=True, lengths=(4, 6, 3))]
    roots = [tmp_path / f"lr-{ds.root.name}" for ds in sets]
    for ds, root in zip(sets, roots):
        export_lerobot(ds.root, root, version=version)
    results = load_with_lerobot(version, roots, tmp_path)
    for ds, got in zip(sets, results, strict=True):
        assert got["lerobot"].startswith(series + ".") and got["codebase_version"] == version
        assert got["camera_keys"] == ([IMAGE] if IMAGE in ds.info.features else [])
        check_frames(ds, got)
