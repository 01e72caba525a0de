"""Synthetic operators record an expert through each interface, through the recorder's session, and the
interface shows in the data: keys quantize, latency delays, a dragged hand is smooth."""

from __future__ import annotations

import numpy as np
import pytest

from ilkit.bench.interfaces import action_jerk
from ilkit.collect.operators import MODE_OF, OPERATORS, OperatorModel, record_with_operator
from ilkit.data import Dataset
from ilkit.errors import IlkitError


@pytest.mark.parametrize("interface", list(MODE_OF))
def test_every_interface_records_successful_fork_demos(tmp_path, interface):
    s = record_with_operator("fork", tmp_path / interface, interface, 3, seed=0)
    ds = Dataset(tmp_path / interface)
    assert s.saved == 3 and len(ds) == 3 and all(m.success for m in ds.episodes)
    m = ds.episodes[0]
    mode, device = MODE_OF[interface]
    assert m.source == "expert" and m.tags["mode"] == mode and m.tags["device"] == device
    assert m.interface == (device if mode == "teleop" else mode) and m.tags["operator"] == f"model:{interface}"
    assert m.tags["latency_steps"] == OPERATORS[interface].latency_steps(10.0)
    assert len({e.seed for e in ds.episodes}) == 3  # failures move on to new seeds, never repeat one


def test_keyboard_quantizes_and_the_gain_is_turned_up(tmp_path):
    record_with_operator("fork", tmp_path / "k", "keyboard", 2)
    steer = np.concatenate([e.action[:, 0] for e in Dataset(tmp_path / "k").iter_episodes()])
    assert set(np.round(steer, 4)) <= {-1.0, 0.0, 1.0} and (steer != 0).any()


def test_latency_delays_the_response(tmp_path):
    quick = OperatorModel("keyboard", latency_s=0.0, noise=0.0)
    slow = OperatorModel("keyboard", latency_s=0.5, noise=0.0)
    record_with_operator("fork", tmp_path / "q", "keyboard", 1, model=quick)
    record_with_operator("fork", tmp_path / "s", "keyboard", 1, model=slow)
    first = [int(np.flatnonzero(Dataset(tmp_path / d).load_episode(0).action[:, 0] != 0)[0]) for d in ("q", "s")]
    assert 4 <= first[1] - first[0] <= 5  # 0.5 s at fork's 10 steps a second (the expert ramps up over a step)


def test_a_smoother_hand_records_smoother_actions(tmp_path):
    pytest.importorskip("metaworld")
    jerks = []
    for smoothing in (1.0, 0.25):  # Meta-World's action is the hand's motion: a smoother drag is a smoother action
        model = OperatorModel("kinesthetic", latency_s=0.1, noise=1.0, smoothing=smoothing)
        record_with_operator("metaworld/reach-v3", tmp_path / str(smoothing), "kinesthetic", 2, model=model)
        jerks.append(action_jerk([e.action for e in Dataset(tmp_path / str(smoothing)).iter_episodes()]))
    assert jerks[1] < 0.7 * jerks[0]


def test_an_env_without_expert_or_pointer_model_is_one_line(tmp_path):
    with pytest.raises(IlkitError, match="interface 'voice'"):
        record_with_operator("fork", tmp_path / "v", "voice", 1)
    with pytest.raises(IlkitError, match="'CartPole-v1' has no teleop mapping"):  # nor a scripted expert
        record_with_operator("CartPole-v1", tmp_path / "p", "mouse", 1)
