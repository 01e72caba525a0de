"""Replaying a recorded episode: its actions, from its seed, checked against what was recorded.

``replay_episode`` rebuilds the env the dataset was collected in (``info.env_id`` under its recorded
``env_kwargs``), resets it with the episode's seed and steps the recorded actions, comparing the
observation before each step with the recorded one. A deterministic env and a faithful recording do
not diverge; the first step that does says where the env, its options or the recording changed.

Which actions: ``action``, or ``action.executed`` where the episode has that column (a DAgger
correction stores the expert's labels as ``action`` and what ran as ``action.executed``). Two kinds of
episode cannot be replayed, and the report says so instead of showing a divergence that means
nothing: DART episodes (tag ``action_noise`` > 0: the recorded labels are the expert's clean actions,
not the noisy ones that ran) and correction segments that start after step 0 of their rollout (tags
``intervention_start`` or ``pre_label_start`` > 0: the steps before them are not in the episode).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ilkit.data.dataset import Dataset, Episode
from ilkit.envs.registry import make_env
from ilkit.envs.spaces import to_env_action
from ilkit.errors import IlkitError

EXECUTED = "action.executed"
MAX_DIMS_LISTED = 16


@dataclass
class ReplayReport:
    """What replaying one episode found."""

    path: str
    episode: int
    seed: int
    replayable: bool
    """False when the recorded actions are not those that ran (``reason`` says why); nothing was stepped."""
    reason: str | None = None
    actions: str = "action"
    """The column whose actions were stepped: ``action`` or ``action.executed``."""
    steps_recorded: int = 0
    steps_replayed: int = 0
    first_divergence: int | None = None
    """The first step whose observation differs from the recorded one beyond tolerance; None if none does."""
    max_abs_diff: float = 0.0
    """The largest |replayed - recorded| observation value over every replayed step."""
    divergence_dims: dict[int, float] = field(default_factory=dict)
    """At ``first_divergence``: the (flattened) observation dimensions beyond tolerance -> their |diff|,
    largest first, at most 16."""
    recorded_success: bool | None = None
    replayed_success: bool | None = None
    """The env's ``is_success`` (or ``success``) after the last replayed step; None where it reports none."""
    env_end: str | None = None
    """``same``: the env ended on the last recorded step; ``earlier``: before it (the replay stopped there);
    ``later``: it had not ended when the recorded actions ran out."""
    video: str | None = None

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["divergence_dims"] = {str(k): v for k, v in self.divergence_dims.items()}
        return out


def replay_episode(root: str | Path, index: int, *, video: str | Path | None = None, atol: float = 1e-4,
                   rtol: float = 1e-5) -> ReplayReport:
    """Replays episode ``index`` of the dataset at ``root`` from its seed and compares its observations.

    A step diverges where |replayed - recorded| > ``atol`` + ``rtol`` * |recorded| in any observation
    value. ``video``: a .mp4 or .gif path for the replayed frames (rendered with ``render_mode="rgb_array"``).
    Returns a ``ReplayReport`` (``replayable`` False, with a reason, for episodes whose recorded actions
    are not the ones that ran). Raises a one-line ``IlkitError`` for a missing dataset or episode, an
    episode without a seed, an env that cannot be built, or a bad video path."""
    from ilkit.eval.video import check_video_path, save_video

    ds = Dataset(root)
    ep = ds.load_episode(index)
    where = f"dataset {ds.root} episode {index}"
    if ep.meta.seed is None:
        raise IlkitError(f"{where} has no seed, so it cannot be replayed (only episodes recorded with their env seed can)")
    if video is not None:
        video = check_video_path(video)
    column = EXECUTED if EXECUTED in ep.extra else "action"
    report = ReplayReport(path=str(ds.root), episode=index, seed=ep.meta.seed, replayable=True, actions=column,
                          steps_recorded=len(ep), recorded_success=ep.meta.success)
    reason = _not_replayable(ep, column)
    if reason is not None:
        report.replayable, report.reason = False, reason
        return report
    actions = ep.extra[EXECUTED] if column == EXECUTED else ep.action
    env = make_env(ds.info.env_id, render_mode="rgb_array" if video is not None else None,
                   **(ds.info.extra.get("env_kwargs") or {}))
    try:
        obs, info = env.reset(seed=ep.meta.seed)
        frames = [env.render()] if video is not None else []
        ended = False
        for t in range(len(ep)):
            _compare(report, t, obs, ep.obs[t], atol, rtol, where)
            obs, _, terminated, truncated, info = env.step(to_env_action(actions[t], env.action_space))
            report.steps_replayed = t + 1
            if video is not None:
                frames.append(env.render())
            ended = bool(terminated or truncated)
            if ended:
                break
        fps = env.metadata.get("render_fps") or ds.info.fps
    finally:
        env.close()
    report.env_end = ("earlier" if report.steps_replayed < len(ep) else "same") if ended else "later"
    success = info.get("is_success", info.get("success"))
    report.replayed_success = None if success is None else bool(success)
    if video is not None:
        report.video = str(save_video([frames], video, fps=fps))
    return report


def _not_replayable(ep: Episode, column: str) -> str | None:
    """Why the episode's ``column`` actions, stepped from its seed, would not be what ran; None if they would."""
    tags = ep.meta.tags
    noise = tags.get("action_noise") or 0
    if column != EXECUTED and isinstance(noise, (int, float)) and noise > 0:
        return (f"collected with action_noise {noise} (DART): the recorded actions are the expert's labels, "
                "not the noisy actions that ran")
    for key in ("intervention_start", "pre_label_start"):
        start = tags.get(key) or 0
        if isinstance(start, int) and start > 0:
            return (f"a segment that starts at step {start} of its rollout (tag {key}); the steps before it are not "
                    "in this episode (replay the run's rollouts dataset instead)")
    return None


def _compare(report: ReplayReport, t: int, obs: Any, recorded: np.ndarray, atol: float, rtol: float, where: str) -> None:
    """Adds step ``t``'s observation difference to ``report``."""
    want = np.asarray(recorded, dtype=np.float64).reshape(-1)
    got = np.asarray(obs, dtype=recorded.dtype).astype(np.float64).reshape(-1)  # as stored: float32 rounding is no divergence
    if got.shape != want.shape:
        raise IlkitError(f"{where} step {t}: the env's observation has {got.size} values but the recorded one {want.size} "
                         "(the env changed since the recording)")
    diff = np.abs(got - want)
    report.max_abs_diff = max(report.max_abs_diff, float(diff.max(initial=0.0)))
    over = np.flatnonzero(diff > atol + rtol * np.abs(want))
    if report.first_divergence is None and over.size:
        report.first_divergence = t
        top = over[np.argsort(-diff[over], kind="stable")][:MAX_DIMS_LISTED]
        report.divergence_dims = {int(d): float(diff[d]) for d in top}
