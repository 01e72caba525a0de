"""``train.device``: ``auto`` trains on the CPU here (CUDA with bf16 autocast where present); bad names are one line."""

import pytest
import torch

import ilkit
from ilkit.algos.bc import TrainConfig
from ilkit.errors import IlkitError


def test_auto_trains_on_this_machine_and_saves_a_cpu_policy(tmp_path):
    demos = ilkit.collect.ensure_demos("fork", tmp_path / "demos", 2)
    cpu, _ = ilkit.train(demos, policy="mse", steps=5, batch_size=16, progress=False)
    auto, _ = ilkit.train(demos, policy="mse", steps=5, batch_size=16, progress=False, device="auto")
    assert all(p.device.type == "cpu" for p in auto.parameters())
    if not torch.cuda.is_available():  # auto is the CPU here: the same run, bitwise
        assert all(torch.equal(a, b) for a, b in zip(cpu.state_dict().values(), auto.state_dict().values()))


@pytest.mark.parametrize("name, message", [("tpu", "use auto, cpu, cuda or cuda:N"), ("cuda:99", "cuda")])
def test_bad_device_is_one_line(name, message):
    if name.startswith("cuda") and torch.cuda.device_count() > 99:
        pytest.skip("a machine with 100 GPUs")
    with pytest.raises(IlkitError) as e:
        TrainConfig(device=name)
    assert message in str(e.value) and "\n" not in str(e.value)
