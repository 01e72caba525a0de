"""check_policy accepts a policy that keeps the contract and names the first broken requirement."""

import numpy as np
import pytest
import torch

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.envs.registry import make_env
from ilkit.errors import IlkitError
from ilkit.policies.check import check_policy


@pytest.fixture(scope="module")
def policy(fork_dataset):
    p, _ = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=5, batch_size=16, progress=False), chunk=3, n_obs=2,
                            hidden=16, depth=1)
    return p


def test_a_real_policy_passes_every_check(policy):
    passed = check_policy(policy, make_env("fork"))
    assert passed == ["env compatible", "predict_action_chunk (B, k, Da)", "sample (B, n, k, Da)",
                      "compute_loss (scalar, metrics)", "select_action (Da,) through the executor", "reset clears state"]
    assert policy.config.execute == "open-loop"  # left as it was


def test_wrong_env_is_one_line(policy):
    with pytest.raises(IlkitError, match="Discrete"):
        check_policy(policy, make_env("fork-discrete"))


def broken(policy, monkeypatch, name, fn):
    monkeypatch.setattr(policy, name, fn)
    return policy


def test_wrong_chunk_shape(policy, monkeypatch):
    inner = policy.predict_action_chunk
    broken(policy, monkeypatch, "predict_action_chunk", lambda obs, generator=None: inner(obs, generator)[:, :2])
    with pytest.raises(IlkitError, match=r"^check_policy: predict_action_chunk returned shape \(3, 2, 1\); expected \(3, 3, 1\)$"):
        check_policy(policy, make_env("fork"))


def test_sample_without_the_samples_axis(policy, monkeypatch):
    inner = policy.sample
    broken(policy, monkeypatch, "sample", lambda obs, n, generator=None: inner(obs, n, generator)[:, 0])
    with pytest.raises(IlkitError, match=r"sample returned shape \(3, 3, 1\); expected \(3, 2, 3, 1\)"):
        check_policy(policy, make_env("fork"))


def test_select_action_that_skips_the_executor(policy, monkeypatch):
    # What LeRobot users hit: take the chunk's first action every step, so no executor (and no ensembling) runs.
    def first_of_chunk(obs):
        hist = torch.from_numpy(np.asarray(obs, np.float32)[None, None]).expand(1, policy.config.n_obs, -1)
        return policy.predict_action_chunk(hist)[0, 0].numpy()

    broken(policy, monkeypatch, "select_action", first_of_chunk)
    with pytest.raises(IlkitError, match=r"select_action under open-loop queried the policy 6 times in 6 steps; expected 2"):
        check_policy(policy, make_env("fork"))


def test_reset_that_keeps_state(policy, monkeypatch):
    broken(policy, monkeypatch, "reset", lambda: None)
    with pytest.raises(IlkitError, match="reset\\(\\) must clear the executor queue and the observation history"):
        check_policy(policy, make_env("fork"))


def test_select_action_with_wrong_dtype(policy, monkeypatch):
    inner = policy.select_action
    broken(policy, monkeypatch, "select_action", lambda obs: inner(obs).astype(np.int64))
    with pytest.raises(IlkitError, match="select_action returned dtype int64 at step 0; expected floats"):
        check_policy(policy, make_env("fork"))
