"""PolicyConfig checks and the observation dimensions a policy reads (``--obs-dims``)."""

import numpy as np
import pytest
import torch

from ilkit.data.normalizer import Normalizer
from ilkit.data.schema import ACTION, OBS
from ilkit.errors import IlkitError
from ilkit.policies import HEADS, PolicyConfig, build_policy, load_policy, save_policy
from ilkit.policies.config import parse_obs_dims


def test_parse_obs_dims():
    assert parse_obs_dims("3,7:10, 12") == [3, 7, 8, 9, 12] and parse_obs_dims(None) is None
    with pytest.raises(IlkitError, match="--obs-dims '3,x': 'x' is not an index"):
        parse_obs_dims("3,x")


@pytest.mark.parametrize("dims, shape", [([], (5,)), ([0, 5], (5,)), ([1, 1], (5,)), ([-1], (5,)), ([0], (2, 3))])
def test_bad_obs_dims_are_one_line(dims, shape):
    with pytest.raises(IlkitError, match="obs_dims"):
        PolicyConfig(obs_shape=shape, obs_dims=dims)


@pytest.mark.parametrize("name", list(HEADS))
def test_a_policy_reads_only_its_obs_dims(name, tmp_path):
    torch.manual_seed(0)
    discrete = HEADS[name].discrete
    cfg = PolicyConfig(head=name, obs_shape=(5,), action_dim=1, action_choices=3 if discrete else None, n_obs=2,
                       hidden=16, depth=1, obs_dims=[4, 1])
    norm = Normalizer({OBS: ("mean_std", np.zeros(5), np.ones(5)), ACTION: ("identity", np.zeros(1), np.ones(1))})
    policy = build_policy(cfg, norm).eval()
    assert cfg.obs_size == 2 and policy.read(torch.zeros(3, 2, 5)).shape == (3, 2, 2)
    obs = torch.randn(3, 2, 5)
    moved = obs.clone()
    moved[..., [0, 2, 3]] += 100.0  # dimensions the policy does not read
    gen = lambda: torch.Generator().manual_seed(1)  # noqa: E731
    a = policy.predict_action_chunk(obs, generator=gen())
    assert torch.equal(a, policy.predict_action_chunk(moved, generator=gen()))
    moved[..., 4] += 1.0
    assert not torch.equal(policy.read(obs), policy.read(moved))
    save_policy(policy, tmp_path / "run")
    again = load_policy(tmp_path / "run")
    assert again.config.obs_dims == [4, 1]
    assert torch.equal(again.predict_action_chunk(obs, generator=gen()), a)
