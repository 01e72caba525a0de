"""The CPU inference path: the MLP layers of backbones, denoisers and MADE in numpy over the modules' own weights.

For one row (an env acting alone) a decision is hundreds of matrix-vector products and elementwise ops
on vectors, so its time is per-op overhead and the matrix-vector kernel, not arithmetic. numpy's per-op
overhead is a fraction of torch's, and its BLAS (OpenBLAS) runs matrix-vector products faster than
torch's on some CPUs, so where ``enabled`` holds the modules compute in numpy instead of torch:

    grad disabled (``torch.no_grad`` or ``torch.inference_mode``), the module in eval mode,
    a single row of input, input and weights float32 on the CPU

Batches of rows stay in torch, whose matrix-matrix products are the faster ones.

The weights are read through zero-copy views (``tensor.numpy()``), never copied, so a trained, loaded or
in-place updated module is always what runs. The results equal torch's within float32 rounding
(``tests/policies/test_fastpath.py``); anything else (training, a GPU, float64) takes the torch path.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from typing import Iterator

import numpy as np
import torch
from torch import nn

_R2 = 1.0 / math.sqrt(2.0)
_disabled = 0


@contextmanager
def disabled() -> Iterator[None]:
    """Within it ``enabled`` is False, so everything runs torch (counting FLOPs: the counter sees torch ops only)."""
    global _disabled
    _disabled += 1
    try:
        yield
    finally:
        _disabled -= 1


def enabled(module: nn.Module, x: torch.Tensor) -> bool:
    """True where ``module`` may run in numpy on input ``x`` (rows first): no grad, eval mode, one row,
    float32 CPU input and weights."""
    if (_disabled or torch.is_grad_enabled() or module.training or x.shape[0] != 1 or x.device.type != "cpu"
            or x.dtype != torch.float32):
        return False
    w = next(module.parameters(), None)
    return w is not None and w.device.type == "cpu" and w.dtype == torch.float32


def view(t: torch.Tensor) -> np.ndarray:
    """A zero-copy numpy view of a CPU tensor (a parameter's current values)."""
    return t.detach().numpy()


def linear(layer: nn.Linear) -> tuple[np.ndarray, np.ndarray]:
    """(W^T (in, out), b (out,)) views of a linear layer, so that ``x @ W^T + b`` is the layer."""
    return view(layer.weight).T, view(layer.bias)


def gelu(x: np.ndarray) -> np.ndarray:
    """The exact (erf) GELU, x Phi(x), as a new array; erf is torch's, computed in place on the array."""
    out = x * _R2
    t = torch.from_numpy(out)
    torch.special.erf(t, out=t)
    out += 1.0
    out *= x
    out *= 0.5
    return out


def layer_norm(x: np.ndarray, eps: float) -> np.ndarray:
    """(x - mean) / sqrt(var + eps) over the last axis (biased variance, no affine), as a new array."""
    n = x.shape[-1]
    out = x - np.add.reduce(x, axis=-1, keepdims=True) / n
    var = np.add.reduce(out * out, axis=-1, keepdims=True)
    var /= n
    var += eps
    np.sqrt(var, out=var)
    out /= var
    return out


def residual_block(block: nn.Module, x: np.ndarray) -> np.ndarray:
    """``ResidualBlock.forward`` without FiLM in eval mode: x + W2 gelu(W1 LN(x))."""
    w1, b1 = linear(block.fc1)
    w2, b2 = linear(block.fc2)
    z = layer_norm(x, block.norm.eps)
    z *= view(block.norm.weight)
    z += view(block.norm.bias)
    u = z @ w1
    u += b1
    out = gelu(u) @ w2
    out += b2
    out += x
    return out
