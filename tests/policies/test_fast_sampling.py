"""The incremental samplers draw exactly what the plain loops over ``forward`` draw.

ar: token-by-token decoding (MADE column blocks, transformer KV cache) against re-running ``forward`` on
the whole prefix per token; diffusion/flow: ``Denoiser.step`` with per-decision conditioning against
``Denoiser.forward`` at each step's time.
"""

from __future__ import annotations

import pytest
import torch

from ilkit.policies.heads.ar import ARHead
from ilkit.policies.heads.denoiser import Denoiser
from ilkit.policies.heads.flow import integrate


def reference_draw(head: ARHead, features: torch.Tensor, generator: torch.Generator | None, greedy: bool) -> torch.Tensor:
    """The straightforward sampler: the whole prefix through ``forward`` for every token."""
    prev = torch.zeros(features.shape[0], 0, dtype=torch.long)
    for _ in range(head.length):
        logits = head(features, prev)[:, -1]
        if greedy:
            nxt = logits.argmax(-1, keepdim=True)
        else:
            nxt = torch.multinomial((logits / head.temperature).softmax(-1), 1, generator=generator)
        prev = torch.cat([prev, nxt], 1)
    return prev


@pytest.mark.parametrize("arch", ["made", "transformer"])
@pytest.mark.parametrize("chunk, action_dim", [(1, 2), (3, 2)])
def test_ar_same_seed_gives_the_reference_samples(arch, chunk, action_dim):
    torch.manual_seed(0)
    head = ARHead(16, action_dim, chunk, bins=32, arch=arch, made_hidden=48, d_model=32, layers=2, n_heads=4).eval()
    f = torch.randn(5, 16)
    with torch.no_grad():
        for seed in range(3):
            fast = head._draw(f, torch.Generator().manual_seed(seed), greedy=False)
            assert torch.equal(fast, reference_draw(head, f, torch.Generator().manual_seed(seed), greedy=False))
        assert torch.equal(head._draw(f, None, greedy=True), reference_draw(head, f, None, greedy=True))


def test_ar_made_decoder_logits_match_forward():
    torch.manual_seed(1)
    head = ARHead(8, 2, 3, bins=16, made_hidden=40).eval()
    f, tokens = torch.randn(4, 8), torch.randint(0, 16, (4, 6))
    with torch.no_grad():
        full = head(f, tokens[:, :5])  # (4, 6, 16)
        step = head.made.decoder(f)
        for j in range(6):
            assert torch.allclose(step(tokens[:, j - 1] if j else None), full[:, j], atol=1e-5)


def test_denoiser_step_equals_forward():
    torch.manual_seed(2)
    net = Denoiser(size=6, feature_dim=10, hidden=32, depth=2).eval()
    for block in net.blocks:  # FiLM starts at zero; give it weight so the test sees it
        torch.nn.init.normal_(block.film.weight, std=0.1)
        torch.nn.init.normal_(block.film.bias, std=0.1)
    f, x, times = torch.randn(3, 10), torch.randn(3, 6), torch.tensor([0.0, 0.3, 0.95])
    with torch.no_grad():
        cond = net.condition(f, times)
        for i, t in enumerate(times):
            assert torch.allclose(net.step(x, cond, i), net(x, t.expand(3), f), atol=1e-5)


@pytest.mark.parametrize("integrator", ["euler", "midpoint"])
def test_flow_sample_equals_integrating_forward(integrator):
    from ilkit.policies.heads.flow import FlowHead

    torch.manual_seed(3)
    head = FlowHead(10, 2, 3, inference_steps=4, integrator=integrator, hidden=32, depth=2).eval()
    f = torch.randn(2, 10)
    with torch.no_grad():
        fast = head.sample(f, 3, torch.Generator().manual_seed(0))  # (2, 3, 3, 2)
        feats = f.repeat_interleave(3, 0)
        x0 = torch.randn((6, 6), generator=torch.Generator().manual_seed(0))
        slow = integrate(lambda x, t: head.net(x, t, feats), x0, 4, integrator).view(2, 3, 3, 2)
    assert torch.allclose(fast, slow, atol=1e-5)


@pytest.mark.parametrize("prediction", ["sample", "epsilon"])
def test_diffusion_sample_equals_the_plain_ddim_loop(prediction):
    from ilkit.policies.heads.diffusion import DiffusionHead

    torch.manual_seed(4)
    head = DiffusionHead(10, 2, 3, inference_steps=5, prediction=prediction, hidden=32, depth=2).eval()
    f = torch.randn(2, 10)
    with torch.no_grad():
        fast = head.sample(f, 1, torch.Generator().manual_seed(0))[:, 0].flatten(1)
        x = torch.randn((2, 6), generator=torch.Generator().manual_seed(0))
        steps = torch.linspace(head.T - 1, 0, 5).round().long().tolist()
        for i, t in enumerate(steps):
            ab = head.alpha_bar[t]
            ab_prev = head.alpha_bar[steps[i + 1]] if i + 1 < len(steps) else torch.tensor(1.0)
            out = head.net(x, torch.full((2,), t / head.T), f)
            x0 = ((x - (1 - ab).sqrt() * out) / ab.sqrt() if prediction == "epsilon" else out).clamp(-1, 1)
            eps = (x - ab.sqrt() * x0) / (1 - ab).sqrt()
            x = ab_prev.sqrt() * x0 + (1 - ab_prev).sqrt() * eps
    assert torch.allclose(fast, x, atol=1e-4)
