"""Covariate shift in evaluation (``ilkit eval --shift``): where a policy's rollouts leave the support of its
demonstrations (``ilkit.data.support``), and when failed episodes first did."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ilkit.data.support import ShiftReport, shift_report

__all__ = ["ShiftReport", "save_shift_plot", "shift_report"]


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
