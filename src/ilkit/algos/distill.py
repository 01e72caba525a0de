"""Reflow distillation (Liu et al., 2023): a trained flow policy into a student that samples in 1-2 steps.

    teacher run ──> for every training window: P noises x0 ──teacher, S_t steps──> x1      (once)
    student = a copy of the teacher ──flow-matching loss on the straight lines x0 -> x1──> student run

A flow policy's sampler is an ODE from noise to a chunk. Its paths curve, so few Euler steps land off
them; the teacher integrated with many steps (``teacher_steps``) defines a deterministic map x0 -> x1.
The student, initialised from the teacher, is trained with the same loss as the teacher but on those
pairs instead of on (fresh noise, demo chunk): regressing v(x_t, t) onto x1 - x0 along the straight
line between them makes its paths straight, so one Euler step from x0 already reaches (close to) the
teacher's x1. The student is an ordinary flow run (``ilkit eval`` loads it; ``--inference-steps`` still
applies), saved with ``student_steps`` as its default and a ``distill`` section in config.json naming
the teacher and these settings.

The pairs are drawn once, a fixed coupling (``pairs`` noises per window, seeded by ``train.seed``), as
reflow defines it: the student straightens the teacher's map on a known set of pairs, generating them
costs ``teacher_steps`` network calls per pair once rather than per training batch, and a run is
reproducible from its settings. ``pairs`` trades their number (coverage of the noise) against that
one-time cost.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from ilkit.algos.bc import TrainConfig, TrainResult, train
from ilkit.data.dataset import Dataset
from ilkit.data.schema import ACTION, ACTION_IS_PAD, ACTION_NOISE, OBS
from ilkit.data.windows import Windows
from ilkit.errors import IlkitError
from ilkit.policies.checkpoint import load_policy, read_config
from ilkit.policies.policy import Policy

METHOD = "reflow"


def _distill_train() -> TrainConfig:
    return TrainConfig(steps=1000, lr=3e-4, warmup_steps=50, checkpoint_every=0, progress=False)


@dataclass
class DistillConfig:
    """``ilkit distill``'s settings (``--set teacher_steps=50``, ``--set train.steps=2000``)."""

    teacher_steps: int = 20
    """Steps the teacher integrates each pair with (its own integrator): how exactly x1 follows its ODE."""
    pairs: int = 4
    """Noise draws x0 per training window (fixed once; windows x pairs pairs in all)."""
    student_steps: int = 1
    """The student's default sampling steps (saved as its ``inference_steps``; eval can still change it)."""
    batch: int = 2048
    """Pairs per teacher call while generating them (memory, not results)."""
    train: TrainConfig = field(default_factory=_distill_train)
    """The student's optimisation (from the teacher's weights, so a lower learning rate than training from scratch)."""

    def __post_init__(self) -> None:
        for name in ("teacher_steps", "pairs", "student_steps", "batch"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise IlkitError(f"distill: {name} must be an integer >= 1, got {value!r}")


class PairWindows:
    """The training set of the student: window i // P of ``windows`` with pair i % P's noise and target.

    ``batch(idx)`` gives what ``Windows.batch`` gives for those windows, with ``action`` replaced by the
    teacher's chunk x1 (raw, as every batch's actions are), ``action_is_pad`` all False (x1 is a whole
    chunk) and ``action.noise`` the x0 it was integrated from (normalized, (B, k, Da))."""

    def __init__(self, windows: Windows, noise: torch.Tensor, target: torch.Tensor) -> None:
        if len(noise) != len(target) or len(noise) % len(windows):
            raise IlkitError(f"distill: {len(noise)} noises and {len(target)} targets do not fit {len(windows)} windows")
        self.windows, self.noise, self.target = windows, noise, target
        self.pairs = len(noise) // len(windows)

    def __len__(self) -> int:
        return len(self.noise)

    def batch(self, idx: torch.Tensor) -> dict[str, torch.Tensor]:
        out = self.windows.batch(idx // self.pairs)
        out[ACTION] = self.target[idx]
        out[ACTION_IS_PAD] = torch.zeros(out[ACTION].shape[:2], dtype=torch.bool)
        out[ACTION_NOISE] = self.noise[idx]
        return out


def _observation(policy: Policy, batch: dict[str, torch.Tensor]) -> Any:
    """What ``policy.encode`` reads from a training batch (the state, or the state and its cameras)."""
    images = policy.config.images
    return {OBS: batch[OBS], **{k: batch[k] for k in images}} if images else batch[OBS]


@torch.no_grad()
def reflow_pairs(teacher: Policy, windows: Windows, pairs: int, steps: int, seed: int,
                 batch: int = 2048) -> tuple[torch.Tensor, torch.Tensor]:
    """For every window, ``pairs`` noises x0 ~ N(0, I) and the teacher's chunk from each in ``steps`` steps.

    Returns (noise (N * pairs, k, Da) normalized, target (N * pairs, k, Da) raw actions), pair j of window i
    at row i * pairs + j; seeded by ``seed``. The teacher's own step setting is left as it was."""
    pc = teacher.config
    n = len(windows) * pairs
    noise = torch.randn((n, pc.chunk, pc.action_dim), generator=torch.Generator().manual_seed(seed))
    target = torch.empty_like(noise)
    before = teacher.head.inference_steps
    teacher.eval()
    teacher.head.set_inference(steps=steps)
    try:
        for start in range(0, n, batch):
            rows = torch.arange(start, min(n, start + batch))
            features = teacher.encode(_observation(teacher, windows.batch(rows // pairs)))  # (b, F)
            target[rows] = teacher.normalizer.unnormalize(ACTION, teacher.head.transport(features, noise[rows]))
    finally:
        teacher.head.inference_steps = before
    return noise, target


def load_teacher(run: str | Path) -> Policy:
    """The flow policy of ``run``; a one-line error for a missing run, an ensemble or another head."""
    policy = load_policy(run)
    if not isinstance(policy, Policy):
        raise IlkitError(f"run {run}: an ensemble; distil one of its members (e.g. {Path(run) / 'member-0'})")
    if not policy.head.takes_noise:
        raise IlkitError(f"run {run}: reflow distils a flow policy, and this run's head is {policy.config.head!r} "
                         "(train one with --policy flow)")
    return policy


def check_data(teacher: Policy, dataset: Dataset, run: str | Path) -> None:
    """One-line error when ``dataset``'s observations or actions differ from those ``teacher`` was trained on."""
    pc, info = teacher.config, dataset.info
    have = (tuple(info.obs.shape), info.action.size, info.action.choices)
    want = (tuple(pc.obs_shape), pc.action_dim, pc.action_choices)
    if have != want:
        raise IlkitError(f"dataset {dataset.root}: observations {have[0]} and action_dim {have[1]} do not match run {run}'s "
                         f"{want[0]} and {want[1]}: distil on the teacher's own kind of data")


def distill(run: str | Path, dataset: Dataset, out: str | Path | None, config: DistillConfig | None = None,
            episodes: list[int] | None = None) -> tuple[Policy, TrainResult]:
    """Reflow-distils the flow policy of ``run`` on ``dataset``'s windows (or its ``episodes``'); with ``out``
    the student is saved there as a normal run whose config.json carries ``dataset`` and ``distill``
    (method, teacher, teacher_steps, pairs, coupling, student_steps, windows, pair_seconds). Returns the
    student and its training result. The teacher's normalizer is kept: the student reads and writes
    what the teacher does."""
    cfg = config or DistillConfig()
    teacher = load_teacher(run)
    check_data(teacher, dataset, run)
    steps = dataset.load_steps(episodes)
    windows = Windows(steps, n_obs=teacher.config.n_obs, chunk=teacher.config.chunk)
    started = time.perf_counter()
    noise, target = reflow_pairs(teacher, windows, cfg.pairs, cfg.teacher_steps, cfg.train.seed, cfg.batch)
    pair_seconds = time.perf_counter() - started
    student = load_teacher(run)  # its own copy of the weights, trained in place
    student.config.head_kwargs = {**student.config.head_kwargs, "inference_steps": cfg.student_steps}
    student.head.set_inference(steps=cfg.student_steps)
    teacher_cfg = read_config(run)
    extra = {
        "dataset": {"path": str(dataset.root), "env_id": dataset.info.env_id,
                    "env_kwargs": dataset.info.extra.get("env_kwargs", {}), "episodes": len(steps.metas),
                    "steps": int(len(steps.action)), "features": {k: f.to_json() for k, f in dataset.info.features.items()}},
        "distill": {"method": METHOD, "teacher": str(Path(run).resolve()), "teacher_steps": cfg.teacher_steps,
                    "teacher_integrator": teacher.head.integrator, "pairs": cfg.pairs, "coupling": "fixed",
                    "student_steps": cfg.student_steps, "windows": len(windows), "pair_seconds": pair_seconds,
                    "teacher_dataset": (teacher_cfg.get("dataset") or {}).get("path")},
    }
    del teacher
    return student, train(student, PairWindows(windows, noise, target), cfg.train, out, extra=extra)  # type: ignore[arg-type]
