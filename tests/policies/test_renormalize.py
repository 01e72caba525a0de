"""Refitting the observation normalizer of a trained policy leaves what it computes unchanged."""

import numpy as np
import pytest
import torch

from ilkit.data.normalizer import Normalizer
from ilkit.data.schema import ACTION, OBS
from ilkit.policies import PolicyConfig, build_policy
from ilkit.policies.renormalize import refit_observation_normalizer


def stats(shift, scale):
    return Normalizer({OBS: ("mean_std", np.array(shift, np.float32), np.array(scale, np.float32)),
                       ACTION: ("min_max", np.zeros(1, np.float32), np.full(1, 2.0, np.float32))})


@pytest.mark.parametrize("obs_dims", [None, [3, 0, 2]])
def test_refit_keeps_the_features_and_takes_the_new_statistics(obs_dims):
    torch.manual_seed(0)
    cfg = PolicyConfig(head="mse", obs_shape=(4,), action_dim=1, n_obs=2, hidden=16, depth=1, obs_dims=obs_dims)
    # Dim 1 is constant in the old data (never read) and dim 2 becomes constant (at 0.7) in the new data.
    policy = build_policy(cfg, stats([1.0, 5.0, -2.0, 0.0], [2.0, 0.0, 0.5, 10.0]))
    obs = torch.randn(64, 2, 4) * 5
    obs[..., 2] = 0.7
    before = policy.encode(obs)
    new = stats([-3.0, 4.0, 0.7, 1.0], [0.5, 1.5, 0.0, 1.0])
    refit_observation_normalizer(policy, new)
    torch.testing.assert_close(policy.encode(obs), before, rtol=1e-4, atol=1e-4)
    assert policy.normalizer.to_json()[OBS] == new.to_json()[OBS]
    assert policy.normalizer.to_json()[ACTION]["scale"] == [2.0]  # actions keep their scaling
    moved = obs.clone()
    moved[..., 1] += 1.0  # the dim the old statistics never read: still ignored right after the refit
    torch.testing.assert_close(policy.encode(moved), before, rtol=1e-4, atol=1e-4)
