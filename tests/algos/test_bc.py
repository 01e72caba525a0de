import numpy as np
import pytest
import torch

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.algos.bc import lr_factor
from ilkit.errors import IlkitError
from ilkit.policies import load_policy


def test_loss_decreases_and_metrics_are_logged(fork_dataset, tmp_path):
    _, res = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=150, batch_size=64, progress=False, log_every=10),
                              tmp_path / "run", hidden=64, depth=1)
    assert np.mean(res.losses[-20:]) < 0.5 * np.mean(res.losses[:5])
    lines = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    assert lines[0].startswith("step,loss,lr,samples_per_s") and len(lines) == 1 + 16


def test_checkpoint_round_trip_gives_identical_actions(fork_dataset, tmp_path):
    policy, _ = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=20, batch_size=32, progress=False, ema=0.9),
                                 tmp_path / "run", chunk=3, n_obs=2, hidden=32, depth=1)
    again = load_policy(tmp_path / "run")
    obs = torch.randn(5, 2, 6)
    assert torch.equal(policy.predict_action_chunk(obs), again.predict_action_chunk(obs))
    assert again.config == policy.config
    assert again.normalizer.to_json() == policy.normalizer.to_json()


def test_training_is_seeded(fork_dataset):
    cfg = TrainConfig(steps=10, batch_size=16, progress=False, seed=3)
    a, _ = train_on_dataset(fork_dataset, "mse", cfg, hidden=16, depth=1)
    b, _ = train_on_dataset(fork_dataset, "mse", cfg, hidden=16, depth=1)
    obs = torch.randn(4, 1, 6)
    assert torch.equal(a.predict_action_chunk(obs), b.predict_action_chunk(obs))


def test_schedule_warms_up_then_decays():
    assert lr_factor(0, 10, 100) == pytest.approx(0.1)
    assert lr_factor(9, 10, 100) == pytest.approx(1.0)
    assert lr_factor(55, 10, 100) == pytest.approx(0.5)
    assert lr_factor(100, 10, 100) == pytest.approx(0.0)


def test_bad_config_and_mismatched_checkpoint(fork_dataset, tmp_path):
    with pytest.raises(IlkitError, match="ema must be in"):
        TrainConfig(ema=1.5)
    with pytest.raises(IlkitError, match="unknown policy 'nope'"):
        train_on_dataset(fork_dataset, "nope", TrainConfig(steps=1, progress=False))
    train_on_dataset(fork_dataset, "mse", TrainConfig(steps=1, progress=False), tmp_path / "r", hidden=8, depth=1)
    import json

    cfg = json.loads((tmp_path / "r" / "config.json").read_text())
    cfg["policy"]["hidden"] = 9
    (tmp_path / "r" / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(IlkitError, match="does not match config.json"):
        load_policy(tmp_path / "r")


def test_checkpoint_on_a_mismatched_env_is_one_line(fork_dataset, tmp_path):
    from ilkit.envs import make_env
    from ilkit.policies.checkpoint import check_env_compatible

    policy, _ = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=1, progress=False), tmp_path / "r", hidden=8, depth=1)
    check_env_compatible(load_policy(tmp_path / "r"), make_env("fork"), "fork")  # the training env is fine
    with pytest.raises(IlkitError, match=r"on fork-discrete: policy has continuous actions but the env has Discrete\(5\)") as err:
        check_env_compatible(policy, make_env("fork-discrete"), "on fork-discrete")
    assert "\n" not in str(err.value)
    with pytest.raises(IlkitError, match=r"on track: policy expects observations of shape \(6,\) but the env gives \(2,\)"):
        check_env_compatible(policy, make_env("track"), "on track")


def test_obs_noise_perturbs_normalized_observations_only_when_asked(fork_dataset):
    from ilkit.data.schema import ACTION, ACTION_IS_PAD, OBS

    policy, _ = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=1, progress=False), hidden=16, depth=1)
    batch = {OBS: torch.randn(8, 1, 6), ACTION: torch.rand(8, 1, 1) * 2 - 1, ACTION_IS_PAD: torch.zeros(8, 1, dtype=torch.bool)}
    clean = [policy.compute_loss(batch)[0].item() for _ in range(2)]
    noisy = [policy.compute_loss(batch, obs_noise=1.0)[0].item() for _ in range(2)]
    assert clean[0] == clean[1] and noisy[0] != noisy[1] and noisy[0] != clean[0]
    with pytest.raises(IlkitError, match="obs_noise must be >= 0"):
        TrainConfig(obs_noise=-0.1)
