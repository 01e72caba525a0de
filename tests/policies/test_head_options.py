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


def test_ar_made_logits_of_token_j_depend_only_on_earlier_tokens():
    head = ARHead(feature_dim=16, action_dim=2, chunk=3, bins=8, arch="made", made_hidden=64)
    f, t = torch.randn(2, 16), torch.randint(0, 8, (2, 6))
    base = head(f, t[:, :5])  # (2, 6, 8): every token's logits from one pass
    for i in range(5):
        changed = t.clone()
        changed[:, i] = (changed[:, i] + 3) % 8
        moved = (head(f, changed[:, :5]) - base).abs().amax(dim=(0, 2)) > 0
        assert moved.tolist() == [j > i for j in range(6)]  # token i reaches tokens i+1.. and nothing before
    assert torch.equal(head(f, t[:, :2]), base[:, :3])  # a shorter prefix gives the same first logits


@pytest.mark.parametrize("name,kwargs", [("diffusion", {"prediction": "epsilon"}), ("flow", {"integrator": "midpoint",
                                                                                         "time_sampling": "logit-normal"}),
                                         ("ar", {"arch": "transformer"})])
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


def test_ar_made_survives_save_load(tmp_path):
    from ilkit.policies import load_policy, save_policy
    from ilkit.policies.config import PolicyConfig
    from ilkit.policies.policy import build_policy
    from ilkit.data.normalizer import Normalizer
    from ilkit.data.schema import ACTION, OBS

    cfg = PolicyConfig(head="ar", obs_shape=(2,), action_dim=2, chunk=2, hidden=16, depth=1,
                       head_kwargs={"arch": "made", "bins": 16, "made_hidden": 32})
    norm = Normalizer({OBS: ("identity", np.zeros(2), np.ones(2)), ACTION: ("identity", np.zeros(2), np.ones(2))})
    policy = build_policy(cfg, norm)
    save_policy(policy, tmp_path / "r")
    again = load_policy(tmp_path / "r")
    obs = torch.randn(3, 1, 2)
    a = policy.sample(obs, 5, generator=torch.Generator().manual_seed(0))
    b = again.sample(obs, 5, generator=torch.Generator().manual_seed(0))
    assert again.head.arch == "made" and torch.equal(a, b)
