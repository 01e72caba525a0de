"""Every head in the registry keeps the contract and runs under every executor from the CLI."""

import json
import sys

import pytest

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.cli import main
from ilkit.envs.registry import make_env
from ilkit.policies import load_policy
from ilkit.policies.check import check_policy
from ilkit.policies.registry import HEADS

EXECUTORS = ["open-loop", "receding:1", "receding:k/2", "temporal:0.01", "blend:k/2"]
K, STEPS = 4, 6
REPLAN = {"open-loop": K, "receding:1": 1, "receding:k/2": K // 2, "temporal:0.01": 1, "blend:k/2": K // 2}


@pytest.fixture(scope="module")
def trained(request, tmp_path_factory):
    """One tiny saved run per head (k = 4, n_obs = 2), on fork or fork-discrete by the head's ``discrete`` flag."""
    root, cache = tmp_path_factory.mktemp("heads"), {}

    def get(head: str):
        if head not in cache:
            discrete = HEADS[head].discrete
            ds = request.getfixturevalue("fork_discrete_dataset" if discrete else "fork_dataset")
            train_on_dataset(ds, head, TrainConfig(steps=5, batch_size=16, progress=False), root / head, chunk=K, n_obs=2,
                             hidden=16, depth=1)
            cache[head] = (root / head, "fork-discrete" if discrete else "fork")
        return cache[head]

    return get


@pytest.mark.parametrize("head", sorted(HEADS))
def test_head_keeps_the_contract(trained, head):
    run, env = trained(head)
    assert check_policy(load_policy(run), make_env(env))[-1] == "reset clears state"


@pytest.mark.parametrize("spec", EXECUTORS)
@pytest.mark.parametrize("head", sorted(HEADS))
def test_head_runs_under_executor_from_the_cli(trained, monkeypatch, capsys, head, spec):
    run, _ = trained(head)
    # max_steps=6 keeps each episode short; nothing ends a fork episode earlier than that
    monkeypatch.setattr(sys, "argv", ["ilkit", "eval", str(run), "--episodes", "2", "--num-envs", "2", "--execute", spec,
                                      "--env-kwargs", f"max_steps={STEPS}", "--json"])
    with pytest.raises(SystemExit) as e:
        main()
    out = capsys.readouterr()
    assert e.value.code in (0, None), out.err
    row = json.loads(out.out.strip().splitlines()[-1])
    assert row["execute"] == spec and row["episodes"] == 2 and row["mean_length"] == STEPS
    assert row["queries_per_episode"] == -(-STEPS // REPLAN[spec])  # one query per replan: ceil(T / M)
