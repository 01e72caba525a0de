"""Behaviour cloning: fit a normalizer, build a policy for a dataset, and train it.

The trainer knows only ``policy.compute_loss(batch)``; every head trains through the same loop.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import torch
from tqdm import tqdm

from ilkit.algos import distributed
from ilkit.algos import train_state as ts
from ilkit.data.dataset import Dataset, StepArrays
from ilkit.data.normalizer import Normalizer
from ilkit.data.schema import ACTION, OBS, DatasetInfo, is_image
from ilkit.data.windows import Windows
from ilkit.errors import IlkitError
from ilkit.policies.device import autocast, resolve_device
from ilkit.policies.checkpoint import read_config, save_ensemble, save_policy
from ilkit.policies.config import PolicyConfig, PolicySpec
from ilkit.policies.ensemble import Ensemble
from ilkit.policies.policy import Policy, build_policy
from ilkit.policies.renormalize import refit_observation_normalizer

# A sampler draws the window indices of one batch: (batch_size, generator) -> (B,) long tensor.
Sampler = Callable[[int, torch.Generator], torch.Tensor]


@dataclass
class TrainConfig:
    """Optimisation settings (the policy's shape lives in PolicyConfig)."""

    steps: int = 3000
    """Gradient steps."""
    batch_size: int = 256
    """Windows per batch."""
    lr: float = 1e-3
    """Peak learning rate of AdamW."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    warmup_steps: int = 100
    """Linear warm-up steps before the cosine decay."""
    grad_clip: float = 1.0
    """Max gradient norm (0 disables clipping)."""
    obs_noise: float = 0.0
    """Std of Gaussian noise added to the normalized observations of every batch (0: none)."""
    ema: float = 0.0
    """EMA decay of the weights (e.g. 0.999); 0 disables. The saved weights are the EMA ones."""
    seed: int = 0
    """Seeds weight init and batch sampling."""
    log_every: int = 50
    """Steps between metric rows in metrics.csv."""
    progress: bool = True
    """Show a progress bar (only on a terminal)."""
    device: str = "cpu"
    """Where training runs: ``cpu``, ``cuda``, ``cuda:N`` or ``auto`` (CUDA with bf16 autocast where present,
    else the CPU); the saved policy is always on the CPU."""
    checkpoint_every: int = 500
    """Steps between resumable checkpoints (RUN/train_state.safetensors: weights, optimizer, schedule, EMA,
    every RNG, the metrics so far; ``ilkit train --resume RUN`` goes on from the latest). 0: none."""

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 1:
            raise IlkitError(f"steps and batch_size must be >= 1, got steps={self.steps}, batch_size={self.batch_size}")
        if not 0.0 <= self.ema < 1.0:
            raise IlkitError(f"ema must be in [0, 1), got {self.ema}")
        if not self.lr > 0:  # also rejects nan
            raise IlkitError(f"lr must be > 0, got {self.lr}")
        if not self.obs_noise >= 0:
            raise IlkitError(f"obs_noise must be >= 0, got {self.obs_noise}")
        resolve_device(self.device)  # an unknown name, or cuda where there is none: one line now
        if self.checkpoint_every < 0:
            raise IlkitError(f"checkpoint_every must be >= 0 (0: no checkpoints), got {self.checkpoint_every}")


@dataclass
class TrainResult:
    losses: list[float]
    seconds: float
    samples_per_second: float
    metrics: list[dict[str, float]] = field(default_factory=list)


def fit_normalizer(steps: StepArrays, discrete: bool) -> Normalizer:
    """mean_std for observations, min_max to [-1, 1] for continuous actions, identity for discrete ones."""
    modes = {OBS: "mean_std", ACTION: "identity" if discrete else "min_max"}
    return Normalizer.fit({OBS: steps.obs, ACTION: steps.action}, modes)


def check_settings(head: str, *, discrete: bool | None = None, execute: str | None = None, **shape: Any) -> None:
    """One-line errors for a head and its settings before any data or training: the name (and, with
    ``discrete``, that it fits the action kind), the shape options of ``PolicyConfig`` (chunk, n_obs,
    hidden, depth, head_kwargs) and the executor."""
    from ilkit.execute.executors import make_executor
    from ilkit.policies.registry import HEADS

    if head not in HEADS:
        raise IlkitError(f"unknown policy {head!r}: use one of {', '.join(HEADS)}")
    kind = HEADS[head].discrete
    if discrete is not None and kind != discrete:
        raise IlkitError(f"policy {head!r} needs {'discrete' if kind else 'continuous'} actions, not {'discrete' if discrete else 'continuous'} ones")
    cfg = PolicyConfig(head=head, obs_shape=(3,), action_dim=1, action_choices=3 if kind else None, **shape)
    try:
        HEADS[head](cfg.hidden, cfg.action_dim, cfg.chunk, cfg.action_choices, **cfg.head_kwargs)
    except TypeError as e:
        raise IlkitError(f"policy {head!r}: bad head option ({e})") from None
    make_executor(execute or cfg.execute, cfg.chunk, kind)


def check_spec(spec: PolicySpec, *, discrete: bool | None = None) -> None:
    """``check_settings`` for a whole ``PolicySpec``: its head, shape options and executor."""
    check_settings(spec.head, discrete=discrete, execute=spec.execute, chunk=spec.chunk, n_obs=spec.n_obs,
                   hidden=spec.hidden, depth=spec.depth, head_kwargs=spec.head_kwargs)


def lr_factor(step: int, warmup: int, total: int) -> float:
    """Linear warm-up to 1, then cosine decay to 0 at ``total``."""
    if step < warmup:
        return (step + 1) / warmup
    progress = (step - warmup) / max(1, total - warmup)
    return 0.5 * (1 + math.cos(math.pi * min(1.0, progress)))


def train(policy: Policy, windows: Windows, config: TrainConfig, out_dir: str | Path | None = None,
          sampler: Sampler | None = None, extra: dict[str, Any] | None = None, *, resume: bool = False) -> TrainResult:
    """Trains ``policy`` in place on ``windows``; writes metrics.csv (and a checkpoint) into ``out_dir``.

    With ``out_dir`` and ``config.checkpoint_every`` > 0 the training state is saved there every
    ``checkpoint_every`` steps (``ilkit.algos.train_state``) and removed once the final files are
    written; ``resume=True`` goes on from that state (from step 0 if there is none) and ends with the
    same weights, losses and metrics rows as a run never stopped (timings aside). Errors: a checkpoint of
    other settings, another policy, other data or another number of processes than this call's.

    Under ``torchrun`` with N > 1 ranks (``ilkit.algos.distributed``) every rank calls this with the same
    arguments: each computes the loss on its B / N slice of the same global batch, DDP averages the
    gradients, the losses and metrics logged are the means over ranks, and only rank 0 writes into
    ``out_dir``; every rank returns the same weights and result once rank 0 has written. Error: a
    ``batch_size`` that does not divide by N."""
    ranks, device = distributed.setup(config.device)
    distributed.check_batch(config.batch_size, ranks.world)
    policy.to(device)
    gen = torch.Generator().manual_seed(config.seed)
    sampler = sampler or (lambda b, g: torch.randint(0, len(windows), (b,), generator=g))
    opt = torch.optim.AdamW(policy.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: lr_factor(s, config.warmup_steps, config.steps))
    ema = [p.detach().clone() for p in policy.parameters()] if config.ema > 0 else None
    rows: list[dict[str, float]] = []
    losses: list[float] = []
    every = config.checkpoint_every if out_dir is not None else 0
    write_dir = out_dir if ranks.main else None  # only rank 0 writes; every rank reads a checkpoint
    scalars = {"config": _json(asdict(replace(config, progress=True))), "extra": _data_identity(extra or {}), "windows": len(windows)}
    first, before = 0, 0.0
    if ranks.rank > 0:  # rank 0 keeps the one-process stream; the others draw their own noise
        torch.manual_seed(distributed.rank_seed(config.seed, ranks.rank))
    state = ts.load_state(out_dir) if resume and out_dir is not None else None
    if state is not None:
        _check_resumable(state, scalars, Path(out_dir), ranks.world)  # type: ignore[arg-type]
        try:
            losses, rows = ts.restore(state, policy, opt, sched, ema, gen, rank=ranks.rank)
        except (RuntimeError, KeyError, ValueError) as e:
            raise IlkitError(f"run {out_dir}: {ts.STATE} does not fit this policy ({str(e).splitlines()[0][:200]})") from None
        first, before = state.step, float(state.meta["seconds"])
    loss_of = distributed.loss_module(policy, ranks, device)
    writer = _tensorboard(write_dir, purge_step=first if resume else None)
    policy.train()
    start = time.perf_counter() - before
    bar = tqdm(range(first, config.steps), disable=None if config.progress and ranks.main else True,
               desc=f"train {policy.config.head}", unit="step", dynamic_ncols=True, initial=first, total=config.steps)
    for step in bar:
        idx = distributed.shard(sampler(config.batch_size, gen), ranks)  # every rank draws the global batch
        batch = windows.batch(idx)
        if device.type != "cpu":
            batch = {k: v.to(device, non_blocking=True) for k, v in batch.items()}
        with autocast(device):
            loss, metrics = loss_of(batch, config.obs_noise)
        value, *means = distributed.mean([loss.item(), *metrics.values()], ranks, device)
        metrics = dict(zip(metrics, means))
        if not math.isfinite(value):  # the mean over ranks: every rank stops at the same step
            raise IlkitError(f"training diverged at step {step}: loss is {value} (lower --lr?)")
        opt.zero_grad(set_to_none=True)
        loss.backward()  # with several ranks DDP averages the gradients here
        if config.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(policy.parameters(), config.grad_clip)
        opt.step()
        sched.step()
        if ema is not None:
            with torch.no_grad():
                for e, p in zip(ema, policy.parameters()):
                    e.lerp_(p.detach(), 1 - config.ema)
        losses.append(value)
        if step % config.log_every == 0 or step == config.steps - 1:
            elapsed = time.perf_counter() - start
            row = {"step": step, "loss": value, "lr": sched.get_last_lr()[0],
                   "samples_per_s": (step + 1) * config.batch_size / max(elapsed, 1e-9), **metrics}
            rows.append(row)
            bar.set_postfix(loss=f"{value:.4f}", sps=f"{row['samples_per_s']:.0f}")
            if writer is not None:
                for k, v in row.items():
                    if k != "step":
                        writer.add_scalar(k, v, step)
        if every and (step + 1) % every == 0 and step + 1 < config.steps:
            rngs = distributed.rng_states(ranks) if ranks.active else None  # a collective: every rank, same step
            if write_dir is not None:
                done = ts.capture(step + 1, policy, opt, sched, ema, gen, losses, rows, time.perf_counter() - start, scalars, rngs)
                ts.save_state(done, write_dir)
                _write_csv(Path(write_dir) / "metrics.csv", rows)
    seconds = time.perf_counter() - start
    if ema is not None:
        with torch.no_grad():
            for e, p in zip(ema, policy.parameters()):
                p.copy_(e)
    policy.to("cpu")
    policy.eval()
    if writer is not None:
        writer.close()
    result = TrainResult(losses, seconds, config.steps * config.batch_size / max(seconds, 1e-9), rows)
    if write_dir is not None:
        _write_csv(Path(write_dir) / "metrics.csv", rows)
        save_policy(policy, write_dir, {"train": asdict(config), "train_seconds": seconds, **(extra or {})})
        ts.remove_state(write_dir)  # config.json, written last, marks the run finished
    distributed.barrier(ranks)  # no rank returns before rank 0 has written the run
    return result


def _check_resumable(state: ts.TrainState, scalars: dict[str, Any], run: Path, world: int) -> None:
    """One-line error when ``state`` was saved by a run of other settings, on other data or by another
    number of processes (each rank's noise stream is in the checkpoint)."""
    if state.world_size != world:
        raise IlkitError(f"run {run}: {ts.STATE} was saved by {state.world_size} training process(es), this is "
                         f"{world}: resume it with --nproc {state.world_size}")
    for key, what in (("config", "train settings"), ("windows", "training windows (data)"), ("extra", "dataset")):
        if state.meta.get(key) != scalars[key]:
            have, want = state.meta.get(key), scalars[key]
            if isinstance(have, dict) and isinstance(want, dict):
                diff = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
                detail = ", ".join(f"{k}: {have.get(k)!r} then, {want.get(k)!r} now" for k in diff[:3])
            else:
                detail = f"{have!r} then, {want!r} now"
            raise IlkitError(f"run {run}: {ts.STATE} was saved with other {what} ({detail[:300]}); "
                             "resume it unchanged or start a new run")


def _json(obj: Any) -> Any:
    """``obj`` as it reads back from JSON (tuples become lists), for comparing with a saved state."""
    return json.loads(json.dumps(obj))


def _data_identity(extra: dict[str, Any]) -> Any:
    """``extra`` without the dataset's path (a resume may name the same dataset from another directory)."""
    out = _json(extra)
    if isinstance(out.get("dataset"), dict):
        out["dataset"].pop("path", None)
    return out


def fit_policy(steps: StepArrays, info: DatasetInfo, spec: PolicySpec, config: TrainConfig,
               out_dir: str | Path | None = None, *, init: Policy | None = None, sampler: Sampler | None = None,
               extra: dict[str, Any] | None = None, resume: bool = False) -> tuple[Policy, TrainResult]:
    """The BC recipe on loaded ``steps`` of a dataset with schema ``info``: fit the normalizer, build the
    policy of ``spec`` (or, with ``init``, continue from that policy, its observation statistics refit to
    ``steps`` and its first layer rescaled to compute the same function), build windows, train, save.
    BC and every DAgger round train through here."""
    torch.manual_seed(config.seed)
    if init is not None:
        policy = init
        refit_observation_normalizer(policy, fit_normalizer(steps, policy.config.discrete))
    else:
        act = info.action
        images = {name: f.shape for name, f in info.features.items() if is_image(name)}
        pcfg = PolicyConfig.for_data(spec, info.obs.shape, act.size, act.choices, images=images)
        policy = build_policy(pcfg, fit_normalizer(steps, pcfg.discrete))
        policy.fit_data(torch.from_numpy(steps.action))
    windows = Windows(steps, n_obs=policy.config.n_obs, chunk=policy.config.chunk)
    return policy, train(policy, windows, config, out_dir, sampler=sampler, extra=extra, resume=resume)


def train_on_dataset(dataset: Dataset, head: str, config: TrainConfig, out_dir: str | Path | None = None,
                     episodes: list[int] | None = None, *, resume: bool = False,
                     **policy_overrides: Any) -> tuple[Policy, TrainResult]:
    """BC on ``dataset`` (or its ``episodes``) with a ``head`` policy whose other ``PolicySpec`` fields are
    ``policy_overrides``; saved into ``out_dir`` with the dataset it came from (``resume``: see ``train``)."""
    steps = dataset.load_steps(episodes)
    extra = {"dataset": {"path": str(dataset.root), "env_id": dataset.info.env_id,
                         "env_kwargs": dataset.info.extra.get("env_kwargs", {}), "episodes": len(steps.metas),
                         "steps": int(len(steps.action)), "features": {k: f.to_json() for k, f in dataset.info.features.items()}}}
    return fit_policy(steps, dataset.info, PolicySpec(head=head, **policy_overrides), config, out_dir, extra=extra, resume=resume)


def train_ensemble(dataset: Dataset, head: str, config: TrainConfig, members: int, out_dir: str | Path | None = None,
                   episodes: list[int] | None = None, combine: str | None = None, *, resume: bool = False,
                   **policy_overrides: Any) -> tuple[Ensemble, TrainResult]:
    """``members`` BC policies on the same data, seeds ``config.seed + i``; saved as ``out_dir/member-i``
    plus the ensemble's config.json. The result's seconds add up every member's training; its losses are
    the members' mean loss per step; its metrics are member 0's. ``resume``: members already saved are
    loaded (their losses are then those of their metrics.csv rows and leave the mean per step), the one
    in progress goes on from its checkpoint."""
    if members < 1:
        raise IlkitError(f"--ensemble must be >= 1, got {members}")
    policies, results = [], []
    for i in range(members):
        member_dir = Path(out_dir) / f"member-{i}" if out_dir is not None else None
        if resume and member_dir is not None and finished_run(member_dir):
            pol, res = _load_finished(member_dir)
        else:
            pol, res = train_on_dataset(dataset, head, replace(config, seed=config.seed + i), member_dir, episodes,
                                        resume=resume, **policy_overrides)
        policies.append(pol)
        results.append(res)
    ensemble = Ensemble(policies, combine)
    if out_dir is not None:
        save_ensemble(ensemble, out_dir, [f"member-{i}" for i in range(members)],
                      extra={"dataset": read_config(Path(out_dir) / "member-0").get("dataset")})
    seconds = sum(r.seconds for r in results)
    samples = sum(r.samples_per_second * r.seconds for r in results)
    full = [r.losses for r in results if len(r.losses) == config.steps] or [r.losses for r in results]
    losses = [sum(step) / len(full) for step in zip(*full)]
    return ensemble, TrainResult(losses=losses, seconds=seconds,
                                 samples_per_second=samples / max(seconds, 1e-9), metrics=results[0].metrics)


def finished_run(run_dir: str | Path) -> bool:
    """Whether ``run_dir`` holds a finished training run: its config.json (written last) and no checkpoint."""
    return (Path(run_dir) / "config.json").is_file() and not ts.state_path(run_dir).is_file()


def _load_finished(run_dir: Path) -> tuple[Policy, TrainResult]:
    """A finished member run read back: the policy, and its result from config.json and metrics.csv."""
    from ilkit.policies.checkpoint import load_policy

    policy = load_policy(run_dir)
    assert isinstance(policy, Policy)
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = [{k: float(v) for k, v in r.items() if v != ""} for r in csv.DictReader(f)]
    seconds = float(read_config(run_dir).get("train_seconds") or 0.0)
    steps = len(rows) and rows[-1]["step"] + 1
    batch = float(read_config(run_dir).get("train", {}).get("batch_size", 0))
    return policy, TrainResult([r["loss"] for r in rows], seconds, steps * batch / max(seconds, 1e-9), rows)


def _write_csv(path: Path, rows: list[dict[str, float]]) -> None:
    """Writes ``rows`` to ``path`` through a temporary file renamed over it (a kill leaves the old file or the new)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


def _tensorboard(out_dir: str | Path | None, purge_step: int | None = None) -> Any:
    """A tensorboard writer into RUN/tb (None without the package); ``purge_step``: a resumed run's first
    step, so that the events a killed run logged after its checkpoint are dropped."""
    if out_dir is None:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter  # needs the optional tensorboard package
    except ImportError:
        return None
    return SummaryWriter(str(Path(out_dir) / "tb"), purge_step=purge_step)


@dataclass
class EnsembleConfig:
    """Members trained on the same data (seeds seed..seed+N-1) that act as one policy."""

    members: int = 1
    """1: a single policy."""
    combine: str | None = None
    """``mean`` (default for mse) or ``mixture`` (default for the other heads); see ``ilkit.policies.ensemble``."""

    def __post_init__(self) -> None:
        from ilkit.policies.ensemble import COMBINES

        if self.members < 1:
            raise IlkitError(f"ensemble.members must be >= 1, got {self.members}")
        if self.combine is not None and (self.members == 1 or self.combine not in COMBINES):
            raise IlkitError(f"ensemble.combine {self.combine!r}: use {' or '.join(COMBINES)}, with ensemble.members > 1")


@dataclass
class BCConfig:
    """``ilkit train``'s settings: the policy, the optimisation and the ensemble."""

    policy: PolicySpec = field(default_factory=PolicySpec)
    train: TrainConfig = field(default_factory=TrainConfig)
    ensemble: EnsembleConfig = field(default_factory=EnsembleConfig)
