"""The DAgger run's datasets: the correction buffer, the rollout log, and how one rollout fills them.

    RUNDIR/corrections/   expert labels at learner-visited states (source policy, DAgger) or the
                          expert-driven segments of a gated rollout (source intervention)
    RUNDIR/rollouts/      every executed rollout with per-step flags; its line lists its corrections,
                          so it is their commit point (see ``ilkit.algos.dagger.loop``)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ilkit.algos.dagger.gates import action_deviations
from ilkit.data.dataset import Dataset, StepArrays
from ilkit.data.schema import ACTION, OBS, DatasetInfo, Feature
from ilkit.errors import IlkitError
from ilkit.rollout.runner import EpisodeResult


def _flag() -> Feature:
    return Feature("bool", (1,))


def buffers(root: Path, base: DatasetInfo) -> tuple[Dataset, Dataset]:
    act = base.action
    corr = DatasetInfo(base.env_id, base.fps, {OBS: base.obs, ACTION: act, "action.executed": act, "expert_acted": _flag()}, extra=base.extra)
    roll = DatasetInfo(base.env_id, base.fps, {OBS: base.obs, ACTION: act, "action.expert": act, "action.learner": act,
                                                "expert_acted": _flag(), "pre_intervention": _flag()}, extra=base.extra)
    return Dataset.create(root / "corrections", corr, exist_ok=True), Dataset.create(root / "rollouts", roll, exist_ok=True)


def intervention_segments(flags: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in a (T,) flag array as [start, end) step pairs."""
    f = np.concatenate([[False], np.asarray(flags, dtype=bool).reshape(-1), [False]])
    d = np.diff(f.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def pre_intervention_flags(segments: list[tuple[int, int]], length: int, pre_steps: int) -> np.ndarray:
    """(T,) True on the ``pre_steps`` learner steps just before each intervention starts."""
    out = np.zeros(length, dtype=bool)
    prev_end = 0
    for s, e in segments:
        out[max(prev_end, s - pre_steps):s] = True
        prev_end = e
    return out


def record_rollout(res: EpisodeResult, corr: Dataset, roll: Dataset, *, round_index: int, gated: bool,
                   pre_steps: int, interface: str, tau: float, discrete: bool, label_mask: np.ndarray | None = None,
                   label_pre_steps: int = 0) -> dict[str, Any]:
    """Writes one rollout's corrections, then its rollouts line (the commit point); returns its stats.

    Gated: the expert-driven segments, and with ``label_pre_steps`` N > 0 also the N learner steps
    before each (source ``policy``, the expert's labels at them; ``pre_label_segments`` in the tags).
    Otherwise every step, or with ``label_mask`` (T,) only the queried steps and those where the expert
    acted (a beta mixture's expert steps: the expert gave that action, so it is a label), as runs of
    consecutive steps (their [start, end) pairs in the tags: ``query_segments``)."""
    ea, la, acted = res.extras["expert_action"], res.extras["learner_action"], res.extras["expert_acted"].astype(bool)
    T = res.length
    if gated:
        segments = intervention_segments(acted)
    else:
        segments = [(0, T)] if label_mask is None else intervention_segments(np.asarray(label_mask, dtype=bool).reshape(T) | acted)
    base = {"round": round_index, "rollout_seed": res.seed}

    def add(s: int, e: int, source: str, tags: dict[str, Any]) -> int:
        """Steps [s, e) with the expert's labels as one correction episode; returns its index."""
        return corr.add_episode(res.obs[s:e], ea[s:e], res.rewards[s:e], res.terminated[s:e], res.truncated[s:e], source=source,
                                interface=interface, seed=res.seed, success=None, tags={**base, **tags},
                                extra={"action.executed": res.actions[s:e], "expert_acted": acted[s:e]}).index

    indices = [add(s, e, "intervention" if gated else "policy", {"segment": k, "intervention_start": s, "intervention_end": e})
               for k, (s, e) in enumerate(segments)]
    relabelled = intervention_segments(pre_intervention_flags(segments, T, label_pre_steps)) if gated and label_pre_steps else []
    indices += [add(s, e, "policy", {"pre_label_start": s, "pre_label_end": e}) for s, e in relabelled]
    pre = pre_intervention_flags(segments, T, pre_steps) if gated else np.zeros(T, dtype=bool)
    dev = action_deviations(la, ea, discrete)
    stats = {**base, "corrections": indices, "labels": int(sum(e - s for s, e in segments + relabelled)),
             "intervention_segments": [[s, e] for s, e in segments] if gated else [],
             "pre_intervention_steps": np.flatnonzero(pre).tolist(), "disagree_steps": int((dev > tau).sum()),
             "steps": T, "expert_steps": int(acted.sum()), "return": res.total_return}
    if label_mask is not None and not gated:
        stats["query_segments"] = [[s, e] for s, e in segments]
    if relabelled:
        stats["pre_label_segments"] = [[s, e] for s, e in relabelled]
    roll.add_episode(res.obs, res.actions, res.rewards, res.terminated, res.truncated, source="policy", interface="scripted",
                     success=res.success, seed=res.seed, tags=stats,
                     extra={"action.expert": ea, "action.learner": la, "expert_acted": acted, "pre_intervention": pre})
    return stats


def concat_steps(parts: list[StepArrays]) -> StepArrays:
    """Concatenates step arrays of several datasets (episode indices shifted, metas appended)."""
    offsets = np.cumsum([0] + [len(p.metas) for p in parts])[:-1]
    names = set(parts[0].images)
    if any(set(p.images) != names for p in parts):
        raise IlkitError("the datasets to train on have different camera images: " + " vs ".join(str(sorted(p.images)) for p in parts))
    return StepArrays(obs=np.concatenate([p.obs for p in parts]), action=np.concatenate([p.action for p in parts]),
                      episode=np.concatenate([p.episode + o for p, o in zip(parts, offsets)]),
                      metas=[m for p in parts for m in p.metas],
                      images={n: np.concatenate([p.images[n] for p in parts]) for n in sorted(names)})
