"""DAgger's settings as one nested config, saved as RUNDIR/dagger.json and read from ``--config FILE``.

    DaggerConfig                 env, rounds, per_round, beta, sampler, demos, ...
      policy: PolicySpec         head, chunk, n_obs, obs_dims, hidden, depth, execute, head_kwargs
      train:  TrainConfig        steps, batch_size, lr, ... (the seed is set per round from ``seed``)
      gate:   GateConfig | None  HG-DAgger's supervisor; None: plain DAgger (the beta mixture)
      query:  QueryConfig | None plain DAgger's query rule; None: label every visited state

Each part validates its own fields once, in ``__post_init__``; ``DaggerConfig`` checks only how the parts
fit together. ``LEGACY_KEYS`` maps the flat field names of older dagger.json files (and ``ilkit dagger``'s
old flags) onto the nested keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

from ilkit.algos.bc import TrainConfig
from ilkit.algos.dagger.gates import DEVIATIONS
from ilkit.algos.dagger.queries import QUERY_KINDS
from ilkit.collect.devices import DEVICES
from ilkit.collect.human import GATE_MODES
from ilkit.collect.web import DEFAULT_HOST, DEFAULT_PORT, UIS
from ilkit.data.samplers import make_sampler
from ilkit.errors import IlkitError
from ilkit.policies.config import PolicySpec

RETRAIN_MODES = ("scratch", "finetune")
RISK_MODES = ("env", "none")
GATE_KINDS = ("auto", "human")
DEFAULT_TAU = 0.3
TRAIN_SEED_STRIDE = 1000
"""Training-seed offset between the policies of one round (``train_seeds`` > 1); rounds differ by 1."""


def beta_schedule(spec: str) -> Callable[[int], float]:
    """beta_i for round i >= 1: ``constant:B``, ``linear:R0`` (1 - i/R0, floored at 0), ``exponential:p`` (p^i)."""
    name, _, arg = spec.partition(":")
    try:
        v = float(arg)
    except ValueError:
        raise IlkitError(f"beta {spec!r}: use constant:B, linear:R0 or exponential:p") from None
    if name == "constant" and 0.0 <= v <= 1.0:
        return lambda i: v
    if name == "linear" and v > 0:
        return lambda i: max(0.0, 1.0 - i / v)
    if name == "exponential" and 0.0 <= v <= 1.0:
        return lambda i: v ** i
    raise IlkitError(f"beta {spec!r}: constant:B and exponential:p need 0 <= B, p <= 1; linear:R0 needs R0 > 0")


@dataclass
class GateConfig:
    """HG-DAgger's gate: who drives each step of a learner rollout (``ilkit.algos.dagger.gates``)."""

    kind: str = "auto"
    """``auto``: a simulated supervisor (the expert watches and takes over); ``human``: a person's button."""
    tau: float = DEFAULT_TAU
    """Action deviation ``||a_learner - a_expert||`` (or regret, see ``deviation``) that makes the gate take
    over; it also decides the hand-back and what counts as disagreement in the logs."""
    recover_steps: int = 5
    """Safe, agreeing steps before the gate hands control back to the learner."""
    window: int = 1
    """Steps over which the learner's deviation is averaged before it is compared with ``tau``."""
    deviation: str = "action"
    """``action``: ``||a_learner - a_expert||`` (discrete: 1 where the choices differ); ``regret``: what the
    learner's proposal gives up by the expert's own measure (its ``action_scores`` or ``action_cost``)."""
    novelty: float | None = None
    """Take over where the state is farther than R from all the learner was trained on and all the expert
    drove earlier in the round (ThriftyDAgger's novelty gate), instead of on deviation; None: on deviation."""
    risk: str = "env"
    """``env``: also take over when the expert's ``risk(obs)`` predicate fires; ``none``: never on risk."""
    pre_steps: int = 5
    """Learner steps before each take-over tagged ``pre_intervention`` in the rollouts."""
    label_pre_steps: int = 0
    """The expert also labels the last N learner steps before each take-over (source ``policy``, counted
    as labels); 0: only the expert-driven segments, as HG-DAgger does."""
    mode: str = "hold"
    """A human gate's take-over control: ``hold``, the person drives while holding it; ``toggle``, one
    press takes over and the next hands back (``ilkit.collect.human``)."""
    ui: str = "window"
    """A human gate's screen: ``window`` (pygame) or ``web`` (a local web page, ``ilkit.collect.web``)."""
    host: str = DEFAULT_HOST
    """``ui`` web: the address served; any but a loopback one needs the token printed in the URL."""
    port: int = DEFAULT_PORT
    """``ui`` web: the port served (0: a free one)."""

    def __post_init__(self) -> None:
        if self.kind not in GATE_KINDS:
            raise IlkitError(f"gate.kind {self.kind!r}: use {' or '.join(GATE_KINDS)} (no gate: plain DAgger)")
        if not self.tau >= 0:
            raise IlkitError(f"gate.tau must be >= 0, got {self.tau}")
        if self.recover_steps < 1 or self.window < 1:
            raise IlkitError(f"gate.recover_steps and gate.window must be >= 1, got {self.recover_steps} and {self.window}")
        if self.deviation not in DEVIATIONS:
            raise IlkitError(f"gate.deviation {self.deviation!r}: use {' or '.join(DEVIATIONS)}")
        if self.novelty is not None and (not math.isfinite(self.novelty) or self.novelty < 0):
            raise IlkitError(f"gate.novelty {self.novelty}: needs a radius >= 0")
        if self.risk not in RISK_MODES:
            raise IlkitError(f"gate.risk {self.risk!r}: use {' or '.join(RISK_MODES)}")
        if self.pre_steps < 0 or self.label_pre_steps < 0:
            raise IlkitError(f"gate.pre_steps and gate.label_pre_steps must be >= 0, got {self.pre_steps} and {self.label_pre_steps}")
        if self.mode not in GATE_MODES:
            raise IlkitError(f"gate.mode {self.mode!r}: use {' or '.join(GATE_MODES)}")
        if self.kind != "human" and self.mode != "hold":
            raise IlkitError(f"gate.mode {self.mode}: only a person holds or toggles a take-over control (gate.kind human)")
        if self.ui not in UIS:
            raise IlkitError(f"gate.ui {self.ui!r}: use {' or '.join(UIS)}")
        if self.kind != "human" and (self.ui, self.host, self.port) != ("window", DEFAULT_HOST, DEFAULT_PORT):
            raise IlkitError("gate.ui, gate.host and gate.port set where a person watches: they need gate.kind human")
        if not (isinstance(self.port, int) and 0 <= self.port <= 65535):
            raise IlkitError(f"gate.port {self.port!r}: use 0 (a free port) to 65535")
        if self.kind == "human" and self.novelty is not None:
            raise IlkitError("gate.novelty decides when an auto gate takes over; with gate.kind human the person decides: drop it")
        if self.kind == "human" and self.label_pre_steps:
            raise IlkitError("gate.label_pre_steps: a person labels only the steps they drive; with gate.kind human leave it 0")


@dataclass
class QueryConfig:
    """Plain DAgger's query rule (``ilkit.algos.dagger.queries``): which visited states the expert labels."""

    kind: str = "novelty"
    """``disagreement``: where the previous round's ``train_seeds`` policies disagree by more than
    ``threshold``; ``novelty``: where the state is farther than ``threshold`` from all the driving policy
    was trained on or the round asked before."""
    threshold: float = 0.5
    """Q (disagreement) or R (novelty), >= 0."""

    def __post_init__(self) -> None:
        if self.kind == "ensemble":
            import logging

            logging.getLogger("ilkit").warning("query kind 'ensemble' is now 'disagreement' (the old name goes in the next release)")
            self.kind = "disagreement"
        if self.kind not in QUERY_KINDS:
            raise IlkitError(f"query.kind {self.kind!r}: use {' or '.join(QUERY_KINDS)} (no query: label every visited state)")
        if not (math.isfinite(self.threshold) and self.threshold >= 0):
            raise IlkitError(f"query.threshold must be >= 0, got {self.threshold}")

    @classmethod
    def parse(cls, spec: str | None) -> "QueryConfig | None":
        """``all`` or None -> None; ``novelty:R`` / ``disagreement:Q`` -> a QueryConfig; a one-line error otherwise."""
        if spec is None or spec == "all":
            return None
        kind, _, arg = spec.partition(":")
        try:
            return cls(kind, float(arg))
        except ValueError:
            raise IlkitError(f"query {spec!r}: use all, disagreement:Q or novelty:R") from None


def _dagger_train() -> TrainConfig:
    return TrainConfig(steps=2000, progress=False)


@dataclass
class DaggerConfig:
    """Everything a DAgger or HG-DAgger run needs; saved as RUNDIR/dagger.json."""

    env: str = "fork"
    """ENV name (``ilkit.envs.registry``)."""
    expert: str = "scripted"
    """Who labels."""
    rounds: int = 5
    """Rounds after round 0 (round 0 trains on the demonstrations)."""
    demos: int = 20
    """Initial expert episodes to collect (ignored with ``data`` or ``init_run``)."""
    data: str | None = None
    """An existing demonstrations dataset of ``env`` to start from instead of collecting."""
    init_run: str | None = None
    """A trained run to use as the round-0 policy (its demos come from ``data`` or its training dataset)."""
    per_round: int = 10
    """Learner rollouts per round."""
    beta: str = "constant:0"
    """Plain DAgger: per-step probability that the expert's action is executed in round i:
    ``constant:B``, ``linear:R0`` (1 - i/R0) or ``exponential:p`` (p^i)."""
    sampler: str = "uniform"
    """How batches mix demonstrations and corrections: ``uniform``, ``balanced:p``, ``iwr``, ``weights:...``."""
    retrain: str = "scratch"
    """``scratch``: a fresh policy per round; ``finetune``: continue from the previous round's weights."""
    finetune_steps: int | None = None
    """Training steps of each fine-tuned round (None: ``train.steps``); round 0 always trains ``train.steps``."""
    rollout_steps: int | None = None
    """Cap on the steps of each learner rollout (None: the env's limit); evaluation is never capped."""
    train_seeds: int = 1
    """Policies trained per round on the same data, from seeds seed + round + 1000 j; the round's figures
    are their means. Policy 0 drives the next round's rollouts; the others live in round_NNN/train_seed_J/."""
    eval_episodes: int = 50
    eval_seed: int = 1000
    seed: int = 0
    num_envs: int = 16
    """Envs stepped together in rollouts and evaluation (in this process); 1 with a human gate."""
    device: str = "keyboard"
    """A human gate's teleop device: ``keyboard``, ``mouse`` or ``gamepad`` (the corrections' interface)."""
    fps: float | None = None
    """Control steps a second of a human-gated rollout (None: the env's rate, at most 30)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Env options, as ``--env-kwargs`` (e.g. ``{"obs": "relative"}``)."""
    policy: PolicySpec = field(default_factory=PolicySpec)
    train: TrainConfig = field(default_factory=_dagger_train)
    gate: GateConfig | None = None
    """HG-DAgger's gate; None: plain DAgger."""
    query: QueryConfig | None = None
    """Plain DAgger's query rule; None: label every visited state."""

    def __post_init__(self) -> None:
        beta_schedule(self.beta)
        make_sampler(self.sampler, ["expert", "policy"])
        if self.retrain not in RETRAIN_MODES:
            raise IlkitError(f"retrain {self.retrain!r}: use {' or '.join(RETRAIN_MODES)}")
        if self.finetune_steps is not None and (self.retrain != "finetune" or self.finetune_steps < 1):
            raise IlkitError(f"finetune_steps {self.finetune_steps}: needs retrain finetune and a count >= 1")
        if self.rounds < 0 or self.per_round < 1 or self.eval_episodes < 1:
            raise IlkitError("rounds must be >= 0, per_round and eval_episodes >= 1")
        if self.train_seeds < 1 or self.num_envs < 1:
            raise IlkitError(f"train_seeds and num_envs must be >= 1, got {self.train_seeds} and {self.num_envs}")
        if self.rollout_steps is not None and self.rollout_steps < 1:
            raise IlkitError(f"rollout_steps must be >= 1, got {self.rollout_steps}")
        if self.data is None and self.init_run is None and self.demos < 1:
            raise IlkitError("demos must be >= 1 (or give data DIR)")
        if self.device not in DEVICES:
            raise IlkitError(f"device {self.device!r}: use {', '.join(DEVICES)}")
        human = self.gate is not None and self.gate.kind == "human"
        if self.fps is not None and not (human and math.isfinite(self.fps) and self.fps > 0):
            raise IlkitError(f"fps {self.fps}: paces a person's rollouts, so it needs gate.kind human and a rate > 0")
        if human and self.num_envs != 1:
            raise IlkitError(f"gate.kind human: one person watches one window, so num_envs must be 1, got {self.num_envs}")
        if self.query is not None and self.gate is not None:
            raise IlkitError("query needs plain DAgger (no gate): a gated run's labels are its interventions")
        if self.query is not None and self.query.kind == "disagreement" and self.train_seeds < 2:
            raise IlkitError("query disagreement needs train_seeds >= 2 (the policies that disagree)")

    @property
    def tau(self) -> float:
        """The action deviation the round logs count as disagreement: the gate's ``tau``, or 0.3 without a gate."""
        return self.gate.tau if self.gate is not None else DEFAULT_TAU


LEGACY_KEYS: dict[str, str] = {
    "policy": "policy.head", "chunk": "policy.chunk", "n_obs": "policy.n_obs", "obs_dims": "policy.obs_dims",
    "hidden": "policy.hidden", "depth": "policy.depth", "execute": "policy.execute",
    "steps": "train.steps", "batch_size": "train.batch_size", "lr": "train.lr",
    "episodes_per_round": "per_round", "gate": "gate.kind", "tau": "gate.tau", "recover_steps": "gate.recover_steps",
    "gate_window": "gate.window", "gate_deviation": "gate.deviation", "gate_novelty": "gate.novelty", "risk": "gate.risk",
    "pre_steps": "gate.pre_steps", "label_pre_steps": "gate.label_pre_steps", "query": "query",
}
"""Flat DaggerConfig field (an older dagger.json, and ``ilkit dagger``'s old flag) -> its nested key."""

GATE_ONLY = ("tau", "recover_steps", "gate_window", "gate_deviation", "gate_novelty", "risk", "pre_steps", "label_pre_steps")


def from_legacy(flat: dict[str, Any], strict: bool = False) -> dict[str, Any]:
    """A flat dagger.json (older ilkit) as the nested mapping ``DaggerConfig`` reads; nested ones pass through.
    An older file holds every gate field even without a gate, so they are dropped then; ``strict`` (old
    flags given by a person) makes a gate field without ``gate`` a one-line error instead."""
    parts = ("policy", "gate", "query")  # names both layouts use: flat ones hold strings, nested ones mappings
    if not any(k in flat for k in LEGACY_KEYS if k not in parts) and not any(isinstance(flat.get(k), str) for k in parts):
        return flat
    from ilkit.config import set_path

    out: dict[str, Any] = {}
    gated = flat.get("gate", "none") != "none"
    stray = [k for k in GATE_ONLY if k in flat] if strict and not gated else []
    if stray:
        raise IlkitError(f"{stray[0]} is a gate setting: it needs gate auto or human (HG-DAgger)")
    for k, v in flat.items():
        if k == "gate":
            if gated:
                set_path(out, "gate.kind", v)
        elif k == "query":
            q = QueryConfig.parse(v) if isinstance(v, str) else v
            out["query"] = None if q is None else {"kind": q.kind, "threshold": q.threshold}
        elif k in GATE_ONLY:
            if gated:
                set_path(out, LEGACY_KEYS[k], v)
        elif k == "execute" and v is None:
            continue
        elif k in LEGACY_KEYS:
            set_path(out, LEGACY_KEYS[k], v)
        else:
            out[k] = v
    return out
