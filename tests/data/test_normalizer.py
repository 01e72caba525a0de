import numpy as np
import pytest
import torch

from ilkit.data import Normalizer
from ilkit.errors import IlkitError


def test_modes_and_exact_round_trip():
    rng = np.random.default_rng(0)
    obs = rng.normal(3.0, 2.0, size=(500, 4)).astype(np.float32)
    obs[:, 3] = 7.0  # a constant dimension must not blow up
    act = rng.uniform(-3, 5, size=(500, 2)).astype(np.float32)
    norm = Normalizer.fit({"obs": obs, "act": act}, {"obs": "mean_std", "act": "min_max"})
    o = norm.normalize("obs", torch.from_numpy(obs))
    a = norm.normalize("act", torch.from_numpy(act))
    assert o[:, :3].mean(0).abs().max() < 1e-4 and (o[:, :3].std(0) - 1).abs().max() < 1e-2
    assert torch.all(o[:, 3] == 0)
    assert a.min() == pytest.approx(-1, abs=1e-6) and a.max() == pytest.approx(1, abs=1e-6)
    torch.testing.assert_close(norm.unnormalize("obs", o), torch.from_numpy(obs), rtol=0, atol=1e-5)
    torch.testing.assert_close(norm.unnormalize("act", a), torch.from_numpy(act), rtol=0, atol=1e-5)


def test_a_constant_dimension_is_not_read_and_comes_back_exactly():
    act = np.zeros((100, 2), np.float32)
    act[:, 0] = np.linspace(-1, 1, 100)  # dim 1 never moves (reach's gripper effort)
    norm = Normalizer.fit({"obs": act + 0.25, "act": act}, {"obs": "mean_std", "act": "min_max"})
    far = torch.tensor([[0.0, 0.9]])
    assert norm.normalize("obs", far)[0, 1] == 0, "an input the data never varied is not read"
    out = norm.unnormalize("act", torch.tensor([[0.3, 0.7], [-2.0, -5.0]]))
    assert torch.all(out[:, 1] == 0.0), "a network's error on a constant output does not reach the env"
    again = Normalizer.from_json(norm.to_json())
    assert torch.equal(again.unnormalize("act", torch.tensor([[0.3, 0.7]])), out[:1])


def test_json_round_trip_is_identical():
    x = np.random.default_rng(1).normal(size=(50, 3)).astype(np.float32)
    norm = Normalizer.fit({"k": x}, {"k": "mean_std"})
    again = Normalizer.from_json(norm.to_json())
    t = torch.from_numpy(x)
    assert torch.equal(norm.normalize("k", t), again.normalize("k", t))


def test_bad_mode_and_missing_key():
    with pytest.raises(IlkitError, match="mode 'zscore'"):
        Normalizer.fit({"k": np.zeros((3, 1))}, {"k": "zscore"})
    norm = Normalizer.fit({"k": np.zeros((3, 1))}, {"k": "identity"})
    with pytest.raises(IlkitError, match="no statistics for 'obs'"):
        norm.normalize("obs", torch.zeros(1, 1))
