"""Figures: rollouts drawn over the Fork scene, and sampled-action histograms."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ilkit.envs import fork  # noqa: E402
from ilkit.rollout.runner import EpisodeResult  # noqa: E402


def _outcome_color(r: EpisodeResult) -> str:
    if r.success:
        return "tab:green"
    if r.info.get("collision"):
        return "tab:red"
    return "tab:orange"


def draw_fork_rollouts(ax: plt.Axes, results: Sequence[EpisodeResult], title: str) -> None:
    """Road, obstacles (one per episode, faint) and each trajectory coloured by outcome."""
    w = fork.ROAD_HALF_WIDTH
    ax.add_patch(plt.Rectangle((-w, 0), 2 * w, fork.LENGTH, color="0.85", zorder=0))
    ax.axhline(fork.LENGTH, color="k", lw=1)
    for r in results:
        ox, oy = r.obs[0, 0] + r.obs[0, 4], r.obs[0, 1] + r.obs[0, 5]
        ax.add_patch(plt.Circle((ox, oy), fork.OBSTACLE_RADIUS, color="tab:red", alpha=0.08, lw=0))
    for r in results:
        xy = np.concatenate([r.obs[:, :2], r.obs[-1:, :2]])
        ax.plot(xy[:, 0], xy[:, 1], color=_outcome_color(r), lw=0.8, alpha=0.6)
    n = len(results)
    s = sum(r.success for r in results)
    c = sum(bool(r.info.get("collision")) for r in results)
    ax.set_title(f"{title}\nsuccess {s}/{n}, collision {c}/{n}", fontsize=9)
    ax.set_xlim(-w - 0.3, w + 0.3)
    ax.set_ylim(-0.3, fork.LENGTH + 0.5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def save_figure(fig: plt.Figure, path: str | Path, dpi: int = 120) -> Path:
    """Lays out, writes (creating the folder) and closes a figure."""
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def save_fork_rollouts(panels: dict[str, Sequence[EpisodeResult]], path: str | Path) -> Path:
    """One panel per agent (title -> episodes), side by side, saved as PNG."""
    fig, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels), 5.2), squeeze=False)
    for ax, (title, results) in zip(axes[0], panels.items()):
        draw_fork_rollouts(ax, results, title)
    return save_figure(fig, path)


def save_action_histograms(samples: dict[str, np.ndarray], demo: np.ndarray, path: str | Path, xlabel: str = "steering") -> Path:
    """Per policy, a histogram of sampled actions (1-D) beside the demonstrations' actions at that state."""
    fig, axes = plt.subplots(1, len(samples), figsize=(2.6 * len(samples), 2.6), squeeze=False, sharey=True)
    bins = np.linspace(-1.1, 1.1, 45)
    for ax, (name, s) in zip(axes[0], samples.items()):
        ax.hist(demo, bins=bins, density=True, color="0.6", alpha=0.6, label="demos")
        ax.hist(np.asarray(s).reshape(-1), bins=bins, density=True, histtype="step", lw=1.5, color="tab:blue", label=name)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(xlabel)
    axes[0][0].legend(fontsize=7)
    return save_figure(fig, path)
