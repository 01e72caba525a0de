"""``--device``: auto/cpu/cuda resolution and the autocast context (a no-op on the CPU)."""

from __future__ import annotations

import pytest
import torch

from ilkit.errors import IlkitError
from ilkit.policies.device import autocast, resolve_device


def test_resolve_device():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(IlkitError, match="use auto, cpu, cuda or cuda:N"):
        resolve_device("tpu")


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_cuda_without_a_gpu_is_one_line_error():
    with pytest.raises(IlkitError, match="no CUDA device") as info:
        resolve_device("cuda")
    assert "\n" not in str(info.value)


def test_autocast_is_a_no_op_on_cpu():
    a = torch.randn(4, 4)
    with autocast(torch.device("cpu")):
        assert (a @ a).dtype == torch.float32


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_autocast_uses_bf16_on_cuda():
    a = torch.randn(4, 4, device="cuda")
    with autocast(torch.device("cuda")):
        assert (a @ a).dtype == (torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float32)
