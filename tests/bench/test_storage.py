"""``ilkit bench storage`` end to end, tiny: 2 episodes of 10 frames at 32x32."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ilkit.bench.storage import COLUMNS, StorageConfig, batch_indices, make_frames
from ilkit.cli import app
from ilkit.errors import IlkitError

TINY = ["--episodes", "2", "--set", "steps=10", "--set", "size=32", "--set", "source=synthetic", "--set", "batches=3",
        "--set", "repeats=1", "--set", "batch=4"]


def test_bench_storage_rows_per_codec():
    codecs = "list,zstd,bytes-lz4,list-zstd1,png,jpeg90,mp4-crf23"
    res = CliRunner().invoke(app, ["bench", "storage", "--codecs", codecs, *TINY, "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output.strip().splitlines()[-1])
    rows = {r["codec"]: r for r in out["rows"]}
    assert list(rows) == codecs.split(",") and all(set(COLUMNS) <= set(r) for r in rows.values())
    assert all(rows[c]["lossless"] and rows[c]["max_abs_error"] == 0 for c in ("list", "zstd", "bytes-lz4", "list-zstd1", "png"))
    assert not rows["jpeg90"]["lossless"] and rows["jpeg90"]["max_abs_error"] > 0 and not rows["mp4-crf23"]["lossless"]
    assert rows["png"]["batch_fps_on_demand"] > 0 and rows["zstd"]["batch_fps_on_demand"] is None
    assert all(r["bytes_per_frame"] > 0 and r["frames_per_s_loaded"] > 0 for r in rows.values())
    # the dataset rows' files hold more than the image column; 500 episodes of 10 steps scale the same bytes
    assert rows["zstd"]["file_bytes_per_frame"] > rows["zstd"]["bytes_per_frame"]
    assert rows["zstd"]["mb_per_500_episodes"] == pytest.approx(rows["zstd"]["bytes_per_frame"] * 5000 / 1e6, abs=0.01)
    assert out["frames"] == 20 and out["batch_frames"] == 8 and out["ram_gb_500_episodes"] == pytest.approx(32 * 32 * 3 * 5000 / 1e9, abs=0.01)
    assert out["cached_batch_fps"] > 0


def test_batches_hold_a_clamped_observation_history():
    cfg = StorageConfig(episodes=2, steps=10, size=32, source="synthetic", batch=50, batches=2, n_obs=3)
    for ep, t in batch_indices(cfg, np.random.default_rng(0)):
        assert ep.shape == (50,) and t.shape == (50, 3) and ep.max() < 2 and t.min() >= 0
        assert np.all((np.diff(t, axis=1) == 1) | (t[:, 1:] == 0))  # consecutive frames, the first one repeated at the start


def test_synthetic_frames_move():
    frames, agent = make_frames(StorageConfig(episodes=1, steps=5, size=32, source="synthetic"))
    assert frames.shape == (1, 5, 32, 32, 3) and frames.dtype == np.uint8 and agent.shape == (1, 5, 2)
    assert not np.array_equal(frames[0, 0], frames[0, 4])


@pytest.mark.parametrize("kwargs, message", [({"codecs": ["webp"]}, "codec 'webp' is not one of list, zstd"),
                                             ({"codecs": ["list-brotli"]}, "codec 'list-brotli'"),
                                             ({"source": "camera"}, "source 'camera' is not pusht or synthetic"),
                                             ({"n_obs": 0}, "must be >= 1")])
def test_bench_storage_config_errors_are_one_line(kwargs, message):
    with pytest.raises(IlkitError, match=message):
        StorageConfig(**kwargs)
