"""The auto gate on hand-made trajectories; the human gate's supervisor; the risk predicate fork's expert offers."""

import numpy as np
import pytest

from ilkit.algos.dagger.gates import AutoGate, Gate, action_deviation, expert_risk, make_gate, regret_deviation
from ilkit.envs import env_spec, make_env, make_expert
from ilkit.envs.experts import ForkExpert
from ilkit.errors import IlkitError


def run_gate(gate, learner, expert, risky=None):
    risky = risky or [False] * len(learner)
    gate.risk = (lambda obs: bool(obs[0])) if any(risky) else None
    return [gate.update(np.array([float(r)]), np.array([a]), np.array([b])) for a, b, r in zip(learner, expert, risky)]


def test_takes_over_on_deviation_and_hands_back_after_recovery():
    g = AutoGate(tau=0.3, recover_steps=3)
    assert isinstance(g, Gate)
    #          agree agree  dev   dev  agree agree agree agree
    learner = [0.0, 0.1, 1.0, 0.9, 0.0, 0.0, 0.0, 0.0]
    expert = [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0]
    assert run_gate(g, learner, expert) == [False, False, True, True, True, True, False, False]


def test_a_new_deviation_while_recovering_restarts_the_count():
    g = AutoGate(tau=0.3, recover_steps=2)
    learner = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    assert run_gate(g, learner, [0.0] * 6) == [True, True, True, True, False, False]


def test_risk_predicate_takes_over_even_when_actions_agree():
    g = AutoGate(tau=0.3, recover_steps=1)
    out = run_gate(g, [0.0] * 5, [0.0] * 5, risky=[False, True, True, False, False])
    assert out == [False, True, True, False, False]


def test_reset_returns_control_to_the_learner():
    g = AutoGate(tau=0.1)
    assert g.update(np.zeros(1), np.ones(1), np.zeros(1))
    g.reset()
    assert not g.update(np.zeros(1), np.zeros(1), np.zeros(1))


def test_discrete_deviation_counts_different_choices():
    assert action_deviation(np.array([2]), np.array([2]), discrete=True) == 0.0
    assert action_deviation(np.array([1]), np.array([3]), discrete=True) == 1.0


def test_a_window_takes_over_on_sustained_disagreement_only():
    g = AutoGate(tau=0.5, recover_steps=5, discrete=True, window=5)
    #          one-off differences      3 of the last 5 differ      agreeing from here on
    learner = [1, 0, 0, 1, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    out = [g.update(np.zeros(1), np.array([a]), np.array([0])) for a in learner]
    # step 6 is the third difference in five; the window still counts 3 of 5 at step 7, then 2 of 5 at
    # step 8, so steps 8-12 are the five recovered ones and control returns after step 12
    assert out == [False] * 6 + [True] * 6 + [False] * 4
    g.reset()  # a new episode forgets the window
    assert [g.update(np.zeros(1), np.array([1]), np.array([0])) for _ in range(3)] == [False, False, True]
    assert AutoGate(tau=0.5, discrete=True).update(np.zeros(1), np.array([1]), np.array([0]))  # window 1: one step decides
    with pytest.raises(IlkitError, match="window"):
        AutoGate(tau=0.5, window=0)


class KnownPoints:
    """A novelty check on 1-D states: novel when farther than ``radius`` from every known point."""

    def __init__(self, known, radius):
        self.known, self.radius, self.asked = list(known), radius, []

    def novel(self, obs):
        self.asked.append(float(obs[0]))
        return min(abs(float(obs[0]) - k) for k in self.known) > self.radius

    def add(self, obs):
        self.known.append(float(obs[0]))


def test_a_novelty_gate_takes_over_at_new_states_and_learns_what_the_expert_showed():
    cover = KnownPoints([0.0], radius=0.5)
    g = AutoGate(tau=0.3, recover_steps=2, novelty=cover)
    states = [0.2, 0.4, 1.0, 1.2, 1.3, 1.4, 1.5, 2.5, 1.1]
    learner = [9.0, 9.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # far off the expert at known states: no take-over
    out = [g.update(np.array([x]), np.array([a]), np.zeros(1)) for x, a in zip(states, learner)]
    # 1.0 is new: the expert takes over there and drives 1.2 (recovered 1); at 1.3 (recovered 2) it hands
    # back; 1.4 and 1.5 are within 0.5 of 1.2, 2.5 is new, and 1.1 is the first recovered step after it
    assert out == [False, False, True, True, False, False, False, True, True]
    assert cover.known == [0.0, 1.0, 1.2, 2.5, 1.1]  # every state the expert controlled, and only those
    assert cover.asked == [0.2, 0.4, 1.0, 1.4, 1.5, 2.5]  # novelty is asked only while the learner drives
    g.reset()
    gate = AutoGate(tau=0.3, recover_steps=1, novelty=KnownPoints([0.0], 0.5), risk=lambda obs: obs[0] < 0)
    assert gate.update(np.array([-0.1]), np.zeros(1), np.zeros(1))  # the risk predicate still takes over
    gate = AutoGate(tau=0.3, recover_steps=2, novelty=KnownPoints([0.0], 0.5))
    # a deviation does not take over, but it does hold control: the hand-back needs agreeing steps
    assert [gate.update(np.array([x]), np.array([a]), np.zeros(1)) for x, a in [(1.0, 1.0), (1.0, 1.0), (1.0, 0.0), (1.0, 0.0)]] \
        == [True, True, True, False]


class ScoredExpert:
    """Scores read from the observation: obs = the four choices' scores."""

    name = "scored"

    def action_scores(self, obs):
        return np.asarray(obs, np.float64)


def test_a_regret_gate_lets_choices_the_expert_barely_prefers_pass():
    dev = regret_deviation(ScoredExpert())
    scores = np.array([0.05, 0.06, 0.5, -0.06])  # the expert fires the main engine (2); noop is nearly as good as left
    assert dev(scores, np.array([2]), np.array([2])) == 0.0
    assert dev(scores, np.array([0]), np.array([2])) == pytest.approx(0.45)
    g = AutoGate(tau=0.05, recover_steps=2, discrete=True, deviation=dev)
    near = np.array([0.05, 0.07, 0.0, -0.07])  # expert: left (1); noop gives up 0.02
    far = np.array([0.05, 0.3, 0.0, -0.3])  # expert: left; noop gives up 0.25, right 0.6
    # differs harmlessly, then costly twice (take-over); agrees, then differs harmlessly: 2 recovered steps
    steps = [(near, 0), (far, 0), (far, 3), (far, 1), (near, 0), (near, 0)]
    assert [g.update(o, np.array([a]), np.array([1])) for o, a in steps] == [False, True, True, True, False, False]
    assert AutoGate(tau=0.05, discrete=True).update(near, np.array([0]), np.array([1]))  # the action gate takes over
    assert make_gate("auto", tau=0.05, risk=None, discrete=True, deviation=dev).deviation is dev
    with pytest.raises(IlkitError, match="has no action_scores"):
        regret_deviation(object())


class CostedExpert:
    """A continuous expert whose cost of an action is its distance from the point obs."""

    name = "costed"

    def action_cost(self, obs, action):
        return float(np.linalg.norm(np.asarray(action) - np.asarray(obs)))


def test_a_continuous_regret_gate_compares_the_experts_costs_of_the_two_actions():
    dev = regret_deviation(CostedExpert(), discrete=False)
    obs, expert = np.array([1.0, 0.0]), np.array([0.9, 0.0])  # the expert's action costs 0.1
    assert dev(obs, np.array([1.0, 0.0]), expert) == pytest.approx(-0.1), "better than the expert's: negative"
    assert dev(obs, np.array([0.5, 0.0]), expert) == pytest.approx(0.4)
    g = AutoGate(tau=0.2, recover_steps=1, deviation=dev)
    # a proposal 0.2 from the expert's at the same cost passes; one that costs 0.4 more takes over
    same_cost = np.array([1.1, 0.0])
    assert [g.update(obs, a, expert) for a in (same_cost, np.array([0.5, 0.0]), expert)] == [False, True, False]
    assert dev(obs, same_cost, expert) == pytest.approx(0.0)
    assert AutoGate(tau=0.05).update(obs, same_cost, expert), "the action gate takes over on the same proposal"
    with pytest.raises(IlkitError, match="has no action_cost"):
        regret_deviation(ScoredExpert(), discrete=False)


def test_a_human_gate_reads_a_supervisor_and_says_so_in_one_line_without_one():
    with pytest.raises(IlkitError, match="needs a HumanSupervisor") as e:
        make_gate("human", tau=0.3, risk=None)
    assert "\n" not in str(e.value)
    from ilkit.collect.human import HumanGate, HumanSupervisor

    sup = HumanSupervisor("fork", make_env("fork"), window=object())  # type: ignore[arg-type]
    gate = make_gate("human", tau=0.3, risk=None, supervisor=sup)
    assert isinstance(gate, HumanGate) and gate.supervisor is sup


def test_fork_risk_fires_near_obstacle_and_edge_only():
    fork_risk = ForkExpert.risk
    assert fork_risk(np.array([0.0, 0.0, 0.0, 1.0, 0.0, 5.0])) is False
    assert fork_risk(np.array([0.0, 4.5, 0.0, 1.0, 0.1, 0.5])) is True
    assert fork_risk(np.array([1.7, 3.0, 0.0, 1.0, -1.7, 2.0])) is True
    assert fork_risk(np.array([1.0, 5.0, 0.0, 1.0, -1.0, 0.0])) is False  # the expert's passing distance


@pytest.mark.parametrize("name", ["fork", "fork-discrete"])
def test_the_gate_asks_the_expert_for_its_risk_and_the_registry_reports_the_same(name):
    expert = make_expert(name, make_env(name))
    assert expert_risk(expert) is ForkExpert.risk is env_spec(name).risk
    assert expert_risk(make_expert("track", make_env("track"))) is None and env_spec("track").risk is None
    assert expert_risk(CostedExpert()) is None
    gate = make_gate("auto", tau=10.0, risk=expert_risk(expert), recover_steps=1)
    near, safe = np.array([0.0, 4.5, 0.0, 1.0, 0.1, 0.5]), np.array([0.0, 0.0, 0.0, 1.0, 0.0, 5.0])
    assert [gate.update(o, np.zeros(1), np.zeros(1)) for o in (near, safe)] == [True, False], "risky although the actions agree"


def test_batched_deviations_match_the_per_step_ones():
    from ilkit.algos.dagger.gates import action_deviations

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(6, 4)), rng.normal(size=(6, 4))
    np.testing.assert_allclose(action_deviations(a, b), [action_deviation(x, y) for x, y in zip(a, b)])
    da, db = np.array([0, 1, 2, 3]), np.array([0, 2, 2, 1])
    assert action_deviations(da, db, discrete=True).tolist() == [0.0, 1.0, 0.0, 1.0]
    assert action_deviations(np.zeros((0, 4)), np.zeros((0, 4))).shape == (0,)
