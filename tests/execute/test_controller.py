"""The controller: observation history, one executor per env, and the only road from chunks to actions."""

import re
from pathlib import Path

import numpy as np
import pytest
import torch

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_policy
from ilkit.execute import Controller
from ilkit.rollout.runner import run_episodes
from ilkit.envs.registry import make_env
from ilkit.policies.config import PolicyConfig


class Recorder:
    """A fake chunk policy: records the histories it is asked about; chunk j of query q is 10q + j."""

    def __init__(self, chunk: int = 3, n_obs: int = 3, execute: str = "open-loop") -> None:
        self.config = PolicyConfig(obs_shape=(2,), action_dim=1, chunk=chunk, n_obs=n_obs, execute=execute)
        self.seen: list[torch.Tensor] = []

    def predict_action_chunk(self, obs, generator=None):
        self.seen.append(obs.clone())
        q = len(self.seen)
        return (10.0 * q + torch.arange(self.config.chunk, dtype=torch.float32)).view(1, -1, 1).expand(len(obs), -1, -1)


def obs(v: float) -> np.ndarray:
    return np.array([[v, -v]], dtype=np.float32)


def test_history_pads_the_first_step_by_repeating_the_first_observation():
    pol = Recorder(chunk=1, n_obs=3, execute="receding:1")
    ctrl = Controller(pol, num_envs=1)
    for v in (1.0, 2.0, 3.0, 4.0):
        ctrl.act(obs(v))
    first = [h[0, :, 0].tolist() for h in pol.seen]
    assert first == [[1, 1, 1], [1, 1, 2], [1, 2, 3], [2, 3, 4]]  # oldest first, padded with the first obs


def test_history_copies_observations():
    pol = Recorder(chunk=1, n_obs=2, execute="receding:1")
    ctrl = Controller(pol, num_envs=1)
    buf = obs(1.0)
    ctrl.act(buf)
    buf[0, 0] = 99.0  # an env reusing its buffer must not rewrite the history
    ctrl.act(obs(2.0))
    assert pol.seen[1][0, :, 0].tolist() == [1.0, 2.0]


def test_reset_clears_history_and_executor_state():
    pol = Recorder(chunk=3, n_obs=2, execute="open-loop")
    ctrl = Controller(pol, num_envs=2)
    ctrl.act(np.concatenate([obs(1.0), obs(5.0)]))
    ctrl.act(np.concatenate([obs(2.0), obs(6.0)]))
    ctrl.reset([0])
    out = ctrl.act(np.concatenate([obs(7.0), obs(8.0)]))
    assert pol.seen[-1][:, :, 0].tolist() == [[7.0, 7.0]]  # only env 0 re-queried, with a fresh history
    assert out[:, 0].tolist() == [20.0, 12.0]  # env 0: new chunk's first; env 1: still its first chunk
    assert ctrl.queries.tolist() == [1, 1]
    ctrl.reset()
    assert all(not h for h in ctrl.histories) and all(ex.needs_query() for ex in ctrl.executors)


def test_controller_rejects_wrong_observation_shapes():
    ctrl = Controller(Recorder(), num_envs=1)
    with pytest.raises(IlkitError, match=r"expected observations of shape \(<= 1, 2\)"):
        ctrl.act(np.zeros((1, 3), np.float32))


@pytest.fixture(scope="module")
def bc_k1(fork_dataset):
    policy, _ = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=60, batch_size=64, progress=False), chunk=1,
                                 hidden=32, depth=1)
    return policy


def test_k1_receding_1_equals_per_step_bc_exactly(bc_k1):
    report, results = evaluate_policy(bc_k1, "fork", 3, seed=50, execute="receding:1", num_envs=1)
    for r in results:
        # per-step BC: one query per observation, batch of one (as the controller made them)
        per_step = np.stack([bc_k1.predict_action_chunk(torch.from_numpy(o[None, None]).float())[0, 0].numpy() for o in r.obs])
        assert np.array_equal(r.actions, per_step)
    assert report.queries_per_episode == pytest.approx(np.mean([r.length for r in results]))
    # with k = 1 every executor is the same per-step policy
    for spec in ("open-loop", "temporal:0.01", "blend:1"):
        _, again = evaluate_policy(bc_k1, "fork", 3, seed=50, execute=spec, num_envs=1)
        assert all(np.array_equal(a.actions, b.actions) for a, b in zip(results, again)), spec


def test_select_action_matches_the_controller_and_follows_config_execute(fork_dataset):
    policy, _ = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=5, batch_size=16, progress=False), chunk=4,
                                 hidden=16, depth=1)
    env = make_env("fork")
    o, _ = env.reset(seed=3)
    calls = []
    inner = policy.predict_action_chunk
    policy.predict_action_chunk = lambda *a, **kw: calls.append(1) or inner(*a, **kw)
    for spec, expect in (("open-loop", 1), ("temporal:0.01", 4)):
        policy.config.execute = spec
        policy.reset()
        calls.clear()
        for _ in range(4):
            policy.select_action(o)
        assert len(calls) == expect, spec


def test_runner_drives_a_bare_policy_through_its_executor(bc_k1):
    res = run_episodes(lambda: make_env("fork"), lambda envs: bc_k1, [1, 2], num_envs=2, max_steps=5)
    assert [r.length for r in res] == [5, 5]


def test_no_code_turns_chunks_into_actions_outside_the_executor():
    """Only the controller (and the contract's own checker, the speed bench's timer, the diagnosis's reading of a
    point estimate at dataset states) may call predict_action_chunk in the package;
    an ensemble combines its members' chunks into one chunk, which still goes through the controller."""
    root = Path(__file__).resolve().parents[2] / "src" / "ilkit"
    allowed = {"execute/controller.py", "policies/policy.py", "policies/check.py", "policies/ensemble.py",
               "bench/speed.py",  # times one decision; never acts
               "eval/diagnose.py"}  # reads a point estimate's chunk at dataset states; never acts
    offenders = []
    for path in root.rglob("*.py"):
        rel = path.relative_to(root).as_posix()
        if rel not in allowed and re.search(r"\.predict_action_chunk\(", path.read_text()):
            offenders.append(rel)
    assert offenders == [], f"{offenders} call predict_action_chunk directly: use Controller / PolicyAgent / select_action"
