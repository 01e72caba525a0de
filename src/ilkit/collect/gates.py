"""Gates: who is in control at each step of a human-gated (HG-DAgger) rollout.

The learner drives; at every step the gate sees the observation, the learner's proposed action and
the expert's action, and answers whether the expert is in control. A simulated supervisor
(``AutoGate``) and a person holding a button on a teleop device answer the same question, so the
rollout loop is the same code for both::

    gate.reset()
    for each step:  expert_in_control = gate.update(obs, learner_action, expert_action)
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from ilkit.errors import IlkitError

RiskPredicate = Callable[[np.ndarray], bool]


@runtime_checkable
class Gate(Protocol):
    """Decides, one step at a time, whether the expert takes (or keeps) control."""

    def reset(self) -> None: ...

    def update(self, obs: np.ndarray, learner_action: np.ndarray, expert_action: np.ndarray) -> bool: ...


def action_deviations(learner_actions: Any, expert_actions: Any, discrete: bool = False) -> np.ndarray:
    """(T,) ||a_learner - a_expert|| per step of (T, ...) action arrays; discrete: 1.0 where the choices differ."""
    a, b = np.asarray(learner_actions), np.asarray(expert_actions)
    a, b = a.reshape(len(a), int(np.prod(a.shape[1:]))), b.reshape(len(b), int(np.prod(b.shape[1:])))
    if discrete:
        return np.any(a != b, axis=1).astype(np.float64)
    return np.linalg.norm(a.astype(np.float64) - b.astype(np.float64), axis=1)


def action_deviation(learner_action: Any, expert_action: Any, discrete: bool = False) -> float:
    """||a_learner - a_expert|| (Euclidean) of one step; for discrete actions 1.0 when the choices differ, else 0.0."""
    return float(action_deviations(np.asarray(learner_action)[None], np.asarray(expert_action)[None], discrete)[0])


class AutoGate:
    """A simulated supervisor: takes over on a large deviation or a risky state, hands back once recovered.

    Take-over: ``||a_learner - a_expert|| > tau`` or ``risk(obs)``. Hand-back: after ``recover_steps``
    consecutive expert-controlled steps in which the state is safe (no risk) and the learner's proposal
    agrees with the expert (deviation <= ``tau``), so control returns only when the learner would act
    like the expert from here on.
    """

    def __init__(self, tau: float, risk: RiskPredicate | None = None, recover_steps: int = 5, discrete: bool = False) -> None:
        if tau < 0:
            raise IlkitError(f"gate tau must be >= 0, got {tau}")
        if recover_steps < 1:
            raise IlkitError(f"gate recover_steps must be >= 1, got {recover_steps}")
        self.tau, self.risk, self.recover_steps, self.discrete = float(tau), risk, int(recover_steps), discrete
        self.reset()

    def reset(self) -> None:
        self.active = False
        self.recovered = 0

    def update(self, obs: np.ndarray, learner_action: np.ndarray, expert_action: np.ndarray) -> bool:
        deviates = action_deviation(learner_action, expert_action, self.discrete) > self.tau
        risky = bool(self.risk(np.asarray(obs))) if self.risk is not None else False
        if not self.active:
            if deviates or risky:
                self.active, self.recovered = True, 0
            return self.active
        self.recovered = 0 if (deviates or risky) else self.recovered + 1
        if self.recovered >= self.recover_steps:
            self.active, self.recovered = False, 0
        return self.active


def make_gate(spec: str, *, tau: float, risk: RiskPredicate | None, recover_steps: int = 5, discrete: bool = False) -> AutoGate:
    """``auto`` -> AutoGate; ``human`` needs a teleop device, which does not exist yet (one-line error)."""
    if spec == "auto":
        return AutoGate(tau, risk, recover_steps, discrete)
    if spec == "human":
        raise IlkitError("--gate human needs a teleop device, and none is available yet (use --gate auto, or --gate none for DAgger)")
    raise IlkitError(f"--gate {spec!r}: use none, auto or human")
