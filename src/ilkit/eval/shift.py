"""Covariate shift in evaluation (``ilkit eval --shift``): where a policy's rollouts leave the support of its
demonstrations (``ilkit.data.support``), and when failed episodes first did."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ilkit.data.support import Support
from ilkit.errors import IlkitError


@dataclass
class ShiftReport:
    """What ``--shift`` adds to an evaluation's JSON."""

    out_of_support_fraction: float
    """Fraction of all visited steps farther than the threshold from every demonstration state."""
    first_exit_step_median: float | None
    """Median over failed episodes of the first step outside the support (None: no failed episode left it)."""
    distance_quantiles: dict[str, float]
    threshold: float
    failed_left_support: float | None = None
    """Fraction of failed episodes that left the support at some step (None: no failure)."""
    per_episode: list[dict[str, Any]] = field(default_factory=list)
    """``seed``, ``success``, ``first_exit`` (None: never left) per episode."""


def shift_report(support: Support, episodes: Sequence[Any]) -> tuple[ShiftReport, list[np.ndarray]]:
    """The report over rollout ``episodes`` (``EpisodeResult``s), and each episode's (T,) distances."""
    dists = [support.distance(ep.obs) for ep in episodes]
    allv = np.concatenate(dists) if dists else np.zeros(0)
    if not len(allv):
        raise IlkitError("shift: no visited states to measure")
    per, exits = [], []
    for ep, d in zip(episodes, dists):
        out = np.flatnonzero(d > support.threshold)
        first = int(out[0]) if len(out) else None
        per.append({"seed": int(ep.seed), "success": bool(ep.success), "first_exit": first})
        if not ep.success:
            exits.append(first)
    failed_exits = [e for e in exits if e is not None]
    report = ShiftReport(
        out_of_support_fraction=float((allv > support.threshold).mean()),
        first_exit_step_median=float(np.median(failed_exits)) if failed_exits else None,
        distance_quantiles={f"q{int(100 * q)}": float(np.quantile(allv, q)) for q in (0.5, 0.9, 0.99)},
        threshold=support.threshold,
        failed_left_support=len(failed_exits) / len(exits) if exits else None,
        per_episode=per)
    return report, dists


def save_shift_plot(dists: list[np.ndarray], episodes: Sequence[Any], threshold: float, path: str) -> str:
    """Distance to the demonstrations against time, successes and failures in two colours, the threshold dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for ok, colour, label in ((True, "tab:green", "success"), (False, "tab:red", "failure")):
        first = True
        for ep, d in zip(episodes, dists):
            if bool(ep.success) == ok:
                ax.plot(d, color=colour, alpha=0.4, lw=1, label=label if first else None)
                first = False
    ax.axhline(threshold, color="k", ls="--", lw=1, label="support threshold")
    ax.set_xlabel("step")
    ax.set_ylabel("distance to nearest demo state (std units)")
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)
