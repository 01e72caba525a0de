"""Gaussian and MDN log-likelihoods against torch.distributions; flow integration on analytic fields."""

from __future__ import annotations

import math

import pytest
import torch
from torch import distributions as D

from ilkit.policies.heads.base import fill_padding
from ilkit.policies.heads.diffusion import cosine_alpha_bar
from ilkit.policies.heads.flow import integrate
from ilkit.policies.heads.gaussian import GaussianHead
from ilkit.policies.heads.mdn import MDNHead


@pytest.mark.parametrize("squash", [False, True])
def test_gaussian_log_prob_matches_torch(squash):
    torch.manual_seed(0)
    head = GaussianHead(6, 2, 3, squash=squash)
    f = torch.randn(4, 6)
    a = torch.rand(4, 3, 2) * 1.8 - 0.9  # inside (-1, 1) so atanh is finite
    mean, log_std = head(f)
    base = D.Normal(mean, log_std.exp())
    dist = D.TransformedDistribution(base, [D.TanhTransform()]) if squash else base
    expected = dist.log_prob(a).sum(-1)  # (B, k)
    assert torch.allclose(head.log_prob(f, a), expected, atol=1e-4)


def test_mdn_log_prob_matches_torch():
    torch.manual_seed(0)
    head = MDNHead(6, 2, 3, components=4)
    f = torch.randn(5, 6)
    a = torch.randn(5, 3, 2)
    logits, mean, scale = head(f)
    comp = D.Independent(D.Normal(mean.flatten(2), scale.flatten(2)), 1)
    expected = D.MixtureSameFamily(D.Categorical(logits=logits), comp).log_prob(a.flatten(1))
    assert torch.allclose(head.log_prob(f, a), expected, atol=1e-4)
    # with the last step padded, the density is the mixture over the first two steps only
    pad = torch.zeros(5, 3, dtype=torch.bool)
    pad[:, 2] = True
    comp2 = D.Independent(D.Normal(mean[:, :, :2].flatten(2), scale[:, :, :2].flatten(2)), 1)
    expected2 = D.MixtureSameFamily(D.Categorical(logits=logits), comp2).log_prob(a[:, :2].flatten(1))
    assert torch.allclose(head.log_prob(f, a, pad), expected2, atol=1e-4)


def two_sided_mdn(scale: float, **options) -> MDNHead:
    """K=2 over a 4-step chunk: full left or full right, equally likely, each with noise ``scale``."""
    head = MDNHead(1, 1, 4, components=2, **options)
    mean = torch.tensor([[-1.0] * 4, [1.0] * 4])
    raw_scale = torch.full((2,), math.log(math.expm1(scale - head.min_scale)))
    with torch.no_grad():
        head.out.weight.zero_()
        head.out.bias.copy_(torch.cat([torch.zeros(2), mean.flatten(), raw_scale]))
    return head


def test_mdn_draws_are_component_means_unless_noise_is_asked():
    # At the Fork's split: two modes of full steering. A draw picks a side and returns its mean chunk,
    # so the first steps form two peaks with nothing between; the scale's noise would fill the middle.
    g = torch.Generator().manual_seed(0)
    head = two_sided_mdn(0.4)
    assert torch.allclose(head(torch.zeros(1, 1))[2], torch.tensor(0.4))
    s = head.sample(torch.zeros(1, 1), 2000, generator=g)[0]  # (n, k, Da)
    assert set(s[:, :, 0].flatten().tolist()) == {-1.0, 1.0}
    assert 0.45 < (s[:, 0, 0] < 0).float().mean().item() < 0.55
    assert torch.all(s[:, :, 0] == s[:, :1, 0])  # one side for the whole chunk
    noisy = two_sided_mdn(0.4, sample_noise=True).sample(torch.zeros(1, 1), 2000, generator=g)[0, :, 0, 0]
    assert (noisy.abs() < 0.6).float().mean().item() > 0.1  # the band the noise-free draw avoids


def test_mdn_scale_is_shared_by_the_chunk_steps():
    # A step the mean misses cannot widen its own scale and drop out of the loss: its error costs what
    # every other step's does (the Fork's swerve step otherwise stays averaged with the step before).
    torch.manual_seed(0)
    head = MDNHead(6, 2, 5, components=3)
    _, _, scale = head(torch.randn(4, 6))  # (B, K, k, Da)
    assert torch.equal(scale, scale[:, :, :1].expand_as(scale))
    assert not torch.equal(scale[..., 0], scale[..., 1])  # one scale per action dim


def test_mdn_scales_respect_the_minimum():
    head = MDNHead(4, 1, 2, min_scale=0.05)
    with torch.no_grad():
        head.out.bias.fill_(-50.0)
    _, _, scale = head(torch.zeros(3, 4))
    assert scale.min().item() >= 0.05


@pytest.mark.parametrize("method", ["euler", "midpoint"])
def test_flow_integration_recovers_target_with_perfect_field(method):
    # The exact conditional field of the linear path to a fixed target x1: v(x, t) = (x1 - x) / (1 - t).
    x1 = torch.tensor([[0.7, -0.3]])
    x0 = torch.randn(64, 2, generator=torch.Generator().manual_seed(0))
    out = integrate(lambda x, t: (x1 - x) / (1 - t[:, None]), x0, steps=10, method=method)
    assert torch.allclose(out, x1.expand_as(out), atol=1e-5)


def test_flow_integration_transports_gaussian_to_gaussian():
    # Marginal field of the linear path from N(0, 1) to N(m, s^2); its flow map is x0 -> m + s * x0.
    m, s = 0.5, 0.3

    def v(x, t):
        t = t[:, None]
        var = (t * s) ** 2 + (1 - t) ** 2
        return m + (t * s * s - (1 - t)) / var * (x - t * m)

    x0 = torch.randn(256, 1, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    out = integrate(v, x0, steps=200, method="midpoint")
    assert torch.allclose(out, m + s * x0, atol=1e-4)
    euler = integrate(v, x0, steps=1000, method="euler")  # first order: error ~ 2 / steps here
    assert torch.allclose(euler, m + s * x0, atol=5e-3)


def test_cosine_schedule_goes_from_clean_to_noise():
    ab = cosine_alpha_bar(100)
    assert ab.shape == (100,) and ab[0] > 0.99 and ab[-1] < 1e-3
    assert torch.all(ab[1:] < ab[:-1])


def test_fill_padding_copies_last_real_step():
    a = torch.arange(8.0).view(2, 4, 1)
    pad = torch.tensor([[False, False, True, True], [False, False, False, False]])
    assert fill_padding(a, pad)[:, :, 0].tolist() == [[0, 1, 1, 1], [4, 5, 6, 7]]
