"""Data-parallel training over processes: PyTorch DDP, launched by ``torchrun`` (gloo on CPU, NCCL on GPU).

``torchrun`` starts one process per rank and tells each its place through the environment (``RANK``,
``WORLD_SIZE``, ``LOCAL_RANK``, ``MASTER_ADDR``/``MASTER_PORT``). ``bc.train`` reads it with ``setup``:
without those variables (or with ``WORLD_SIZE=1``) nothing changes and training stays in one process.
With N ranks each step goes::

    sampler(B, gen) ──(B,) global indices, the same on every rank (same seed, same generator)──┐
       rank r gathers only its slice idx[r*B/N : (r+1)*B/N] ──> compute_loss ──> backward      │
       DDP all-reduces (averages) the gradients ──> every rank takes the same AdamW step  <─────┘

so for a loss that is a plain mean over the batch's rows the averaged gradient is the one-process
gradient of the same global batch (with padded action chunks it is the mean of the shards' masked means,
which differs slightly from the masked mean of the whole batch). ``B`` must divide by N. Rank 0 writes
every file; the other ranks compute and wait. ``launch`` is what ``ilkit train --nproc N`` runs: the
same command again under ``python -m torch.distributed.run --standalone``.
"""

from __future__ import annotations

import glob
import os
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ilkit.errors import IlkitError
from ilkit.policies.device import resolve_device


@dataclass(frozen=True)
class Ranks:
    """This process's place among the training processes (one process: rank 0 of 1)."""

    rank: int = 0
    """Global rank, 0..world-1; rank 0 writes the run's files."""
    world: int = 1
    """Processes in all, over every machine."""
    local_rank: int = 0
    """Rank on this machine (picks the GPU: cuda:local_rank)."""

    @property
    def main(self) -> bool:
        return self.rank == 0

    @property
    def active(self) -> bool:
        return self.world > 1


def from_env() -> Ranks:
    """The ranks ``torchrun`` set in the environment; ``Ranks()`` outside torchrun. Bad values: one line."""
    if "WORLD_SIZE" not in os.environ:
        return Ranks()
    try:
        ranks = Ranks(int(os.environ.get("RANK", "0")), int(os.environ["WORLD_SIZE"]), int(os.environ.get("LOCAL_RANK", "0")))
    except ValueError:
        raise IlkitError("RANK, WORLD_SIZE and LOCAL_RANK must be integers (torchrun sets them)") from None
    if ranks.world < 1 or not 0 <= ranks.rank < ranks.world or ranks.local_rank < 0:
        raise IlkitError(f"RANK={ranks.rank} WORLD_SIZE={ranks.world} LOCAL_RANK={ranks.local_rank}: "
                         "need 0 <= RANK < WORLD_SIZE (torchrun sets them)")
    return ranks


def setup(device_spec: str) -> tuple[Ranks, torch.device]:
    """This process's ranks and training device; under torchrun with several ranks, also joins the process
    group (once; gloo for the CPU, NCCL for CUDA, where rank r uses ``cuda:LOCAL_RANK``). Errors: a device
    number given with several ranks, fewer GPUs on this machine than ranks."""
    ranks = from_env()
    device = resolve_device(device_spec)
    if not ranks.active:
        return ranks, device
    if device.type == "cuda":
        if ":" in device_spec:
            raise IlkitError(f"--device {device_spec}: with several processes rank r takes cuda:LOCAL_RANK; use --device cuda")
        if ranks.local_rank >= torch.cuda.device_count():
            raise IlkitError(f"local rank {ranks.local_rank} has no GPU: this machine has {torch.cuda.device_count()}; "
                             "start at most that many processes per machine")
        device = torch.device("cuda", ranks.local_rank)
        torch.cuda.set_device(device)
    if not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return ranks, device


def shutdown() -> None:
    """Leaves the process group (if this process joined one)."""
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        torch.distributed.destroy_process_group()


def check_batch(batch_size: int, world: int) -> None:
    """One-line error unless ``batch_size`` windows split evenly among ``world`` processes."""
    if batch_size % world:
        raise IlkitError(f"train.batch_size {batch_size} does not split among {world} processes: "
                         f"use a multiple of {world} (each process takes batch_size / {world} windows)")


def shard(idx: torch.Tensor, ranks: Ranks) -> torch.Tensor:
    """Rank r's contiguous slice of the global batch's indices (B,) -> (B / world,)."""
    b = len(idx) // ranks.world
    return idx[ranks.rank * b:(ranks.rank + 1) * b]


def rank_seed(seed: int, rank: int) -> int:
    """The seed of rank ``rank``'s torch RNG (noise of stochastic heads, obs_noise): apart from every other
    rank's and from ``seed + i`` (an ensemble member's)."""
    return int(np.random.SeedSequence([seed, rank]).generate_state(1)[0])


class LossModule(nn.Module):
    """The policy with ``forward = compute_loss``, so that DDP (which hooks ``forward``) can wrap it."""

    def __init__(self, policy: nn.Module) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, batch: dict[str, torch.Tensor], obs_noise: float) -> tuple[torch.Tensor, dict[str, float]]:
        return self.policy.compute_loss(batch, obs_noise=obs_noise)  # type: ignore[operator]


def loss_module(policy: nn.Module, ranks: Ranks, device: torch.device) -> nn.Module:
    """``policy``'s loss as a module: plain with one process, DDP-wrapped (gradients averaged) with several.

    Every head's loss uses every parameter, so DDP needs no search for unused ones; the heads' buffers
    (bins, masks, noise schedules) are fixed before training and equal on every rank, so they are synced
    once at the start and not before every forward."""
    module = LossModule(policy)
    if not ranks.active:
        return module
    from torch.nn.parallel import DistributedDataParallel

    return DistributedDataParallel(module, device_ids=[device.index] if device.type == "cuda" else None,
                                   forward_sync_buffers=False)


def mean(values: list[float], ranks: Ranks, device: torch.device) -> list[float]:
    """The mean over ranks of each of ``values`` (the same length on every rank); ``values`` with one process."""
    if not ranks.active:
        return values
    t = torch.tensor(values, dtype=torch.float64, device=device)
    torch.distributed.all_reduce(t)
    return (t / ranks.world).tolist()


def rng_states(ranks: Ranks) -> list[torch.Tensor]:
    """Every rank's torch RNG state, in rank order (a collective: every rank calls it at the same step)."""
    state = torch.get_rng_state()
    if not ranks.active:
        return [state]
    out: list[Any] = [None] * ranks.world
    torch.distributed.all_gather_object(out, state)
    return out


def barrier(ranks: Ranks) -> None:
    """Waits for every rank (no-op with one process)."""
    if ranks.active:
        torch.distributed.barrier()


# ---- ilkit train --nproc N -----------------------------------------------------------------------------


@dataclass
class Launched:
    """What the ranks of a ``launch`` left: the exit code, rank 0's output, and the error line to show."""

    returncode: int
    stdout: str
    stderr: str
    error: str | None
    """The first ``ilkit ...`` error line of rank 0, else of another rank (None when training succeeded)."""


def launch(args: list[str], nproc: int, threads: int | None = None) -> Launched:
    """Runs ``python -m ilkit.cli ARGS`` as ``nproc`` ranks under ``python -m torch.distributed.run
    --standalone`` on this machine and waits; each rank gets ``threads`` CPU threads (default: this
    machine's cores split among the ranks, unless OMP_NUM_THREADS is set). The ranks' output goes to log
    files that are read back here and removed on success (kept and named on a failure without an error line)."""
    env = dict(os.environ)
    if "OMP_NUM_THREADS" not in env or threads is not None:
        env["OMP_NUM_THREADS"] = str(threads or max(1, _cores() // nproc))
    logs = tempfile.mkdtemp(prefix="ilkit-train-ranks-")
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", str(nproc),
           "--log-dir", logs, "--redirects", "3", "-m", "ilkit.cli", *args]
    with open(Path(logs) / "torchrun.log", "w") as agent_log:
        rc = _run_until_done(subprocess.Popen(cmd, env=env, stdout=agent_log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL))
    out, err = _read_rank(logs, 0, "stdout"), _read_rank(logs, 0, "stderr")
    error = None
    if rc != 0:
        for rank in range(nproc):
            error = _error_line(_read_rank(logs, rank, "stderr"))
            if error is not None:
                break
        if error is None:
            tail = (Path(logs) / "torchrun.log").read_text(errors="replace").strip().splitlines()[-1:] or [""]
            error = (f"ilkit train: error: the {nproc} training processes failed (torchrun exit code {rc}) "
                     f"without an error line; their logs are in {logs} (last: {tail[0][:200]})")
            return Launched(rc, out, err, error)
    _remove(logs)
    return Launched(rc, out, err, error)


def _run_until_done(proc: subprocess.Popen) -> int:
    """Waits for torchrun; a SIGTERM to this process (or Ctrl-C) stops it and its ranks first, then
    comes back as KeyboardInterrupt."""
    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, stop)
    except ValueError:  # not the main thread: no handler, torchrun is still waited for
        previous = None
    try:
        return proc.wait()
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if proc.poll() is None:
            proc.terminate()  # torchrun passes it on to the ranks
            proc.wait()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _read_rank(logs: str, local_rank: int, stream: str) -> str:
    """Local rank ``local_rank``'s ``stream`` log under torchrun's LOGS/<run>/attempt_0/<rank>/ ('' if none)."""
    paths = sorted(glob.glob(os.path.join(logs, "*", "attempt_*", str(local_rank), f"{stream}.log")))
    return Path(paths[-1]).read_text(errors="replace") if paths else ""


def _error_line(stderr: str) -> str | None:
    """The first line a rank's ``ilkit`` command printed as its error."""
    for line in stderr.splitlines():
        if line.startswith("ilkit") and (": error: " in line or ": internal error: " in line):
            return line
    return None


def _remove(logs: str) -> None:
    import shutil

    shutil.rmtree(logs, ignore_errors=True)
