"""What a DAgger run shows after each round: its progress line and its figures.

    round_line(row)          ``round 2: 3 take-overs (steps 31, 58, 102), labels 450, success 0.600, ...``
    plot_rounds(rows, path)  RUNDIR/success_vs_labels.png: success (and disagreement) vs expert labels
    plot_takeovers(...)      RUNDIR/takeovers.png: where (obs[0], obs[1]) each take-over started, per round
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def takeover_text(steps: list[list[int]]) -> str:
    """``3 take-overs (steps 31, 58; 102)`` for the take-over start steps of each rollout (``;`` between rollouts)."""
    n = sum(len(s) for s in steps)
    if n == 0:
        return "0 take-overs"
    where = "; ".join(", ".join(map(str, s)) for s in steps if s)
    return f"{n} take-over{'s' if n != 1 else ''} (step{'s' if n != 1 else ''} {where})"


def round_line(row: dict[str, Any]) -> str:
    """One round's progress line: its take-overs (gated rounds with rollouts), labels, success, disagreement."""
    parts = []
    if row.get("takeover_steps") is not None and row.get("rollout_steps"):
        parts.append(takeover_text(row["takeover_steps"]))
    dis = row.get("disagreement")
    parts += [f"labels {row['expert_labels']}", f"success {row['success_rate']:.3f}",
              f"disagreement {'n/a' if dis is None else f'{dis:.3f}'}"]
    return f"round {row['round']}: " + ", ".join(parts)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_rounds(rows: list[dict[str, Any]], path: Path) -> Path:
    """Success rate (and disagreement, where measured) vs expert labels, one point per round."""
    plt = _pyplot()
    x = [r["expert_labels"] for r in rows]
    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    ax.plot(x, [r["success_rate"] for r in rows], "o-", label="success rate")
    dis = [(xi, r["disagreement"]) for xi, r in zip(x, rows) if r.get("disagreement") is not None]
    if dis:
        ax.plot(*zip(*dis), "s--", label="disagreement", alpha=0.7)
    ax.set_xlabel("expert labels")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_takeovers(points: dict[int, np.ndarray], path: Path, extent: tuple[float, float, float, float] | None = None) -> Path:
    """Where each take-over started: ``points`` maps a round to its (N, 2) (obs[0], obs[1]) starts; one colour a round.
    ``extent`` (x0, x1, y0, y1): the axes' limits (the env's whole scene), else the points'."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(3.2, 4.2))
    for r in sorted(points):
        p = np.asarray(points[r], np.float64).reshape(-1, 2)
        ax.scatter(p[:, 0], p[:, 1], s=18, label=f"round {r} ({len(p)})", color=plt.cm.tab10(r % 10))
    if extent is not None:
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("obs[0] (x)")
    ax.set_ylabel("obs[1] (y)")
    ax.set_title("where the person took over", fontsize=9)
    if points:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
