"""Checkpoints: ``model.safetensors`` (weights) + ``config.json`` (policy config, normalizer, schema, version).

An ensemble's run directory holds a ``config.json`` whose ``ensemble`` section names its member
directories (each an ordinary checkpoint) and how they combine. Loading never unpickles anything.
"""

from __future__ import annotations

import json
import os
import zlib
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load, save_file

import ilkit
from ilkit.data.jsonl import read_json_object
from ilkit.data.normalizer import Normalizer
from ilkit.data.schema import ACTION, OBS
from ilkit.errors import IlkitError
from ilkit.policies.config import PolicyConfig
from ilkit.policies.ensemble import Ensemble
from ilkit.policies.policy import Policy, build_policy

WEIGHTS = "model.safetensors"
CONFIG = "config.json"
FORMAT_VERSION = 1
"""The checkpoint layout this ilkit writes and reads (``format_version`` in config.json; a checkpoint
without it is version 1, written before the field existed)."""


def save_policy(policy: Policy, run_dir: str | Path, extra: dict[str, Any] | None = None) -> Path:
    """Writes the checkpoint files into ``run_dir`` (atomically per file)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().contiguous().cpu() for k, v in policy.state_dict().items()}
    try:
        save_file(state, str(run_dir / f".{WEIGHTS}.tmp"))
        weights_crc = zlib.crc32((run_dir / f".{WEIGHTS}.tmp").read_bytes())
        os.replace(run_dir / f".{WEIGHTS}.tmp", run_dir / WEIGHTS)
        sections = json.loads(json.dumps({"policy": policy.config.to_json(), "normalizer": policy.normalizer.to_json()}))
        config = {
            "format_version": FORMAT_VERSION,
            "ilkit_version": ilkit.__version__,
            **sections,
            "crc32": {WEIGHTS: weights_crc, **{k: _section_crc(v) for k, v in sections.items()}},
            **(extra or {}),
        }
        (run_dir / f".{CONFIG}.tmp").write_text(json.dumps(config, indent=2) + "\n")
        os.replace(run_dir / f".{CONFIG}.tmp", run_dir / CONFIG)  # the commit point: a run without config.json loads as nothing
    except (OSError, SafetensorError) as e:  # disk full, a file-size limit: no half-written file left
        for name in (f".{WEIGHTS}.tmp", f".{CONFIG}.tmp"):
            (run_dir / name).unlink(missing_ok=True)
        reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e).splitlines()[0]
        raise IlkitError(f"run {run_dir}: cannot write the policy checkpoint ({reason})") from None
    return run_dir


def _section_crc(section: Any) -> int:
    """CRC-32 of a config.json section as canonical JSON (what ``crc32`` in config.json holds for it)."""
    return zlib.crc32(json.dumps(section, sort_keys=True, allow_nan=True).encode())


def _check_crc(run_dir: Path, cfg: dict[str, Any], name: str, crc: int) -> None:
    """A one-line error when config.json's ``crc32`` records another checksum for ``name`` (a checkpoint written
    before checksums were kept has none: nothing to check)."""
    sums = cfg.get("crc32")
    if sums is None:
        return
    if not isinstance(sums, dict) or not all(isinstance(v, int) for v in sums.values()):
        raise IlkitError(f"run {run_dir}: {CONFIG} 'crc32' is malformed (expected name -> integer); restore the file or retrain")
    if name in sums and sums[name] != crc:
        what = WEIGHTS if name == WEIGHTS else f"{CONFIG} section {name!r}"
        raise IlkitError(f"run {run_dir}: {what} does not match its checksum in {CONFIG} (damaged or edited): "
                         "restore the run's files, or retrain")


def read_config(run_dir: str | Path) -> dict[str, Any]:
    """``run_dir``'s config.json as a dict; a one-line error for a missing run, a file that is not a JSON
    object, or a checkpoint written in another ``format_version``."""
    path = Path(run_dir) / CONFIG
    if not Path(run_dir).is_dir():
        raise IlkitError(f"run {run_dir}: {'a file, not a run directory' if Path(run_dir).exists() else 'no such directory'}")
    if not path.is_file():
        raise IlkitError(f"run {run_dir}: missing {CONFIG} (not an ilkit checkpoint?)")
    cfg = read_json_object(path, f"run {run_dir}: {CONFIG}")
    version = cfg.get("format_version", 1)
    if version != FORMAT_VERSION:
        made = cfg.get("ilkit_version")
        by = f" by ilkit {made}" if isinstance(made, str) else ""
        raise IlkitError(f"run {run_dir}: {CONFIG} has format_version {version!r}{by}; this ilkit ({ilkit.__version__}) reads "
                         f"format_version {FORMAT_VERSION}: use the ilkit that wrote it, or retrain")
    return cfg


def save_ensemble(ensemble: Ensemble, run_dir: str | Path, member_dirs: list[str], extra: dict[str, Any] | None = None) -> Path:
    """Writes the ensemble's config.json; its members are already saved in ``run_dir/<member_dirs[i]>``."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    config = {"format_version": FORMAT_VERSION, "ilkit_version": ilkit.__version__, "ensemble": {"members": member_dirs, "combine": ensemble.combine},
              "policy": ensemble.config.to_json(), **(extra or {})}
    (run_dir / f".{CONFIG}.tmp").write_text(json.dumps(config, indent=2) + "\n")
    os.replace(run_dir / f".{CONFIG}.tmp", run_dir / CONFIG)
    return run_dir


def load_policy(run_dir: str | Path) -> Policy | Ensemble:
    """Rebuilds the policy from config.json and loads its weights from model.safetensors (or every
    member of an ensemble from its own directory)."""
    run_dir = Path(run_dir)
    cfg = read_config(run_dir)
    if "ensemble" in cfg:
        spec = cfg["ensemble"]
        members = spec.get("members") if isinstance(spec, dict) else None
        if not isinstance(members, list) or not members or not all(isinstance(m, str) and m for m in members):
            raise IlkitError(f"run {run_dir}: {CONFIG} 'ensemble.members' must be a non-empty list of member directories")
        inside = [(run_dir / m).resolve() for m in members]
        if any(d == run_dir.resolve() or run_dir.resolve() not in d.parents for d in inside):
            raise IlkitError(f"run {run_dir}: {CONFIG} 'ensemble.members' {members} must name subdirectories of the run")
        return Ensemble([load_policy(run_dir / m) for m in members], spec.get("combine"))
    for key in ("policy", "normalizer"):
        if not isinstance(cfg.get(key), dict):
            raise IlkitError(f"run {run_dir}: {CONFIG} has no {key!r} section" if key not in cfg else
                             f"run {run_dir}: {CONFIG} {key!r} must be a JSON object, got {type(cfg[key]).__name__}")
    try:
        policy = build_policy(PolicyConfig.from_json(cfg["policy"]), Normalizer.from_json(cfg["normalizer"]))
    except IlkitError as e:
        raise IlkitError(f"run {run_dir}: {e}") from None
    except (TypeError, ValueError, KeyError, AttributeError, IndexError, OverflowError, RuntimeError) as e:
        # a hand-edited or damaged section: the dataclasses and torch modules reject it their own way
        raise IlkitError(f"run {run_dir}: {CONFIG} 'policy' or 'normalizer' is malformed ({type(e).__name__}: "
                         f"{' '.join(str(e).split())[:200]}); restore the file or retrain") from None
    if not (run_dir / WEIGHTS).is_file():
        raise IlkitError(f"run {run_dir}: missing {WEIGHTS}")
    raw = (run_dir / WEIGHTS).read_bytes()
    try:
        state = load(raw)
    except Exception as e:  # noqa: BLE001 - safetensors raises its own SafetensorError for a damaged file
        raise IlkitError(f"run {run_dir}: {WEIGHTS} is not a readable safetensors file ({(str(e).splitlines() or [''])[0]}); "
                         "ilkit reads weights from safetensors only and never unpickles: retrain, or restore the file") from None
    try:
        policy.load_state_dict(state)
    except RuntimeError as e:
        detail = " ".join(line.strip() for line in str(e).splitlines()[1:3]) or str(e)
        raise IlkitError(f"run {run_dir}: {WEIGHTS} does not match config.json ({detail[:300]})") from None
    if not all(bool(torch.isfinite(t).all()) for t in policy.state_dict().values() if t.is_floating_point()):
        raise IlkitError(f"run {run_dir}: {WEIGHTS} holds NaN or inf weights (a diverged training run?)")
    pc = policy.config
    want = {OBS: tuple(pc.obs_shape), ACTION: (pc.action_dim,)}
    for key, shape in want.items():
        have = policy.normalizer.stats.get(key)
        if have is None or have[1].shape != shape:
            raise IlkitError(f"run {run_dir}: {CONFIG} normalizer {key!r} has shape {None if have is None else have[1].shape}, "
                             f"the policy needs {shape}")
    # last, what no check above can see (a flipped digit or weight that still makes a valid checkpoint):
    for key in ("policy", "normalizer"):
        _check_crc(run_dir, cfg, key, _section_crc(cfg[key]))
    _check_crc(run_dir, cfg, WEIGHTS, zlib.crc32(raw))
    policy.eval()
    return policy


def check_env_compatible(policy: Policy, env: gym.Env, where: str) -> None:
    """One-line error when the checkpoint's observation/action schema does not match the env."""
    cfg = policy.config
    space = env.observation_space
    if isinstance(space, gym.spaces.Dict):
        from ilkit.envs.spaces import obs_features

        try:
            names = obs_features(space)
        except ValueError as e:
            raise IlkitError(f"{where}: {e}") from None
        have = {names[k]: tuple(space[k].shape) for k in names}
    else:
        have = {OBS: tuple(space.shape or ())}
    want = {OBS: tuple(cfg.obs_shape), **{k: tuple(v) for k, v in cfg.images.items()}}
    if have != want:
        if set(have) == {OBS} == set(want):
            raise IlkitError(f"{where}: policy expects observations of shape {cfg.obs_shape} but the env gives {have[OBS]}")
        raise IlkitError(f"{where}: policy expects observations {want} but the env gives {have}")
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete):
        if cfg.action_choices != int(space.n):
            raise IlkitError(f"{where}: policy has {cfg.action_choices or 'continuous'} actions but the env has Discrete({space.n})")
    elif cfg.discrete or int(np.prod(space.shape)) != cfg.action_dim:
        raise IlkitError(f"{where}: policy has action_dim {cfg.action_dim}{' (discrete)' if cfg.discrete else ''} but the env's action space is {space}")
