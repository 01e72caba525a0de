"""Head options beyond the defaults: ar's bins, diffusion's epsilon-prediction, flow's integrator and times."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ilkit.policies.heads.ar import ARHead
from tests.policies.test_heads import TOY_KWARGS, bimodal_batch, make_policy


def test_ar_uniform_bins_round_trip_within_half_a_bin():
    head = ARHead(4, 2, 3, bins=16, d_model=16, layers=1, n_heads=2)
    a = torch.rand(5, 3, 2) * 2 - 1
    back = head.decode(head.encode(a))
    assert back.shape == a.shape
    assert (back - a).abs().max() <= 1 / 16 + 1e-6  # half of a bin of width 2/16


def test_ar_quantile_bins_follow_the_data():
    head = ARHead(4, 1, 1, bins=4, binning="quantile", d_model=16, layers=1, n_heads=2)
    data = torch.cat([torch.full((300, 1), -1.0), torch.linspace(0, 1, 100)[:, None]])  # 3/4 of the mass at -1
    head.fit_data(data)
    assert torch.allclose(head.edges[0, :2], torch.tensor([-1.0, -1.0]))  # the first 3 bins hold the spike
    assert head.centres[0, -1] == pytest.approx(0.5, abs=0.02)  # the 7/8 quantile: middle of the spread-out quarter
    assert head.encode(torch.tensor([[[0.9]]])).item() == 3
    assert head.decode(head.encode(torch.tensor([[[-1.0]]]))).item() == -1.0  # the spike decodes to itself


def test_ar_quantile_bins_survive_save_load(tmp_path):
    from ilkit.policies import load_policy, save_policy

    policy = make_policy("ar")
    policy.head.binning = "quantile"
    policy.fit_data(torch.tensor([[-1.0], [0.2], [0.3], [1.0]]).repeat(10, 1))
    save_policy(policy, tmp_path / "r")
    assert torch.equal(load_policy(tmp_path / "r").head.centres, policy.head.centres)


@pytest.mark.parametrize("name,kwargs", [("diffusion", {"prediction": "epsilon"}), ("flow", {"integrator": "midpoint",
                                                                                         "time_sampling": "logit-normal"})])
def test_variants_stay_bimodal(name, kwargs):
    TOY_KWARGS_BACKUP = dict(TOY_KWARGS[name])
    TOY_KWARGS[name].update(kwargs)
    try:
        policy = make_policy(name)
    finally:
        TOY_KWARGS[name].clear()
        TOY_KWARGS[name].update(TOY_KWARGS_BACKUP)
    for k, v in kwargs.items():
        assert getattr(policy.head, k) == v
    gen = torch.Generator().manual_seed(1)
    opt = torch.optim.Adam(policy.parameters(), lr=3e-3)
    for _ in range(300):
        loss, _ = policy.compute_loss(bimodal_batch(name, 128, gen))
        opt.zero_grad()
        loss.backward()
        opt.step()
    a = policy.sample(torch.zeros(1, 1, 2), 1000, generator=torch.Generator().manual_seed(0)).flatten().numpy()
    low, high, mid = np.mean(np.abs(a + 1) < 0.5), np.mean(np.abs(a - 1) < 0.5), np.mean(np.abs(a) < 0.25)
    assert 0.3 <= low <= 0.7 and 0.3 <= high <= 0.7 and mid < 0.1, (low, high, mid)


def test_diffusion_inference_steps_are_bounded_by_training_steps():
    from ilkit.errors import IlkitError

    policy = make_policy("diffusion")
    with pytest.raises(IlkitError, match="at most the 100 training steps"):
        policy.set_inference(steps=101)
