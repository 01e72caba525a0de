"""Inpainting (``FlowHead.inpaint``, ``DiffusionHead.inpaint``): frozen steps kept exactly, the rest sampled given them."""

import pytest
import torch

from ilkit.policies.heads.diffusion import DiffusionHead
from ilkit.policies.heads.flow import FlowHead


@pytest.mark.parametrize("head_cls, kwargs", [(FlowHead, {}), (FlowHead, {"integrator": "midpoint"}), (DiffusionHead, {}),
                                             (DiffusionHead, {"prediction": "epsilon"})])
def test_heads_inpaint_the_frozen_steps_exactly_and_sample_the_rest_given_them(head_cls, kwargs):
    torch.manual_seed(0)
    head = head_cls(feature_dim=5, action_dim=2, chunk=6, hidden=16, depth=1, **kwargs)
    feats = torch.randn(3, 5)
    known = torch.rand(3, 6, 2) * 2 - 1
    mask = torch.zeros(3, 6, dtype=torch.bool)
    mask[0, :2], mask[1, :4] = True, True  # row 2 is free
    out = head.inpaint(feats, known, mask, torch.Generator().manual_seed(1))
    assert torch.equal(out[mask], known[mask])
    free = head.predict(feats, torch.Generator().manual_seed(1))
    assert torch.equal(out[2], free[2])  # an unmasked row is the ordinary draw (same noise)
    assert torch.equal(head.inpaint(feats, known, torch.zeros_like(mask), torch.Generator().manual_seed(1)), free)
    flipped = head.inpaint(feats, -known, mask, torch.Generator().manual_seed(1))
    assert not torch.allclose(flipped[1, 4:], out[1, 4:])  # the free steps are conditioned on the frozen ones
