"""Figures: rollouts drawn over the Fork scene, and sampled-action histograms at the Fork's decision state."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ilkit.data import Dataset  # noqa: E402
from ilkit.envs import fork  # noqa: E402
from ilkit.envs.experts import ForkExpert  # noqa: E402
from ilkit.rollout.runner import EpisodeResult  # noqa: E402

DISCRETE_STEERING = np.linspace(-1.0, 1.0, 5)  # ForkDiscrete-v0's default bins


def fork_decision_state() -> np.ndarray:
    """The observation where the Fork demos split: on the centre line, heading straight at the obstacle,
    half a step inside ``ForkExpert.DECIDE``.

    The expert swerves (full steering, left or right) on the first step that starts within ``DECIDE`` of
    the obstacle, and the car covers ``SPEED * DT`` per step, so that step starts at a distance in
    ``(DECIDE - SPEED * DT, DECIDE]``; this state is the middle of it. It is symmetric and no demo's own
    state, so a policy's answer here is its answer to the split, not its memory of one episode's side.
    """
    dy = ForkExpert.DECIDE - 0.5 * fork.SPEED * fork.DT
    return np.array([0.0, 5.0 - dy, 0.0, fork.SPEED, 0.0, dy], np.float32)


def fork_decision_actions(ds: Dataset) -> np.ndarray:
    """Every demo's steering on its first step within ``ForkExpert.DECIDE`` of the obstacle (its swerve):
    (episodes,) raw steering, discrete actions as their steering values."""
    steps = ds.load_steps()
    dy = steps.obs[:, 5]
    actions = []
    for e in range(len(steps.metas)):
        idx = np.arange(steps.starts[e], steps.ends[e] + 1)
        a = steps.action[idx[np.argmax(dy[idx] <= ForkExpert.DECIDE)]].reshape(-1)[0]
        actions.append(DISCRETE_STEERING[int(a)] if ds.info.action.discrete else float(a))
    return np.asarray(actions)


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
