"""The numpy inference path computes what the torch modules compute (within float32 rounding).

``enabled`` picks numpy for one row under no_grad in eval mode; with grad on (or in train mode) the same
call runs torch, so each test runs one input both ways.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ilkit.data.normalizer import Normalizer
from ilkit.data.schema import ACTION, OBS
from ilkit.policies import HEADS, PolicyConfig, build_policy, fastpath
from ilkit.policies.backbones import MLPBackbone
from ilkit.policies.heads.ar import ARHead
from ilkit.policies.heads.denoiser import Conditioning, Denoiser, NumpyConditioning


def jitter(module: torch.nn.Module, std: float = 0.1) -> None:
    """Moves every weight off its init (FiLM starts at zero), so the tests see every term."""
    with torch.no_grad():
        for p in module.parameters():
            p.add_(std * torch.randn_like(p))


def test_enabled_only_for_one_row_of_cpu_float32_inference():
    net = MLPBackbone(4, 8, 1).eval()
    one = torch.randn(1, 4)
    with torch.no_grad():
        assert fastpath.enabled(net, one)
        assert not fastpath.enabled(net, torch.randn(2, 4))
        assert not fastpath.enabled(net, one.double())
        assert not fastpath.enabled(net.train(), one)
    assert not fastpath.enabled(net.eval(), one)  # grad on
    with torch.inference_mode():
        assert fastpath.enabled(net, one)
        with fastpath.disabled():
            assert not fastpath.enabled(net, one)
        assert fastpath.enabled(net, one)


def test_backbone_numpy_equals_torch_and_follows_in_place_updates():
    torch.manual_seed(0)
    net = MLPBackbone(6, 32, 2).eval()
    jitter(net)
    x = torch.randn(1, 2, 3)
    for _ in range(2):
        with torch.no_grad():
            fast = net(x)
        slow = net(x).detach()  # grad on: the torch layers
        assert torch.allclose(fast, slow, atol=1e-5)
        jitter(net)  # an optimizer step: the numpy views see the new values
    assert not torch.allclose(fast, net(x).detach(), atol=1e-3)


@pytest.mark.parametrize("depth", [0, 2])
def test_denoiser_numpy_step_equals_torch_step_and_forward(depth):
    torch.manual_seed(1)
    net = Denoiser(size=6, feature_dim=10, hidden=32, depth=depth).eval()
    jitter(net)
    f, x, times = torch.randn(1, 10), torch.randn(1, 6), torch.tensor([0.0, 0.3, 0.95])
    slow_cond = net.condition(f, times)
    with torch.no_grad():
        cond = net.condition(f, times)
        assert isinstance(cond, NumpyConditioning) and isinstance(slow_cond, Conditioning)
        for i, t in enumerate(times):
            fast = net.step(x, cond, i)
            assert torch.allclose(fast, net.step(x, slow_cond, i).detach(), atol=1e-5)
            assert torch.allclose(fast, net(x, t.expand(1), f), atol=1e-5)


@pytest.mark.parametrize("name", ["flow", "diffusion"])
def test_iterative_heads_draw_the_same_chunk_both_ways(name):
    torch.manual_seed(2)
    head = HEADS[name](12, 2, 4, inference_steps=5, hidden=32, depth=2).eval()
    jitter(head)
    f = torch.randn(1, 12)
    known, mask = torch.rand(1, 4, 2) * 2 - 1, torch.tensor([[True, True, False, False]])
    with torch.no_grad():
        fast = head.predict(f, torch.Generator().manual_seed(0))
        fast_inpaint = head.inpaint(f, known, mask, torch.Generator().manual_seed(0))
    slow = head.predict(f, torch.Generator().manual_seed(0)).detach()
    slow_inpaint = head.inpaint(f, known, mask, torch.Generator().manual_seed(0)).detach()
    assert torch.allclose(fast, slow, atol=1e-5)
    assert torch.allclose(fast_inpaint, slow_inpaint, atol=1e-5)
    assert torch.equal(fast_inpaint[:, :2], known[:, :2])


def test_made_numpy_decoder_gives_the_torch_logits():
    torch.manual_seed(3)
    head = ARHead(8, 2, 3, bins=16, made_hidden=40).eval()
    jitter(head, 0.05)
    f, tokens = torch.randn(1, 8), torch.randint(0, 16, (1, 6))
    with torch.no_grad():
        fast = head.made.decoder(f)
    slow = head.made.decoder(f)  # grad on: torch
    for j in range(6):
        prev = tokens[:, j - 1] if j else None
        assert torch.allclose(fast(prev), slow(prev).detach(), atol=1e-5)


@pytest.mark.parametrize("name", list(HEADS))
def test_policy_decision_is_the_same_both_ways(name):
    """One row through predict_action_chunk: eval (numpy where it applies) against train mode (torch;
    no dropout, so the same function)."""
    torch.manual_seed(4)
    discrete = HEADS[name].discrete
    config = PolicyConfig(head=name, chunk=3, hidden=32, depth=2, obs_shape=(5,), action_dim=1 if discrete else 2,
                          action_choices=3 if discrete else None)
    norm = Normalizer({OBS: ("mean_std", np.zeros(5), np.full(5, 2.0)),
                       ACTION: ("identity" if discrete else "min_max", np.zeros(config.action_dim), np.ones(config.action_dim))})
    policy = build_policy(config, norm)
    jitter(policy, 0.05)
    obs = torch.randn(1, config.n_obs, 5)
    fast = policy.eval().predict_action_chunk(obs, torch.Generator().manual_seed(0))
    slow = policy.train().predict_action_chunk(obs, torch.Generator().manual_seed(0))
    assert fast.shape == slow.shape == (1, 3, config.action_dim)
    assert torch.allclose(fast.float(), slow.float(), atol=1e-4)
