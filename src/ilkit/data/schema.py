"""Dataset schema: features, episode metadata, and the vocabularies of sources and interfaces.

A dataset directory looks like (close to LeRobot's per-episode layout)::

    DIR/
      meta/info.json          format version, fps, env id, feature schema
      meta/episodes.jsonl     one JSON line per committed episode
      data/episode_000000.parquet
      data/episode_000001.parquet
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ilkit.errors import IlkitError

FORMAT_VERSION = 1

# Named keys used in datasets and batches.
OBS = "observation.state"
IMAGE = "observation.image"
"""The camera image of a one-camera env; more cameras are ``observation.images.<camera>`` (LeRobot's names)."""
ACTION = "action"
ACTION_IS_PAD = "action_is_pad"
ACTION_NOISE = "action.noise"
"""A batch key, never a dataset column: the sampler noise x0 (B, k, Da) paired with each chunk (reflow distillation)."""
REWARD = "reward"
TERMINATED = "terminated"
TRUNCATED = "truncated"
TIMESTAMP = "timestamp"
FRAME_INDEX = "frame_index"
RESERVED_COLUMNS = (REWARD, TERMINATED, TRUNCATED, TIMESTAMP, FRAME_INDEX, "episode_index")
"""Columns every episode file has besides its features (never declared in meta/info.json)."""

def is_image(name: str) -> bool:
    """Whether a feature is a camera image (``observation.image`` or ``observation.images.<camera>``)."""
    return name == IMAGE or name.startswith("observation.images.")


SOURCES = ("expert", "human", "policy", "intervention", "logged")
INTERFACES = ("scripted", "keyboard", "mouse", "gamepad", "kinesthetic", "puppet", "logged")

_DTYPES = ("float32", "float64", "int64", "int32", "uint8", "bool")
CODECS = ("zstd",)
"""How a feature's column may be encoded instead of the default (a parquet list of values, snappy):

``zstd``  (uint8 features, e.g. camera frames) one fixed-size binary value per step holding the step's array
          as C-order bytes (reshape with the declared shape), in a zstd-compressed, dictionary-free column.
          Lossless; any parquet reader opens it. Against a list<uint8> column it is about 10x faster to
          read (no per-byte repetition levels) and smaller (uint8 lists are stored as 4-byte ints)."""


@dataclass(frozen=True)
class Feature:
    """One per-step array column: dtype, shape of one step, for discrete actions the number of choices, and
    how the column is encoded on disk (``codec``, one of ``CODECS``; None: a list of values, as datasets
    written before codecs existed). The codec changes the files, never the arrays read back."""

    dtype: str
    shape: tuple[int, ...]
    choices: int | None = None
    codec: str | None = None

    def __post_init__(self) -> None:
        if self.dtype not in _DTYPES:
            raise IlkitError(f"feature dtype {self.dtype!r} is not one of {', '.join(_DTYPES)}")
        object.__setattr__(self, "shape", tuple(int(s) for s in self.shape))
        if self.choices is not None and (self.choices < 2 or not self.dtype.startswith("int")):
            raise IlkitError(f"a discrete feature needs an integer dtype and choices >= 2, got {self.dtype}, {self.choices}")
        if self.codec is not None and self.codec not in CODECS:
            raise IlkitError(f"feature codec {self.codec!r} is not one of {', '.join(CODECS)} (or leave it out)")
        if self.codec == "zstd" and self.dtype != "uint8":
            raise IlkitError(f"feature codec 'zstd' is for uint8 features (images), not {self.dtype}; leave the codec out")

    @property
    def discrete(self) -> bool:
        return self.choices is not None

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"dtype": self.dtype, "shape": list(self.shape)}
        if self.choices is not None:
            out["choices"] = self.choices
        if self.codec is not None:
            out["codec"] = self.codec
        return out

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "Feature":
        shape, choices, codec = d["shape"], d.get("choices"), d.get("codec")
        if not isinstance(shape, list) or not all(_is_int(n) and n >= 1 for n in shape):
            raise IlkitError(f"feature shape {shape!r} is not a list of integers >= 1")
        if choices is not None and not _is_int(choices):
            raise IlkitError(f"feature choices {choices!r} is not an integer")
        if codec is not None and not isinstance(codec, str):
            raise IlkitError(f"feature codec {codec!r} is not a string")
        return cls(dtype=d["dtype"], shape=tuple(shape), choices=choices, codec=codec)


@dataclass
class DatasetInfo:
    """Contents of meta/info.json."""

    env_id: str
    fps: float
    features: dict[str, Feature]
    format_version: int = FORMAT_VERSION
    codebase: str = "ilkit"
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def obs(self) -> Feature:
        return self.features[OBS]

    @property
    def action(self) -> Feature:
        return self.features[ACTION]

    def to_json(self) -> dict[str, Any]:
        return {
            "codebase": self.codebase,
            "format_version": self.format_version,
            "env_id": self.env_id,
            "fps": self.fps,
            "features": {k: f.to_json() for k, f in self.features.items()},
            "extra": self.extra,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any], where: str = "meta/info.json") -> "DatasetInfo":
        if not isinstance(d, dict):
            raise IlkitError(f"{where}: expected a JSON object, got {type(d).__name__}")
        for key, kind in (("features", dict), ("extra", dict), ("env_id", str)):
            if key in d and not isinstance(d[key], kind):
                raise IlkitError(f"{where}: field {key!r} must be a JSON {'object' if kind is dict else 'string'}, got {d[key]!r}")
        reserved = sorted(set(d.get("features", {})) & set(RESERVED_COLUMNS))
        if reserved:
            raise IlkitError(f"{where}: features {', '.join(map(repr, reserved))} are columns every episode has; do not declare them")
        try:
            info = cls(
                env_id=d["env_id"],
                fps=float(d["fps"]),
                features={k: _feature(k, v, where) for k, v in d["features"].items()},
                format_version=int(d.get("format_version", FORMAT_VERSION)),
                codebase=d.get("codebase", "ilkit"),
                extra=d.get("extra", {}),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise IlkitError(f"{where}: missing or malformed field {e}") from None
        if info.format_version > FORMAT_VERSION:
            raise IlkitError(f"{where}: format_version {info.format_version} is newer than this ilkit reads ({FORMAT_VERSION})")
        for key in (OBS, ACTION):
            if key not in info.features:
                raise IlkitError(f"{where}: features must include {key!r}")
        return info


def _feature(name: str, d: Any, where: str) -> Feature:
    try:
        return Feature.from_json(d)
    except IlkitError as e:
        raise IlkitError(f"{where}: feature {name!r}: {e}") from None


@dataclass
class EpisodeMeta:
    """One line of meta/episodes.jsonl."""

    index: int
    length: int
    source: str = "expert"
    interface: str = "scripted"
    success: bool | None = None
    seed: int | None = None
    tags: dict[str, Any] = field(default_factory=dict)
    crc32: int | None = None
    """CRC-32 of the episode's parquet file as committed (None in datasets written before it was kept):
    a file that no longer matches is refused when read."""

    def __post_init__(self) -> None:
        for name, value, ok in (("index", self.index, _is_int(self.index) and self.index >= 0),
                                ("crc32", self.crc32, self.crc32 is None or _is_int(self.crc32) and 0 <= self.crc32 < 2**32),
                                ("length", self.length, _is_int(self.length) and self.length >= 1),
                                ("success", self.success, self.success is None or isinstance(self.success, bool)),
                                ("seed", self.seed, self.seed is None or _is_int(self.seed)),
                                ("tags", self.tags, isinstance(self.tags, dict))):
            if not ok:
                raise IlkitError(f"episode field {name} = {value!r} is not {_EXPECTED[name]}")
        if self.source not in SOURCES:
            raise IlkitError(f"episode source {self.source!r} is not one of {', '.join(SOURCES)}")
        if self.interface not in INTERFACES:
            raise IlkitError(f"episode interface {self.interface!r} is not one of {', '.join(INTERFACES)}")

    def to_json_line(self) -> str:
        return json.dumps(asdict(self), separators=(",", ":"), default=_json_default) + "\n"

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "EpisodeMeta":
        if not isinstance(d, dict):
            raise IlkitError(f"expected a JSON object, got {type(d).__name__}")
        known = {k: d[k] for k in ("index", "length", "source", "interface", "success", "seed", "tags", "crc32") if k in d}
        return cls(**known)


_EXPECTED = {"index": "an integer >= 0", "length": "an integer >= 1", "crc32": "an integer in 0..2**32-1 or absent", "success": "true, false or null",
             "seed": "an integer or null", "tags": "an object"}


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")
