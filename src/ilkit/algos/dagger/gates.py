"""Gates: who is in control at each step of a human-gated (HG-DAgger) rollout.

The learner drives; at every step the gate sees the observation, the learner's proposed action and
the expert's action, and answers whether the expert is in control. A simulated supervisor
(``AutoGate``) and a person holding a button on a teleop device answer the same question, so the
rollout loop is the same code for both (the person's gate is ``ilkit.collect.human.HumanGate``)::

    gate.reset()
    for each step:  expert_in_control = gate.update(obs, learner_action, expert_action)
"""

from __future__ import annotations

from collections import deque
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from ilkit.errors import IlkitError

RiskPredicate = Callable[[np.ndarray], bool]
Deviation = Callable[[np.ndarray, np.ndarray, np.ndarray], float]
"""(obs, learner_action, expert_action) -> how far the learner's proposal is from the expert's at obs."""
DEVIATIONS = ("action", "regret")


class NoveltyCheck(Protocol):
    """Whether a state is new to the learner (``novel``), and the states the expert labelled (``add``)."""

    def novel(self, obs: np.ndarray) -> bool: ...

    def add(self, obs: np.ndarray) -> None: ...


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


def expert_risk(expert: Any) -> RiskPredicate | None:
    """The expert's risky-state predicate ``expert.risk(obs) -> bool`` (``ilkit.envs.experts``), None where it
    offers none: what a supervisor knows about its task lives on its expert, not in tables keyed by env."""
    risk = getattr(expert, "risk", None)
    return risk if callable(risk) else None


def regret_deviation(expert: Any, discrete: bool = True) -> Deviation:
    """The expert's own measure of what the learner's proposal gives up at ``obs`` (0 when they agree).

    Discrete actions: ``scores[a_expert] - scores[a_learner]`` (>= 0), where ``expert.action_scores(obs)``
    gives its preference for each choice, its action being the argmax (Gymnasium's LunarLander heuristic
    has one). Continuous actions: ``cost(a_learner) - cost(a_expert)``, where ``expert.action_cost(obs,
    action)`` is the expert's one-step cost of executing ``action`` at ``obs`` (Meta-World reach: how far
    from the goal the move leaves the hand); negative when the learner's move scores better. Either way a
    differing proposal the expert barely minds scores near 0, so a gate on this deviation lets harmless
    disagreements pass and takes over on costly ones. Scores and costs must depend on the observation
    alone: one expert scores for every rollout env's gate."""
    name = getattr(expert, "name", expert)
    if discrete:
        if not callable(getattr(expert, "action_scores", None)):
            raise IlkitError(f"--gate-deviation regret: expert {name!r} has no action_scores "
                             "(a discrete expert's preference per choice); use --gate-deviation action")

        def deviation(obs: np.ndarray, learner_action: np.ndarray, expert_action: np.ndarray) -> float:
            scores = np.asarray(expert.action_scores(obs), np.float64)
            return float(scores[int(np.asarray(expert_action).reshape(-1)[0])] - scores[int(np.asarray(learner_action).reshape(-1)[0])])

        return deviation
    cost = getattr(expert, "action_cost", None)
    if not callable(cost):
        raise IlkitError(f"--gate-deviation regret: expert {name!r} has no action_cost "
                         "(a continuous expert's one-step cost of an action; metaworld/reach-v3 has one); use --gate-deviation action")
    return lambda obs, learner_action, expert_action: float(cost(obs, learner_action) - cost(obs, expert_action))


class AutoGate:
    """A simulated supervisor: takes over on a large deviation or a risky state, hands back once recovered.

    Take-over: the learner deviates (below) or ``risk(obs)`` (the expert's own predicate, ``expert_risk``).
    Hand-back: after ``recover_steps`` consecutive expert-controlled steps in which the state is safe (no
    risk) and the learner does not deviate, so control returns only when the learner would act like the
    expert from here on.

    The learner deviates when its proposals' mean deviation from the expert's actions over the last
    ``window`` steps exceeds ``tau`` (steps before the episode's first count as agreeing). With
    ``window`` 1 that is one step's ``||a_learner - a_expert|| > tau``. A longer window is a supervisor
    who reacts to sustained disagreement rather than to one step: with discrete actions, where a step's
    deviation is 0 or 1, ``window`` 5 and ``tau`` 0.5 take over when 3 of the last 5 choices differ.
    ``deviation`` replaces the step's measure (default ``action_deviation``), e.g. ``regret_deviation``.

    With ``novelty``, as ThriftyDAgger does, a state new to the learner (``novelty.novel(obs)``) takes
    over instead of a deviation, and the deviation decides only the hand-back; every state the expert
    controls is passed to ``novelty.add``, as it becomes a label the learner will have seen.
    """

    def __init__(self, tau: float, risk: RiskPredicate | None = None, recover_steps: int = 5, discrete: bool = False,
                 window: int = 1, deviation: Deviation | None = None, novelty: NoveltyCheck | None = None) -> None:
        if tau < 0:
            raise IlkitError(f"gate tau must be >= 0, got {tau}")
        if recover_steps < 1:
            raise IlkitError(f"gate recover_steps must be >= 1, got {recover_steps}")
        if window < 1:
            raise IlkitError(f"gate window must be >= 1, got {window}")
        self.tau, self.risk, self.recover_steps, self.discrete, self.window = float(tau), risk, int(recover_steps), discrete, int(window)
        self.deviation = deviation or (lambda obs, la, ea: action_deviation(la, ea, discrete))
        self.novelty = novelty
        self.reset()

    def reset(self) -> None:
        self.active = False
        self.recovered = 0
        self.recent: deque[float] = deque(maxlen=self.window)

    def update(self, obs: np.ndarray, learner_action: np.ndarray, expert_action: np.ndarray) -> bool:
        obs = np.asarray(obs)
        self.recent.append(self.deviation(obs, learner_action, expert_action))
        deviates = sum(self.recent) / self.window > self.tau
        risky = bool(self.risk(obs)) if self.risk is not None else False
        if not self.active:
            takes_over = self.novelty.novel(obs) if self.novelty is not None else deviates
            if takes_over or risky:
                self.active, self.recovered = True, 0
        else:
            self.recovered = 0 if (deviates or risky) else self.recovered + 1
            if self.recovered >= self.recover_steps:
                self.active, self.recovered = False, 0
        if self.active and self.novelty is not None:
            self.novelty.add(obs)
        return self.active


def make_gate(spec: str, *, tau: float, risk: RiskPredicate | None, recover_steps: int = 5, discrete: bool = False,
              window: int = 1, deviation: Deviation | None = None, novelty: NoveltyCheck | None = None,
              supervisor: Any = None) -> Gate:
    """``auto`` -> AutoGate (the settings above); ``human`` -> ``HumanGate(supervisor)``, the person at
    ``supervisor`` (an ``ilkit.collect.human.HumanSupervisor``; None is a one-line error). Others: an error."""
    if spec == "auto":
        return AutoGate(tau, risk, recover_steps, discrete, window, deviation, novelty)
    if spec == "human":
        if supervisor is None:
            raise IlkitError("--gate human: a human gate reads a person's device, so it needs a HumanSupervisor (ilkit.collect.human)")
        from ilkit.collect.human import HumanGate

        return HumanGate(supervisor)
    raise IlkitError(f"--gate {spec!r}: use none, auto or human")
