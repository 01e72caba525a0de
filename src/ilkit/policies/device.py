"""Where a policy runs: ``resolve_device("auto" | "cpu" | "cuda" | "cuda:N")`` and ``autocast(device)``.

A GPU is never required: ``auto`` falls back to the CPU, and ``autocast`` is a no-op there, so the same
training code runs on both.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch

from ilkit.errors import IlkitError


def resolve_device(spec: str) -> torch.device:
    """``--device`` -> a torch device: ``auto`` (cuda if available, else cpu), ``cpu``, ``cuda`` or ``cuda:N``.

    Raises a one-line ``IlkitError`` for another name, or for cuda when this machine has no usable CUDA
    device (or no device N).
    """
    spec = spec.strip().lower()
    if spec == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if spec == "cpu":
        return torch.device("cpu")
    if spec == "cuda" or spec.startswith("cuda:"):
        try:
            device = torch.device(spec)
        except RuntimeError:
            raise IlkitError(f"--device {spec!r}: use auto, cpu, cuda or cuda:N") from None
        if not torch.cuda.is_available():
            raise IlkitError(f"--device {spec}: no CUDA device is available here (torch {torch.__version__}); "
                             "use --device cpu or auto")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise IlkitError(f"--device {spec}: this machine has {torch.cuda.device_count()} CUDA device(s), "
                             f"numbered 0..{torch.cuda.device_count() - 1}")
        return device
    raise IlkitError(f"--device {spec!r}: use auto, cpu, cuda or cuda:N")


@contextlib.contextmanager
def autocast(device: torch.device | str, enabled: bool = True) -> Iterator[None]:
    """bf16 autocast on a CUDA device that supports bf16; a no-op on the CPU (and when ``enabled`` is False).

    bf16 keeps fp32's exponent range, so no gradient scaler is needed. Ops that autocast keeps in fp32
    (softmax, group/layer norm, losses) stay fp32; a module's outputs may be bf16 inside the context.
    """
    device = torch.device(device)
    if enabled and device.type == "cuda" and torch.cuda.is_bf16_supported():
        with torch.autocast(device_type="cuda", dtype=torch.bfloat16):
            yield
    else:
        yield
