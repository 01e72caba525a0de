"""Every head in the registry runs under every executor, and keeps the contract (check_policy)."""

import numpy as np
import pytest

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.envs.registry import make_env
from ilkit.execute.rollout import PolicyAgent, run_episodes
from ilkit.policies.check import check_policy
from ilkit.policies.registry import HEADS

EXECUTORS = ["open-loop", "receding:1", "receding:k/2", "ensemble:0.01", "blend:k/2"]
K = 4


@pytest.fixture(scope="module")
def trained(request):
    """One tiny policy per head (k = 4, n_obs = 2), on fork or fork-discrete by the head's ``discrete`` flag."""
    cache = {}

    def get(head: str):
        if head not in cache:
            discrete = HEADS[head].discrete
            ds = request.getfixturevalue("fork_discrete_dataset" if discrete else "fork_dataset")
            policy, _ = train_on_dataset(ds, head, TrainConfig(steps=5, batch_size=16, progress=False), chunk=K, n_obs=2,
                                         hidden=16, depth=1)
            cache[head] = (policy, "fork-discrete" if discrete else "fork")
        return cache[head]

    return get


@pytest.mark.parametrize("head", sorted(HEADS))
def test_head_keeps_the_contract(trained, head):
    policy, env = trained(head)
    assert check_policy(policy, make_env(env))[-1] == "reset clears state"


@pytest.mark.parametrize("spec", EXECUTORS)
@pytest.mark.parametrize("head", sorted(HEADS))
def test_head_runs_under_executor(trained, head, spec):
    policy, env = trained(head)
    steps = 6
    agents = []

    def make_agent(envs):
        agents.append(PolicyAgent(policy, len(envs), execute=spec, seed=0))
        return agents[-1]

    res = run_episodes(lambda: make_env(env), make_agent, [7, 8], num_envs=2, max_steps=steps)
    space = make_env(env).action_space
    for r in res:
        assert r.actions.shape == (r.length, policy.config.action_dim) and 1 <= r.length <= steps
        assert np.issubdtype(r.actions.dtype, np.integer) == HEADS[head].discrete
        if HEADS[head].discrete:
            assert ((0 <= r.actions) & (r.actions < space.n)).all()
    ctrl = agents[0].controller
    replan = {"open-loop": K, "receding:1": 1, "receding:k/2": K // 2, "ensemble:0.01": 1, "blend:k/2": K // 2}[spec]
    assert ctrl.total_queries == sum(-(-r.length // replan) for r in res)  # one query per replan, ceil(T / M)
    assert all(ex.chunk == K for ex in ctrl.executors)
