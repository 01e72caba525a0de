"""What a bench ran on: ``python benchmarks/machine.py > MACHINE.json`` beside a bench's ``--json`` output.

Training is bitwise reproducible for a given seed only at the same number of torch threads (on the
2-core machine of docs/BENCHMARKS.md a policy trained on 1 thread and on 2 has different weights,
while rollouts of one policy are the same) and, we expect, with the same CPU kernels. So a bench's
rows can be expected to match a rerun's to the digit only where these fields match. Run it with the
bench's own environment (``OMP_NUM_THREADS`` included).
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any

import torch


def cpu_model(info: Path = Path("/proc/cpuinfo")) -> str:
    """The CPU's model name with its family and model numbers (Linux ``/proc/cpuinfo``: a VM may name
    only the vendor's line, e.g. "AMD EPYC (family 25, model 1)"), else what ``platform`` says."""
    fields: dict[str, str] = {}
    if info.is_file():
        for line in info.read_text(errors="replace").splitlines():
            if not line.strip():
                break  # the first processor's block
            key, _, value = line.partition(":")
            fields.setdefault(key.strip(), value.strip())
    name = fields.get("model name")
    if not name:
        return platform.processor() or platform.machine()
    numbers = [f"{label} {fields[key]}" for key, label in (("cpu family", "family"), ("model", "model")) if fields.get(key)]
    return f"{name} ({', '.join(numbers)})" if numbers else name


def machine() -> dict[str, Any]:
    """``{"cpu", "cpu_capability", "cores", "torch", "torch_threads", "omp_num_threads"}`` of this process
    (``--jobs`` workers inherit ``OMP_NUM_THREADS``, so they train on that many threads)."""
    return {"cpu": cpu_model(), "cpu_capability": torch.backends.cpu.get_cpu_capability(), "cores": os.cpu_count(),
            "torch": torch.__version__, "torch_threads": torch.get_num_threads(),
            "omp_num_threads": os.environ.get("OMP_NUM_THREADS")}


if __name__ == "__main__":
    print(json.dumps(machine()))
