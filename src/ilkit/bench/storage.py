"""``ilkit bench storage``: how to store image columns, bytes on disk against frames/s loaded for training.

Frames: gym-pusht's pixel observations (``source: pusht``, a scripted-ish agent that wanders and pushes
the block, so frames change) or drawn ones (``synthetic``, for a quick run). Every codec writes the same
``episodes`` x ``steps`` frames, one file per episode, and is read back the way a training loader would:

    frames_per_s_loaded   every episode's frames decoded from disk into one uint8 array in RAM (the
                          decoded cache a loader keeps; the page cache is warm, as after writing, and so
                          is the process's memory: a fresh cache's first touch costs the same for all)
    batch_fps_on_demand   frames/s put into training batches when each batch decodes its own frames
                          (per-frame codecs only: a video or a parquet column decodes whole pages)
    cached_batch_fps      (one figure, any codec) batches gathered from the decoded cache as float tensors

``bytes_per_frame`` counts the image column alone (its parquet column chunks, or the mp4 files);
``file_bytes_per_frame`` (JSON only) every file written, which for ``list`` and ``zstd`` is a whole ilkit
dataset (2-d state and action, reward, flags, timestamps, meta/).

A batch is ``batch`` random steps of the whole dataset, each with an observation history of ``n_obs``
frames (clamped at the episode start), so it holds ``batch * n_obs`` frames. Timings are medians of
``repeats`` runs. Codecs (``CODECS`` lists the forms):

    list, zstd            ilkit's own columns, written and read through ``Dataset`` (codec None, "zstd")
    list-C, bytes-C       a parquet list<uint8> column, or one fixed-size binary value per frame, with
                          compression C: none, snappy, lz4, zstd1, zstd3, ... (zstdN: level N)
    png, jpegQ            one encoded image per frame in a parquet binary column (Pillow; JPEG quality Q)
    mp4-crfN              one H.264 video per episode (imageio-ffmpeg, yuv420p; constant rate factor N)
"""

from __future__ import annotations

import io
import re
import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ilkit.data.dataset import Dataset
from ilkit.data.schema import ACTION, OBS, DatasetInfo, Feature
from ilkit.envs.optional import require
from ilkit.errors import IlkitError
from ilkit.eval.report import table

IMAGE = "observation.image"
CODECS = "list, zstd, list-C, bytes-C (C: none, snappy, lz4, zstdN), png, jpegQ, mp4-crfN"
_CODEC_RE = re.compile(r"^(list|zstd|(list|bytes)-(none|snappy|lz4|zstd\d{1,2})|png|jpeg\d{2,3}|mp4-crf\d{1,2})$")
COLUMNS = ["codec", "bytes_per_frame", "mb_per_500_episodes", "write_s", "frames_per_s_loaded", "batch_fps_on_demand",
           "lossless", "max_abs_error", "mean_abs_error"]


@dataclass
class StorageConfig:
    """What one ``ilkit bench storage`` run measures."""

    episodes: int = 20
    """Episodes written per codec."""
    steps: int = 300
    """Frames per episode (PushT's step limit is 300)."""
    size: int = 96
    """Frames are size x size x 3."""
    source: str = "pusht"
    """Where frames come from: pusht (gym-pusht's pixel observations) or synthetic (drawn, no extra package)."""
    codecs: list[str] = field(default_factory=lambda: ["list", "list-zstd3", "bytes-snappy", "bytes-zstd1", "zstd", "png",
                                                       "jpeg95", "mp4-crf18"])
    """Codecs to compare (forms in ``CODECS``)."""
    batch: int = 64
    """Random steps per training batch."""
    n_obs: int = 2
    """Observation history: frames per step in a batch."""
    batches: int = 200
    """Batches per throughput figure."""
    repeats: int = 3
    """Each timing is the median of this many runs."""
    seed: int = 0

    def __post_init__(self) -> None:
        if min(self.episodes, self.steps, self.batch, self.n_obs, self.batches, self.repeats) < 1 or self.size < 16:
            raise IlkitError("bench storage: episodes, steps, batch, n_obs, batches, repeats must be >= 1 and size >= 16")
        if self.source not in ("pusht", "synthetic"):
            raise IlkitError(f"bench storage: source {self.source!r} is not pusht or synthetic")
        bad = [c for c in self.codecs if not _CODEC_RE.match(c)]
        if bad or not self.codecs:
            raise IlkitError(f"bench storage: codec {bad[0] if bad else '(none)'!r} is not one of {CODECS}")


# ---- frames ----------------------------------------------------------------------------------------------
def make_frames(cfg: StorageConfig) -> tuple[np.ndarray, np.ndarray]:
    """(E, T, size, size, 3) uint8 frames and (E, T, 2) agent positions."""
    rng = np.random.default_rng(cfg.seed)
    if cfg.source == "synthetic":
        frames = np.full((cfg.episodes, cfg.steps, cfg.size, cfg.size, 3), 235, dtype=np.uint8)
        pos = np.cumsum(rng.normal(0, 1.5, size=(cfg.episodes, cfg.steps, 2)), axis=1) % (cfg.size - 8)
        for e in range(cfg.episodes):
            for t in range(cfg.steps):
                x, y = pos[e, t].astype(int)
                frames[e, t, y:y + 8, x:x + 8] = (65, 105, 225)
        return frames, pos.astype(np.float32)
    require("gym_pusht", "pusht", "bench storage")
    import gymnasium as gym

    env = gym.make("gym_pusht/PushT-v0", obs_type="pixels_agent_pos", observation_width=cfg.size,
                   observation_height=cfg.size, disable_env_checker=True)
    frames = np.empty((cfg.episodes, cfg.steps, cfg.size, cfg.size, 3), dtype=np.uint8)
    agent = np.empty((cfg.episodes, cfg.steps, 2), dtype=np.float32)
    for e in range(cfg.episodes):
        obs, _ = env.reset(seed=cfg.seed + e)
        target = np.asarray(obs["agent_pos"], float)
        for t in range(cfg.steps):
            frames[e, t], agent[e, t] = obs["pixels"], obs["agent_pos"]
            if t % 25 == 0:  # a new waypoint: half the time just past the block, so it gets pushed
                block = np.asarray(env.unwrapped.block.position, float)
                goal = block + rng.normal(0, 60, 2) if rng.random() < 0.5 else rng.uniform(40, 472, 2)
            target += np.clip(goal - target, -15, 15) + rng.normal(0, 3, 2)
            obs, *_ = env.step(np.clip(target, 0, 512).astype(np.float32))
    env.close()
    return frames, agent


# ---- codecs: write all episodes into a directory, read them all back -------------------------------------
def _image_bytes(path: Path) -> int:
    """Bytes of the image column's chunks in one parquet file."""
    meta = pq.read_metadata(path)
    return sum(meta.row_group(g).column(c).total_compressed_size for g in range(meta.num_row_groups)
               for c in range(meta.num_columns) if meta.row_group(g).column(c).path_in_schema.startswith(IMAGE))


def _dataset_codec(codec: str | None) -> tuple[Callable, Callable]:
    def write(frames: np.ndarray, agent: np.ndarray, root: Path) -> int:
        E, T, H, W, C = frames.shape
        info = DatasetInfo(env_id="gym_pusht/PushT-v0", fps=10, features={
            OBS: Feature("float32", (2,)), ACTION: Feature("float32", (2,)), IMAGE: Feature("uint8", (H, W, C), codec=codec)})
        ds = Dataset.create(root, info)
        for e in range(E):
            ds.add_episode(agent[e], agent[e], extra={IMAGE: frames[e]})
        return sum(_image_bytes(ds.episode_path(e)) for e in range(E))

    return write, lambda root, shape: Dataset(root).load_column(IMAGE).reshape(shape)


def _parquet_codec(layout: str, compression: str) -> tuple[Callable, Callable]:
    level = int(compression[4:]) if compression.startswith("zstd") else None
    opts: dict[str, Any] = {"compression": "zstd" if level else compression, "compression_level": level}
    if layout == "bytes":
        opts.update(use_dictionary=False, write_statistics=False)

    def write(frames: np.ndarray, agent: np.ndarray, root: Path) -> int:
        size = int(np.prod(frames.shape[2:]))
        for e, ep in enumerate(frames):
            flat = np.ascontiguousarray(ep).reshape(len(ep), size)
            col = (pa.FixedSizeBinaryArray.from_buffers(pa.binary(size), len(flat), [None, pa.py_buffer(flat)]) if layout == "bytes"
                   else pa.FixedSizeListArray.from_arrays(pa.array(flat.reshape(-1)), size))
            pq.write_table(pa.table({IMAGE: col}), root / f"{e:06d}.parquet", **opts)
        return sum(_image_bytes(root / f"{e:06d}.parquet") for e in range(len(frames)))

    def read(root: Path, shape: tuple[int, ...]) -> np.ndarray:
        out = np.empty(shape, np.uint8)
        for e in range(shape[0]):
            col = pq.read_table(root / f"{e:06d}.parquet").column(IMAGE).combine_chunks()
            out[e] = (np.frombuffer(col.buffers()[1], np.uint8) if layout == "bytes" else col.flatten().to_numpy()).reshape(shape[1:])
        return out

    return write, read


def _image_codec(fmt: str, quality: int | None) -> tuple[Callable, Callable]:
    from PIL import Image

    def encode(frame: np.ndarray) -> bytes:
        buf = io.BytesIO()
        Image.fromarray(frame).save(buf, format=fmt, **({"quality": quality} if quality else {}))
        return buf.getvalue()

    def write(frames: np.ndarray, agent: np.ndarray, root: Path) -> int:
        for e, ep in enumerate(frames):
            pq.write_table(pa.table({IMAGE: pa.array([encode(f) for f in ep], pa.binary())}), root / f"{e:06d}.parquet",
                           compression="none", use_dictionary=False)
        return sum(_image_bytes(root / f"{e:06d}.parquet") for e in range(len(frames)))

    def read(root: Path, shape: tuple[int, ...]) -> np.ndarray:
        out = np.empty(shape, np.uint8)
        for e, blobs in enumerate(read_blobs(root, shape[0])):
            for t, b in enumerate(blobs):
                out[e, t] = decode_image(b)
        return out

    return write, read


def read_blobs(root: Path, episodes: int) -> list[list[bytes]]:
    """The encoded frames of a png/jpeg directory, as a loader decoding on demand keeps them (small)."""
    return [pq.read_table(root / f"{e:06d}.parquet").column(IMAGE).to_pylist() for e in range(episodes)]


def decode_image(blob: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(blob)).convert("RGB"))


def _video_codec(crf: int) -> tuple[Callable, Callable]:
    import imageio.v3 as iio

    def write(frames: np.ndarray, agent: np.ndarray, root: Path) -> int:
        for e, ep in enumerate(frames):
            iio.imwrite(root / f"{e:06d}.mp4", ep, fps=10, codec="libx264", output_params=["-crf", str(crf)], macro_block_size=16)
        return sum((root / f"{e:06d}.mp4").stat().st_size for e in range(len(frames)))

    def read(root: Path, shape: tuple[int, ...]) -> np.ndarray:
        return np.stack([iio.imread(root / f"{e:06d}.mp4") for e in range(shape[0])])

    return write, read


def codec_io(codec: str) -> tuple[Callable, Callable]:
    """(write(frames, agent, dir) -> image bytes on disk, read(dir, shape) -> frames) for one codec name."""
    if codec in ("list", "zstd"):
        return _dataset_codec(None if codec == "list" else "zstd")
    if codec.startswith(("list-", "bytes-")):
        return _parquet_codec(*codec.split("-", 1))
    if codec == "png" or codec.startswith("jpeg"):
        return _image_codec("PNG", None) if codec == "png" else _image_codec("JPEG", int(codec[4:]))
    return _video_codec(int(codec[len("mp4-crf"):]))


# ---- the training access pattern -------------------------------------------------------------------------
def batch_indices(cfg: StorageConfig, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """``batches`` x (episode (B,), frame (B, n_obs)) of random steps with their clamped observation history."""
    out = []
    for _ in range(cfg.batches):
        step = rng.integers(0, cfg.episodes * cfg.steps, cfg.batch)
        ep, t = step // cfg.steps, step % cfg.steps
        out.append((ep, np.maximum(t[:, None] + np.arange(1 - cfg.n_obs, 1)[None, :], 0)))
    return out


def _to_batch(frames: np.ndarray) -> Any:
    import torch

    return torch.from_numpy(frames).float().div_(255)  # (B, n_obs, H, W, 3) as a model takes it


def cached_batch_fps(cache: np.ndarray, batches: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """Frames/s gathered from the decoded (E, T, H, W, 3) cache into float batches."""
    start, n = time.perf_counter(), 0
    for ep, t in batches:
        n += _to_batch(cache[ep[:, None], t]).shape[0] * t.shape[1]
    return n / (time.perf_counter() - start)


def on_demand_batch_fps(blobs: list[list[bytes]], batches: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """Frames/s put into float batches when each batch decodes its own frames from the encoded ones."""
    start, n = time.perf_counter(), 0
    for ep, t in batches:
        frames = np.stack([np.stack([decode_image(blobs[e][j]) for j in row]) for e, row in zip(ep, t)])
        n += _to_batch(frames).shape[0] * t.shape[1]
    return n / (time.perf_counter() - start)


# ---- the bench -------------------------------------------------------------------------------------------
def measure(codec: str, frames: np.ndarray, agent: np.ndarray, cfg: StorageConfig,
            batches: list[tuple[np.ndarray, np.ndarray]]) -> tuple[dict[str, Any], np.ndarray]:
    """One codec's row, and the frames it read back."""
    write, read = codec_io(codec)
    n = frames.shape[0] * frames.shape[1]
    write_s, load_fps, demand_fps = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(cfg.repeats):
            root = Path(tmp) / str(r)
            root.mkdir()
            start = time.perf_counter()
            nbytes = write(frames, agent, root)
            write_s.append(time.perf_counter() - start)
            files = sum(f.stat().st_size for f in root.rglob("*") if f.is_file())
            read(root, frames.shape)  # untimed: fresh memory's first touch (page faults) lands on no codec in particular
            start = time.perf_counter()
            back = read(root, frames.shape)
            load_fps.append(n / (time.perf_counter() - start))
            if codec == "png" or codec.startswith("jpeg"):
                demand_fps.append(on_demand_batch_fps(read_blobs(root, frames.shape[0]), batches))
    err = np.abs(back.astype(np.int16) - frames)
    per_frame = nbytes / n
    return {"codec": codec, "bytes_per_frame": round(per_frame, 1), "mb_per_500_episodes": round(per_frame * 500 * cfg.steps / 1e6, 2),
            "write_s": round(statistics.median(write_s), 3), "frames_per_s_loaded": round(statistics.median(load_fps)),
            "batch_fps_on_demand": round(statistics.median(demand_fps)) if demand_fps else None,
            "lossless": bool(err.max() == 0), "max_abs_error": int(err.max()), "mean_abs_error": round(float(err.mean()), 3),
            "file_bytes_per_frame": round(files / n, 1)}, back


def run_storage(cfg: StorageConfig, log: Callable[[str], None] | None = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """One row per codec (``COLUMNS``), and the codec-independent figures (cached batches, RAM, frames)."""
    frames, agent = make_frames(cfg)
    batches = batch_indices(cfg, np.random.default_rng(cfg.seed))
    rows = []
    for codec in cfg.codecs:
        row, back = measure(codec, frames, agent, cfg, batches)
        rows.append(row)
        if log:
            log(f"{codec}: {row['bytes_per_frame']} B/frame, {row['frames_per_s_loaded']} frames/s loaded")
    fps = statistics.median(cached_batch_fps(frames, batches) for _ in range(cfg.repeats))
    frame_bytes = int(np.prod(frames.shape[2:]))
    summary = {"frames": int(frames.shape[0] * frames.shape[1]), "frame_shape": list(frames.shape[2:]), "source": cfg.source,
               "batch_frames": cfg.batch * cfg.n_obs, "cached_batch_fps": round(fps),
               "ram_gb_500_episodes": round(frame_bytes * 500 * cfg.steps / 1e9, 2)}
    return rows, summary


def render_text(rows: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    shape = "x".join(map(str, summary["frame_shape"]))
    return (f"bench storage: {summary['frames']} {summary['source']} frames of {shape}\n" + table(rows, COLUMNS) +
            f"\nbatches from the decoded cache ({summary['batch_frames']} frames each): {summary['cached_batch_fps']} frames/s; "
            f"the cache for 500 episodes holds {summary['ram_gb_500_episodes']} GB")
