"""``ilkit diagnose``: how multimodal a dataset's actions are given the state, from the data alone.

The estimate asks a model that can represent several modes whether it needs them, and whether a
model that cannot would average them. Two small models are fitted to the dataset by maximum likelihood
with the same budget: a mixture density network (``mdn``: ``components`` Gaussians over chunks of
``chunk`` actions) and a point estimate (``mse``, what an averaging head learns). Both are read at a
seeded sample of the dataset's states (``queries``). At each state the mixture's components are merged
into modes: two components are one mode when their mean chunks are closer than ``min_gap``
(standardized action units, per step) or than ``separation`` in Ashman's D given their scales; a mode
counts when its weight is at least ``min_weight``. A state is **multimodal** when it has two counted
modes whose chunks differ on at least ``persistence`` of their steps (two ways of acting that stay
apart, like the Fork's left and right, not one discontinuity seen at two moments) *and* the point
estimate's chunk is at least ``min_gap`` from every mode on that share of steps: it averages them into
an action no demonstrator took. Where the point estimate follows one mode, the state explains the
choice (a goal on one side) and the data needs no expressive head there. The effective number of modes
at a state is ``exp(H(w))`` of its counted modes' weights (1 when it is not multimodal).

Discrete actions: a ``categorical`` head is fitted instead; a state's modes are the choices with
probability at least ``min_weight``. A categorical head represents any mix of choices, so the advice
for discrete actions does not change with the estimate.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ilkit.data.schema import is_image
from ilkit.errors import IlkitError

EXPRESSIVE = "flow, diffusion, mdn or ar"


@dataclass
class DiagnoseConfig:
    """Settings of the estimate (``ilkit diagnose --set key=value``)."""

    chunk: int = 8
    """Actions per modelled chunk (the persistence test looks along it)."""
    components: int = 5
    """Mixture components of the fitted model."""
    steps: int = 3000
    """Training steps of the fitted model."""
    batch_size: int = 256
    hidden: int = 128
    depth: int = 2
    queries: int = 2000
    """States read (a seeded sample where the dataset holds more)."""
    min_weight: float = 0.2
    """Smallest weight of a counted mode."""
    min_gap: float = 0.5
    """Smallest distance between two modes' actions at a step, in standardized action units."""
    separation: float = 2.0
    """Ashman's D above which two components are apart (D > 2: a clean separation)."""
    persistence: float = 0.5
    """Share of a chunk's steps on which two modes must be apart."""
    flag_fraction: float = 0.04
    """Multimodal fraction from which the advice is an expressive head."""
    seed: int = 0

    def __post_init__(self) -> None:
        if min(self.chunk, self.components, self.steps, self.batch_size, self.hidden, self.depth, self.queries) < 1:
            raise IlkitError("diagnose: chunk, components, steps, batch_size, hidden, depth and queries must be >= 1")
        if not 0 < self.min_weight < 0.5 or self.separation <= 0 or self.min_gap < 0:
            raise IlkitError(f"diagnose: min_weight must be in (0, 0.5), separation > 0, min_gap >= 0; got "
                             f"{self.min_weight}, {self.separation}, {self.min_gap}")
        if not 0 < self.persistence <= 1 or not 0 < self.flag_fraction < 1:
            raise IlkitError(f"diagnose: persistence must be in (0, 1], flag_fraction in (0, 1); got {self.persistence}, {self.flag_fraction}")


@dataclass
class Diagnosis:
    """What ``ilkit diagnose --json`` prints."""

    multimodal_fraction: float
    """Share of the read states that are multimodal."""
    modes_quantiles: dict[str, float]
    """Quantiles (q50, q90, q99) of the effective number of modes over the read states."""
    recommendation: str
    states: int
    """States read."""
    episodes: int
    discrete: bool
    top: list[dict[str, Any]] = field(default_factory=list)
    """The most multimodal states, most first: ``episode`` (its index), ``step``, ``modes``, ``weights``."""


def merge_modes(w: np.ndarray, mean: np.ndarray, scale: np.ndarray, cfg: DiagnoseConfig) -> tuple[np.ndarray, np.ndarray]:
    """One state's components -> its modes: weights (M,) and mean chunks (M, k, Da), heaviest first.

    ``w`` (K,), ``mean``/``scale`` (K, k, Da) in standardized units. A component joins the first mode
    whose leading component is near it at every step (closer than ``min_gap``, or Ashman's D under
    ``separation``)."""
    leads: list[int] = []
    weights: list[float] = []
    for j in np.argsort(-w):
        for m, lead in enumerate(leads):
            d = np.linalg.norm(mean[j] - mean[lead], axis=-1)  # (k,)
            spread = np.sqrt((scale[j] ** 2).mean(-1) + (scale[lead] ** 2).mean(-1))
            if np.all((d < cfg.min_gap) | (np.sqrt(2) * d / np.maximum(spread, 1e-12) < cfg.separation)):
                weights[m] += float(w[j])
                break
        else:
            leads.append(int(j))
            weights.append(float(w[j]))
    return np.array(weights), mean[leads]


def state_modes(w: np.ndarray, mean: np.ndarray, scale: np.ndarray, cfg: DiagnoseConfig,
                point: np.ndarray | None = None) -> tuple[float, list[float]]:
    """(effective modes, counted weights) at one state; 1 and one weight when it is not multimodal.
    ``point`` (k, Da): the point estimate's chunk there, which must lie away from every counted mode."""
    weights, means = merge_modes(w, mean, scale, cfg)
    keep = np.flatnonzero(weights >= cfg.min_weight)
    apart = False
    for i in range(len(keep)):
        for j in range(i + 1, len(keep)):
            d = np.linalg.norm(means[keep[i]] - means[keep[j]], axis=-1)  # (k,)
            apart |= bool(np.mean(d >= cfg.min_gap) >= cfg.persistence)
    if apart and point is not None:
        off = [np.mean(np.linalg.norm(point - means[m], axis=-1) >= cfg.min_gap) >= cfg.persistence for m in keep]
        apart = all(off)
    if not apart:
        return 1.0, [float(weights.max())]
    p = weights[keep] / weights[keep].sum()
    return float(np.exp(-(p * np.log(p)).sum())), [round(float(x), 3) for x in weights[keep]]


def diagnose_dataset(dataset: Any, cfg: DiagnoseConfig | None = None, log=None, plot: str | None = None) -> Diagnosis:
    """The estimate for an ``ilkit.data.Dataset`` (its state observations; camera images are not read);
    ``plot``: also save the action clouds of the most multimodal states there (``save_action_clouds``)."""
    import torch

    from ilkit.algos.bc import TrainConfig, fit_policy
    from ilkit.data.dataset import StepArrays
    from ilkit.policies.config import PolicySpec

    cfg = cfg or DiagnoseConfig()
    info = dataset.info
    eps = [dataset.load_episode(i, images=False) for i in range(len(dataset.episodes))]
    if len(eps) < 2:
        raise IlkitError(f"diagnose {dataset.root}: needs at least 2 episodes, got {len(eps)}")
    steps = StepArrays(obs=np.concatenate([e.obs for e in eps]), action=np.concatenate([e.action for e in eps]),
                       episode=np.concatenate([np.full(len(e.obs), i) for i, e in enumerate(eps)]),
                       metas=[e.meta for e in eps])
    schema = replace(info, features={k: f for k, f in info.features.items() if not is_image(k)})
    discrete = info.action.choices is not None
    spec = PolicySpec(head="categorical" if discrete else "mdn", chunk=1 if discrete else cfg.chunk, hidden=cfg.hidden,
                      depth=cfg.depth, head_kwargs={} if discrete else {"components": cfg.components})
    if log:
        log(f"diagnose: fitting {spec.head}{'' if discrete else ' and mse'} ({cfg.steps} steps) to {len(eps)} episodes, "
            f"{len(steps.obs)} steps ...")
    tcfg = TrainConfig(steps=cfg.steps, batch_size=cfg.batch_size, seed=cfg.seed, progress=False)
    policy, _ = fit_policy(steps, schema, spec, tcfg)
    point_model = None if discrete else fit_policy(steps, schema, replace(spec, head="mse", head_kwargs={}), tcfg)[0]
    rng = np.random.default_rng(cfg.seed)
    rows = np.sort(rng.choice(len(steps.obs), min(cfg.queries, len(steps.obs)), replace=False))
    obs = torch.from_numpy(np.repeat(steps.obs[rows][:, None], policy.config.n_obs, axis=1))
    policy.eval()
    with torch.no_grad():
        out = policy.head(policy.encode(obs))
        if point_model is not None:  # the point chunk in the mixture's standardized units
            point_model.eval()
            point = policy.normalizer.normalize("action", point_model.predict_action_chunk(obs)).numpy()
    modes, weights = np.ones(len(rows)), []
    if discrete:
        probs = out.softmax(-1).reshape(len(rows), -1, out.shape[-1])[:, 0].numpy()  # (Q, choices), first step
        for i, p in enumerate(probs):
            kept = p[p >= cfg.min_weight]
            weights.append([round(float(x), 3) for x in np.sort(kept)[::-1]])
            if len(kept) >= 2:
                q = kept / kept.sum()
                modes[i] = float(np.exp(-(q * np.log(q)).sum()))
    else:
        logits, mean, scale = (t.numpy() for t in out)
        w = np.exp(logits - logits.max(1, keepdims=True))
        w /= w.sum(1, keepdims=True)
        for i in range(len(rows)):
            modes[i], wi = state_modes(w[i], mean[i], scale[i], cfg, point[i])
            weights.append(wi)
    frac = float((modes > 1.0).mean())
    starts = steps.starts
    top = [{"episode": steps.metas[steps.episode[rows[i]]].index, "step": int(rows[i] - starts[steps.episode[rows[i]]]),
            "modes": round(float(modes[i]), 3), "weights": weights[i]} for i in np.argsort(-modes, kind="stable")[:10] if modes[i] > 1]
    quant = {f"q{int(100 * q)}": round(float(np.quantile(modes, q)), 3) for q in (0.5, 0.9, 0.99)}
    if plot:
        picks = [int(rows[i]) for i in np.argsort(-modes, kind="stable")[:4]]
        save_action_clouds(policy, steps, picks, plot)
    return Diagnosis(frac, quant, recommend(frac, quant, discrete, cfg), len(rows), len(eps), discrete, top)


def save_action_clouds(policy: Any, steps: Any, picks: list[int], path: str, draws: int = 300) -> str:
    """One panel per picked step: the fitted model's first actions drawn at that state (dots) and the dataset's
    actions at its 24 nearest states of other episodes (crosses); action dims 0 and 1 (a histogram for one dim)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch

    z = (steps.obs - steps.obs.mean(0)) / np.where(steps.obs.std(0) > 1e-8, steps.obs.std(0), 1.0)
    fig, axes = plt.subplots(1, len(picks), figsize=(3.2 * len(picks), 3.0), squeeze=False)
    for ax, row in zip(axes[0], picks):
        d = ((z - z[row]) ** 2).sum(1)
        d[steps.episode == steps.episode[row]] = np.inf
        near = np.argsort(d)[:24]
        obs = torch.from_numpy(np.repeat(steps.obs[row][None, None], policy.config.n_obs, axis=1))
        drawn = policy.sample(obs, draws, generator=torch.Generator().manual_seed(0))[0, :, 0].numpy().reshape(draws, -1)
        demo = np.asarray(steps.action[near], np.float64).reshape(len(near), -1)
        if drawn.shape[1] == 1:
            ax.hist(drawn[:, 0], bins=30, alpha=0.6, label="model draws", density=True)
            ax.hist(demo[:, 0], bins=30, alpha=0.6, label="nearby demos", density=True)
        else:
            ax.scatter(drawn[:, 0], drawn[:, 1], s=4, alpha=0.4, label="model draws")
            ax.scatter(demo[:, 0], demo[:, 1], marker="x", s=20, color="k", label="nearby demos")
        ep = steps.metas[steps.episode[row]].index
        ax.set_title(f"episode {ep}, step {row - steps.starts[steps.episode[row]]}", fontsize=9)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def recommend(frac: float, quant: dict[str, float], discrete: bool, cfg: DiagnoseConfig) -> str:
    """The advice in plain words, with its evidence."""
    share = f"about {100 * frac:.0f}% of states" if frac >= 0.005 else "almost no state"
    if discrete:
        return (f"{share} show two or more likely action choices; a categorical head represents any mix of "
                "choices, so use categorical (or ar)")
    if frac >= cfg.flag_fraction:
        return (f"{share} show two or more action modes that stay apart (90th percentile {quant['q90']:.1f} modes): "
                f"mse/gaussian will average them; use {EXPRESSIVE}")
    return (f"{share} show two or more action modes that stay apart: one mode per state, so mse or gaussian "
            "fits this data (an expressive head costs more and gains little here)")
