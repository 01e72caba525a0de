"""Loads a LeRobot dataset folder with LeRobot's own ``LeRobotDataset`` and prints what it read as one JSON
object. Run by tests/data/interop/test_lerobot_loaders.py in a LeRobot virtual environment; it must not
import ilkit.

Usage: python lerobot_checker.py DATASET_DIR [DATASET_DIR ...]

Output: a JSON list, for each folder {"lerobot": version, "codebase_version", "fps", "num_episodes", "num_frames", "tasks": [str],
"dtypes": {key: torch dtype of frame 0}, "frames": [{key: value}] (every frame's tensors as lists; images as uint8 (H, W, C) lists, converted back
from LeRobot's float (C, H, W) in [0, 1]), "next_action": [[a_t, a_t+1]...], "next_action_is_pad": [[...]]
(from a second load with delta_timestamps {"action": [0, 1/fps]}), "stats_keys": [str]}.
"""

import json
import os
import sys
import tempfile

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("HF_HOME", tempfile.mkdtemp(prefix="lerobot-checker-hf-"))

import lerobot  # noqa: E402
import torch  # noqa: E402

try:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset  # 0.3 and 0.4
except ImportError:  # older layout
    from lerobot.common.datasets.lerobot_dataset import LeRobotDataset


def plain(key, value, camera_keys):
    if isinstance(value, torch.Tensor):
        if key in camera_keys:  # (C, H, W) float in [0, 1] -> (H, W, C) uint8
            return (value * 255).round().to(torch.uint8).permute(1, 2, 0).tolist()
        return value.tolist()
    return value


def read(root):
    ds = LeRobotDataset(repo_id="ilkit/checker", root=root)
    cams = set(ds.meta.camera_keys)
    frames = [{k: plain(k, v, cams) for k, v in ds[i].items()} for i in range(len(ds))]
    shifted = LeRobotDataset(repo_id="ilkit/checker", root=root, delta_timestamps={"action": [0.0, 1.0 / ds.fps]})
    pairs = [shifted[i] for i in range(len(shifted))]
    tasks = ds.meta.tasks
    tasks = [tasks[i] for i in sorted(tasks)] if isinstance(tasks, dict) else [str(t) for t in tasks.index]
    return {
        "lerobot": getattr(lerobot, "__version__", "?"),
        "codebase_version": ds.meta.info["codebase_version"],
        "fps": ds.fps,
        "num_episodes": ds.num_episodes,
        "num_frames": ds.num_frames,
        "camera_keys": sorted(cams),
        "tasks": tasks,
        "dtypes": {k: str(v.dtype) for k, v in ds[0].items() if isinstance(v, torch.Tensor)},
        "frames": frames,
        "next_action": [p["action"].tolist() for p in pairs],
        "next_action_is_pad": [p["action_is_pad"].tolist() for p in pairs],
        "stats_keys": sorted(ds.meta.stats) if ds.meta.stats is not None else [],
    }


if __name__ == "__main__":
    print(json.dumps([read(root) for root in sys.argv[1:]]))
