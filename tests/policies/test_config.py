"""PolicyConfig checks and the observation dimensions a policy reads (``--obs-dims``)."""

import numpy as np
import pytest
import torch

from ilkit.data.normalizer import Normalizer
from ilkit.data.schema import ACTION, OBS
from ilkit.errors import IlkitError
from ilkit.policies import HEADS, PolicyConfig, build_policy, load_policy, save_policy
from ilkit.policies.config import parse_obs_dims


def test_parse_obs_dims():
    assert parse_obs_dims("3,7:10, 12") == [3, 7, 8, 9, 12] and parse_obs_dims(None) is None
    with pytest.raises(IlkitError, match="--obs-dims '3,x': 'x' is not an index"):
        parse_obs_dims("3,x")


@pytest.mark.parametrize("dims, shape", [([], (5,)), ([0, 5], (5,)), ([1, 1], (5,)), ([-1], (5,)), ([0], (2, 3))])
def test_bad_obs_dims_are_one_line(dims, shape):
    with pytest.raises(IlkitError, match="obs_dims"):
        PolicyConfig(obs_shape=shape, obs_dims=dims)


@pytest.mark.parametrize("name", list(HEADS))
def test_a_policy_reads_only_its_obs_dims(name, tmp_path):
    torch.manual_seed(0)
    discrete = HEADS[name].discrete
    cfg = PolicyConfig(head=name, obs_shape=(5,), action_dim=1, action_choices=3 if discrete else None, n_obs=2,
                       hidden=16, depth=1, obs_dims=[4, 1])
    norm = Normalizer({OBS: ("mean_std", np.zeros(5), np.ones(5)), ACTION: ("identity", np.zeros(1), np.ones(1))})
    policy = build_policy(cfg, norm).eval()
    assert cfg.obs_size == 2 and policy.read(torch.zeros(3, 2, 5)).shape == (3, 2, 2)
    obs = torch.randn(3, 2, 5)
    moved = obs.clone()
    moved[..., [0, 2, 3]] += 100.0  # dimensions the policy does not read
    gen = lambda: torch.Generator().manual_seed(1)  # noqa: E731
    a = policy.predict_action_chunk(obs, generator=gen())
    assert torch.equal(a, policy.predict_action_chunk(moved, generator=gen()))
    moved[..., 4] += 1.0
    assert not torch.equal(policy.read(obs), policy.read(moved))
    save_policy(policy, tmp_path / "run")
    again = load_policy(tmp_path / "run")
    assert again.config.obs_dims == [4, 1]
    assert torch.equal(again.predict_action_chunk(obs, generator=gen()), a)


def _saved_policy(tmp_path):
    cfg = PolicyConfig(head="mse", obs_shape=(3,), action_dim=1, hidden=8, depth=1)
    norm = Normalizer.fit({OBS: np.random.default_rng(0).normal(size=(20, 3)), ACTION: np.random.default_rng(1).uniform(-1, 1, (20, 1))},
                          {OBS: "mean_std", ACTION: "min_max"})
    save_policy(build_policy(cfg, norm), tmp_path / "run")
    return tmp_path / "run"


@pytest.mark.parametrize("damage, message", [
    (lambda w: w.write_bytes(w.read_bytes()[:100]), "is not a readable safetensors file"),
    (lambda w: w.write_text("garbage"), "is not a readable safetensors file"),
])
def test_a_damaged_weights_file_is_one_line(tmp_path, damage, message):
    run = _saved_policy(tmp_path)
    damage(run / "model.safetensors")
    with pytest.raises(IlkitError, match=message):
        load_policy(run)


def test_weights_of_another_shape_name_the_mismatch(tmp_path):
    import json

    run = _saved_policy(tmp_path)
    cfg = json.loads((run / "config.json").read_text())
    cfg["policy"]["hidden"] = 4
    (run / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(IlkitError, match="does not match config.json \\(size mismatch for backbone"):
        load_policy(run)


@pytest.mark.parametrize("members", [["."], [".."], ["/tmp"]])
def test_ensemble_members_must_be_subdirectories_of_the_run(tmp_path, members):
    import json

    run = _saved_policy(tmp_path)
    cfg = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**cfg, "ensemble": {"members": members}}))
    with pytest.raises(IlkitError, match="must name subdirectories of the run"):
        load_policy(run)


@pytest.mark.parametrize("change, message", [
    (lambda c: c["normalizer"][OBS].update(shift=[0.0, 0.0]), "shift and scale need one shape"),
    (lambda c: c["normalizer"][OBS].update(scale=[1.0, -1.0, 1.0]), "scale >= 0"),
    (lambda c: c["normalizer"][OBS].update(shift=[0.0, "x", 0.0]), "normalizer in config.json is malformed"),
    (lambda c: c["normalizer"][OBS].update(shift=[0.0, 0.0], scale=[1.0, 1.0]), "normalizer 'observation.state' has shape \\(2,\\)"),
])
def test_a_damaged_normalizer_is_one_line(tmp_path, change, message):
    import json

    run = _saved_policy(tmp_path)
    cfg = json.loads((run / "config.json").read_text())
    change(cfg)
    (run / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(IlkitError, match=message):
        load_policy(run)


def test_nan_weights_are_refused(tmp_path):
    from safetensors.torch import load_file, save_file

    run = _saved_policy(tmp_path)
    state = load_file(str(run / "model.safetensors"))
    next(v for v in state.values() if v.is_floating_point())[0] = float("nan")
    save_file(state, str(run / "model.safetensors"))
    with pytest.raises(IlkitError, match="NaN or inf weights"):
        load_policy(run)
