"""Resumable training: everything ``bc.train`` needs to go on from step s, in one file, written atomically.

``RUN/train_state.safetensors`` holds, after step s - 1 has updated the weights:

    tensors   model.<name>       the policy's state_dict (weights and buffers)
              opt.<i>.<key>      AdamW's per-parameter state (step, exp_avg, exp_avg_sq)
              ema.<i>            the EMA weights (when ``ema`` > 0)
              rng.torch          torch's global RNG (dropout, diffusion and flow noise, augmentation)
              rng.torch.<r>      rank r's torch RNG, for r >= 1, when several processes train (rank 0's
                                 is rng.torch)
              rng.sampler        the window sampler's generator
              losses             (s,) float64: every step's loss so far
    metadata  ilkit_train_state  JSON: the step s, the scheduler's and AdamW's scalars, numpy's and
                                 Python's RNG states, the metrics rows so far, seconds trained, the
                                 TrainConfig, the dataset the run trains on and the number of
                                 training processes (``world_size``; absent: 1)

Nothing is pickled. The file is written beside its place (``.train_state.safetensors.tmp``), fsynced and
renamed over the previous one, so a kill at any moment leaves the previous checkpoint or the new one,
never half of one; only the latest is kept. A failed write (disk full) removes the temporary file and
raises a one-line ``IlkitError``; the previous checkpoint stays.
"""

from __future__ import annotations

import json
import os
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file

from ilkit.errors import IlkitError

STATE = "train_state.safetensors"
_KEY = "ilkit_train_state"
VERSION = 1


@dataclass
class TrainState:
    """What ``load_state`` read: the tensors (by the names above) and the JSON scalars."""

    tensors: dict[str, torch.Tensor]
    meta: dict[str, Any]

    @property
    def step(self) -> int:
        """The next step to run (steps 0..step-1 are done)."""
        return int(self.meta["step"])

    @property
    def world_size(self) -> int:
        """How many processes trained the run (1 for a checkpoint that does not say)."""
        return int(self.meta.get("world_size", 1))


def state_path(run_dir: str | Path) -> Path:
    return Path(run_dir) / STATE


def capture(step: int, policy: torch.nn.Module, opt: torch.optim.Optimizer, sched: Any, ema: list[torch.Tensor] | None,
            gen: torch.Generator, losses: list[float], rows: list[dict[str, float]], seconds: float,
            scalars: dict[str, Any], rank_rngs: list[torch.Tensor] | None = None) -> TrainState:
    """The training state after ``step`` steps; ``scalars`` (config, dataset) are stored as they are;
    ``rank_rngs``: every rank's torch RNG state in rank order when several processes train (rank 0's is
    this process's)."""
    tensors = {f"model.{k}": v.detach().contiguous().cpu().clone() for k, v in policy.state_dict().items()}
    opt_sd = opt.state_dict()
    opt_keys: dict[str, list[str]] = {}
    opt_scalars: dict[str, dict[str, Any]] = {}
    for i, st in opt_sd["state"].items():
        for key, value in st.items():
            if torch.is_tensor(value):
                tensors[f"opt.{i}.{key}"] = value.detach().contiguous().cpu().clone()
                opt_keys.setdefault(str(i), []).append(key)
            else:
                opt_scalars.setdefault(str(i), {})[key] = value
    for i, e in enumerate(ema or []):
        tensors[f"ema.{i}"] = e.detach().contiguous().cpu().clone()
    tensors["rng.torch"] = torch.get_rng_state()
    for r, rng in enumerate(rank_rngs or []):
        if r > 0:
            tensors[f"rng.torch.{r}"] = rng
    tensors["rng.sampler"] = gen.get_state()
    tensors["losses"] = torch.tensor(losses, dtype=torch.float64)
    np_state = np.random.get_state(legacy=False)
    meta = {
        "version": VERSION, "step": step, "seconds": seconds, "rows": rows, "world_size": max(1, len(rank_rngs or [])),
        "scheduler": sched.state_dict(),
        "param_groups": opt_sd["param_groups"], "opt_keys": opt_keys, "opt_scalars": opt_scalars,
        "numpy": {**np_state, "state": {"key": np_state["state"]["key"].tolist(), "pos": int(np_state["state"]["pos"])}},
        "python": _python_state(),
        **scalars,
    }
    return TrainState(tensors, meta)


def save_state(state: TrainState, run_dir: str | Path) -> Path:
    """Writes ``state`` to RUN/train_state.safetensors atomically (see the module docstring)."""
    path = state_path(run_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        save_file(state.tensors, str(tmp), metadata={_KEY: json.dumps(state.meta)})
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except (OSError, SafetensorError) as e:
        tmp.unlink(missing_ok=True)
        reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e).splitlines()[0]
        kept = "the previous checkpoint is kept" if path.is_file() else "no checkpoint was kept"
        raise IlkitError(f"run {path.parent}: cannot write the training checkpoint {path.name} at step {state.step} "
                         f"({reason}); {kept}") from None
    return path


def load_state(run_dir: str | Path) -> TrainState | None:
    """RUN/train_state.safetensors read back (None when there is none); a damaged file is a one-line error."""
    path = state_path(run_dir)
    if not path.is_file():
        return None
    try:
        with safe_open(str(path), "pt") as f:
            meta_text = (f.metadata() or {}).get(_KEY)
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except (SafetensorError, OSError) as e:
        raise IlkitError(f"run {path.parent}: {path.name} is not a readable checkpoint ({str(e).splitlines()[0]})") from None
    try:
        meta = json.loads(meta_text or "")
    except json.JSONDecodeError:
        meta = None
    if not isinstance(meta, dict) or meta.get("version") != VERSION or not isinstance(meta.get("step"), int):
        raise IlkitError(f"run {path.parent}: {path.name} has no ilkit training state (version {VERSION})")
    return TrainState(tensors, meta)


def restore(state: TrainState, policy: torch.nn.Module, opt: torch.optim.Optimizer, sched: Any,
            ema: list[torch.Tensor] | None, gen: torch.Generator, rank: int = 0) -> tuple[list[float], list[dict[str, float]]]:
    """Puts ``state`` back into the objects of a freshly set-up run (of process ``rank``: its own torch
    RNG); returns its losses and metrics rows."""
    t, meta = state.tensors, state.meta
    policy.load_state_dict({k[len("model."):]: v for k, v in t.items() if k.startswith("model.")})
    opt_state: dict[int, dict[str, Any]] = {}
    for i, keys in meta["opt_keys"].items():
        opt_state[int(i)] = {key: t[f"opt.{i}.{key}"] for key in keys}
    for i, extra in meta["opt_scalars"].items():
        opt_state.setdefault(int(i), {}).update(extra)
    groups = [{**g, **({"betas": tuple(g["betas"])} if "betas" in g else {})} for g in meta["param_groups"]]
    opt.load_state_dict({"state": opt_state, "param_groups": groups})
    sched.load_state_dict(meta["scheduler"])
    if ema is not None:
        with torch.no_grad():
            for i, e in enumerate(ema):
                e.copy_(t[f"ema.{i}"])
    torch.set_rng_state(t["rng.torch" if rank == 0 else f"rng.torch.{rank}"])
    gen.set_state(t["rng.sampler"])
    np_state = meta["numpy"]
    np.random.set_state({**np_state, "state": {"key": np.array(np_state["state"]["key"], dtype=np.uint32),
                                               "pos": np_state["state"]["pos"]}})
    version, internal, gauss = meta["python"]
    random.setstate((version, tuple(internal), gauss))
    return [float(x) for x in t["losses"].tolist()], list(meta["rows"])


def remove_state(run_dir: str | Path) -> None:
    """Drops the checkpoint once the run's final files are written (a finished run needs none)."""
    state_path(run_dir).unlink(missing_ok=True)


def _python_state() -> list[Any]:
    version, internal, gauss = random.getstate()
    return [version, list(internal), gauss]
