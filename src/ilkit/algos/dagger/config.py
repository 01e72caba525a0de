"""DAgger's settings: the flat, typed config saved as RUNDIR/dagger.json, and the checks of its options
that ``ilkit dagger`` and ``ilkit bench dagger`` share."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from typing import Any, Callable

from ilkit.algos.dagger.queries import check_query
from ilkit.algos.dagger.gates import DEVIATIONS
from ilkit.data.samplers import make_sampler
from ilkit.errors import IlkitError

RETRAIN_MODES = ("scratch", "finetune")
RISK_MODES = ("env", "none")
TRAIN_SEED_STRIDE = 1000
"""Training-seed offset between the policies of one round (``train_seeds`` > 1); rounds differ by 1."""


def check_retrain(retrain: str, finetune_steps: int | None) -> None:
    """One-line errors for ``--retrain`` and ``--finetune-steps`` (shared by ilkit dagger and bench dagger)."""
    if retrain not in RETRAIN_MODES:
        raise IlkitError(f"--retrain {retrain!r}: use {' or '.join(RETRAIN_MODES)}")
    if finetune_steps is not None and (retrain != "finetune" or finetune_steps < 1):
        raise IlkitError(f"--finetune-steps {finetune_steps}: needs --retrain finetune and a count >= 1")


def check_risk(risk: str) -> None:
    """One-line error for ``--risk`` (shared by ilkit dagger and bench dagger)."""
    if risk not in RISK_MODES:
        raise IlkitError(f"--risk {risk!r}: use {' or '.join(RISK_MODES)}")


def check_sampler(spec: str) -> None:
    """One-line error for a ``--sampler`` spec, before any work (shared by ilkit dagger and bench dagger)."""
    make_sampler(spec, ["expert", "policy"])


def beta_schedule(spec: str) -> Callable[[int], float]:
    """beta_i for round i >= 1: ``constant:B``, ``linear:R0`` (1 - i/R0, floored at 0), ``exponential:p`` (p^i)."""
    name, _, arg = spec.partition(":")
    try:
        v = float(arg)
    except ValueError:
        raise IlkitError(f"--beta {spec!r}: use constant:B, linear:R0 or exponential:p") from None
    if name == "constant" and 0.0 <= v <= 1.0:
        return lambda i: v
    if name == "linear" and v > 0:
        return lambda i: max(0.0, 1.0 - i / v)
    if name == "exponential" and 0.0 <= v <= 1.0:
        return lambda i: v ** i
    raise IlkitError(f"--beta {spec!r}: constant:B and exponential:p need 0 <= B, p <= 1; linear:R0 needs R0 > 0")


@dataclass
class DaggerConfig:
    """Everything a DAgger run needs; saved as RUNDIR/dagger.json."""

    env: str
    policy: str = "mse"
    """Head name (see ilkit.policies.HEADS)."""
    expert: str = "scripted"
    rounds: int = 5
    """DAgger rounds after round 0 (round 0 trains on the demonstrations)."""
    demos: int = 20
    """Initial expert episodes to collect (ignored with ``data``)."""
    data: str | None = None
    """An existing demonstrations dataset to start from instead of collecting."""
    init_run: str | None = None
    """A trained run to use as the round-0 policy (its demos come from ``data`` or its training dataset)."""
    episodes_per_round: int = 10
    beta: str = "constant:0.0"
    query: str = "all"
    """Which visited states of a DAgger rollout the expert labels (``ilkit.algos.dagger.queries``): ``all``;
    ``ensemble:Q``, only those where the previous round's ``train_seeds`` policies (deterministic) disagree by
    more than Q (EnsembleDAgger-style queries; discrete actions: the fraction of them whose choice differs from
    their vote); or ``novelty:R``, only those farther than R from every state the driving policy was trained on
    or the round asked before (in that policy's normalized observation). Only queried states, and with a beta
    mixture the steps where the expert acted, count as labels and are trained on; the expert still watches
    every step for the logs."""
    retrain: str = "scratch"
    """scratch: a fresh policy per round; finetune: continue from the previous round's weights (its observation
    normalizer refit to all the data so far, the first layer rescaled to match; actions keep round 0's scaling)."""
    finetune_steps: int | None = None
    """Training steps of each fine-tuned round (None: ``steps``); round 0 always trains ``steps``."""
    sampler: str = "uniform"
    gate: str = "none"
    """none: DAgger (beta mixture); auto: simulated supervisor; human: a teleop device."""
    execute: str | None = None
    """Executor spec for learner rollouts and evaluation (default: the policy's)."""
    tau: float = 0.3
    """Action deviation counted as disagreement, and the auto gate's take-over threshold."""
    recover_steps: int = 5
    """Auto gate: safe, agreeing steps before handing control back."""
    gate_window: int = 1
    """Auto gate: steps over which the learner's deviation is averaged before it is compared with ``tau``
    (1: every step on its own; see ``ilkit.algos.dagger.gates.AutoGate``)."""
    gate_deviation: str = "action"
    """Auto gate: how a step's learner proposal is compared with the expert's. ``action``: ``||a_learner -
    a_expert||`` (discrete: 1 when the choices differ); ``regret``: what the learner's proposal gives up by
    the expert's own measure (discrete experts with ``action_scores``, e.g. lunarlander's heuristic: the
    score gap; continuous ones with ``action_cost``, e.g. metaworld/reach-v3's: the cost gap), so ``tau``
    is in the expert's units. The per-round ``disagreement`` is ``action``'s either way."""
    gate_novelty: float | None = None
    """Auto gate: take over where the state is new to the learner, farther than R from every state the driving
    policy was trained on and every state the expert controlled earlier in the round (as ``--query
    novelty:R`` measures it), instead of where it deviates by more than ``tau``, which then decides only
    the hand-back (ThriftyDAgger's novelty gate). None: take over on deviation. The round's rollouts share
    one cover, step by step as they run side by side; a run resumed mid-round starts its cover from the
    committed rollouts' labels, so its remaining rollouts may take over where an unbroken run's would not."""
    risk: str = "env"
    """Auto gate: ``env`` also takes over when the env's risk predicate fires (fork, metaworld/reach-v3), ``none`` only on
    action deviation."""
    pre_steps: int = 5
    """Learner steps before an intervention tagged ``pre_intervention``."""
    label_pre_steps: int = 0
    """Gated runs: the expert also labels the last N learner steps before each take-over (at most back to
    the previous one's end), which are added as corrections of source ``policy`` and count as labels, as
    plain DAgger's are; 0: only the expert-driven segments, as HG-DAgger does."""
    rollout_steps: int | None = None
    """Cap on the steps of each learner rollout (None: the env's own limit); evaluation is never capped.
    A rollout that has not ended by then is truncated, so a stalled learner costs at most this many labels."""
    train_seeds: int = 1
    """Policies trained per round on the same data, from seeds seed + round + 1000 j (j = 0..N-1); the round's
    success_rate, mean_return and disagreement are their means (a figure less at the mercy of one seed).
    Policy j = 0 drives the next round's rollouts and is the round's policy; the others are saved in
    round_NNN/train_seed_J/. A fine-tuned policy j starts from round N-1's policy 0."""
    steps: int = 2000
    batch_size: int = 256
    lr: float = 1e-3
    hidden: int = 256
    depth: int = 3
    chunk: int = 1
    n_obs: int = 1
    obs_dims: list[int] | None = None
    """Observation indices the policy reads (``ilkit train --obs-dims``); None reads all."""
    eval_episodes: int = 50
    eval_seed: int = 1000
    seed: int = 0
    num_envs: int = 16
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        beta_schedule(self.beta)
        check_sampler(self.sampler)
        check_retrain(self.retrain, self.finetune_steps)
        if self.gate not in ("none", "auto", "human"):
            raise IlkitError(f"--gate {self.gate!r}: use none, auto or human")
        check_risk(self.risk)
        check_query(self.query, self.train_seeds, self.gate)
        if self.rounds < 0 or self.episodes_per_round < 1 or self.eval_episodes < 1:
            raise IlkitError("--rounds must be >= 0, --episodes-per-round and --eval-episodes >= 1")
        if self.train_seeds < 1:
            raise IlkitError(f"--train-seeds must be >= 1, got {self.train_seeds}")
        if self.gate_deviation not in DEVIATIONS:
            raise IlkitError(f"--gate-deviation {self.gate_deviation!r}: use {' or '.join(DEVIATIONS)}")
        if self.gate_window < 1:
            raise IlkitError(f"--gate-window must be >= 1, got {self.gate_window}")
        if self.gate_novelty is not None and (self.gate != "auto" or not math.isfinite(self.gate_novelty) or self.gate_novelty < 0):
            raise IlkitError(f"--gate-novelty {self.gate_novelty}: needs --gate auto and a radius >= 0")
        if self.rollout_steps is not None and self.rollout_steps < 1:
            raise IlkitError(f"--rollout-steps must be >= 1, got {self.rollout_steps}")
        if self.data is None and self.init_run is None and self.demos < 1:
            raise IlkitError("--demos must be >= 1 (or give --data DIR)")

    @classmethod
    def from_json(cls, text: str, where: str = "dagger.json") -> "DaggerConfig":
        """A config saved by ``DaggerRun.run`` (``asdict`` as JSON); a one-line error naming the field otherwise."""
        try:
            saved = json.loads(text)
        except json.JSONDecodeError as e:
            raise IlkitError(f"{where} is not valid JSON ({e})") from None
        if not isinstance(saved, dict):
            raise IlkitError(f"{where} must hold a JSON object, got {type(saved).__name__}")
        unknown = sorted(set(saved) - {f.name for f in fields(cls)})
        if unknown:
            raise IlkitError(f"{where} has unknown fields {', '.join(unknown)}")
        for f in fields(cls):
            if f.name in saved and not _json_fits(saved[f.name], str(f.type)):
                raise IlkitError(f"{where} field {f.name} = {saved[f.name]!r} is not of type {f.type}")
        try:
            return cls(**saved)
        except (TypeError, ValueError) as e:
            raise IlkitError(f"{where} is malformed ({e})") from None


_JSON_TYPES: dict[str, tuple[type, ...]] = {"int": (int,), "float": (int, float), "str": (str,), "bool": (bool,),
                                           "dict[str, Any]": (dict,), "list[int]": (list,)}


def _json_fits(value: Any, annotation: str) -> bool:
    """Whether a dagger.json value fits a DaggerConfig field's annotation (``int``, ``str | None``, ...)."""
    base, _, rest = annotation.partition(" | ")
    if rest == "None" and value is None:
        return True
    kinds = _JSON_TYPES.get(base, (object,))
    if bool not in kinds and isinstance(value, bool):
        return False
    return isinstance(value, kinds) and (base != "list[int]" or all(isinstance(v, int) and not isinstance(v, bool) for v in value))
