"""Policies on image observations: every head through the contract on fork's pixel observations, a
pixel run whose loss falls, checkpoints that keep the preprocessing, and the dataset and windows that
carry images (uint8, byte for byte)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.collect import collect
from ilkit.data import Dataset
from ilkit.data.schema import IMAGE, OBS
from ilkit.data.windows import Windows
from ilkit.envs.registry import make_env
from ilkit.errors import IlkitError
from ilkit.policies import HEADS, load_policy
from ilkit.policies.check import check_policy

TOY_KWARGS = {"ar": {"bins": 16, "made_hidden": 32, "d_model": 16, "layers": 1, "n_heads": 2},
              "diffusion": {"hidden": 32, "depth": 1}, "flow": {"hidden": 32, "depth": 1}}
PIXELS = {"obs": "pixels"}


@pytest.fixture(scope="module")
def pixel_demos(tmp_path_factory) -> Dataset:
    root = tmp_path_factory.mktemp("pix") / "fork"
    collect("fork", root, 3, seed=0, env_kwargs=PIXELS)
    return Dataset(root)


@pytest.fixture(scope="module")
def pixel_discrete_demos(tmp_path_factory) -> Dataset:
    root = tmp_path_factory.mktemp("pix") / "fork-discrete"
    collect("fork-discrete", root, 2, seed=0, env_kwargs=PIXELS)
    return Dataset(root)


def test_images_round_trip_through_the_dataset_and_windows(pixel_demos):
    ds = pixel_demos
    assert ds.info.features[IMAGE].dtype == "uint8" and ds.info.features[IMAGE].shape == make_env("fork", **PIXELS).observation_space["image"].shape
    env = make_env("fork", **PIXELS)
    obs, _ = env.reset(seed=ds.episodes[0].seed)
    ep = ds.load_episode(0)
    assert np.array_equal(ep.extra[IMAGE][0], obs["image"]) and np.array_equal(ep.obs[0], obs["state"])  # byte for byte
    steps = ds.load_steps()
    w = Windows(steps, n_obs=2, chunk=3)
    b = w.batch(torch.tensor([0, 5]))
    assert b[IMAGE].dtype == torch.uint8 and b[IMAGE].shape == (2, 2, *ds.info.features[IMAGE].shape)
    assert torch.equal(b[IMAGE][1, 1], torch.from_numpy(steps.images[IMAGE][5])) and torch.equal(b[IMAGE][0, 0], b[IMAGE][0, 1])


@pytest.mark.parametrize("head", list(HEADS))
def test_every_head_passes_the_contract_on_pixels(head, pixel_demos, pixel_discrete_demos, tmp_path):
    discrete = HEADS[head].discrete
    ds = pixel_discrete_demos if discrete else pixel_demos
    policy, _ = train_on_dataset(ds, head, TrainConfig(steps=2, batch_size=8, progress=False), tmp_path / head, chunk=2, n_obs=2,
                                 hidden=16, depth=1, image_features=8, head_kwargs=TOY_KWARGS.get(head, {}))
    env = make_env("fork-discrete" if discrete else "fork", **PIXELS)
    assert "reset clears state" in check_policy(policy, env)
    again = load_policy(tmp_path / head)  # the encoder and its shapes come back from config.json
    assert again.config.images == {IMAGE: list(ds.info.features[IMAGE].shape)}
    check_policy(again, env)


def test_a_pixel_run_learns_and_crops_only_in_training(pixel_demos, tmp_path):
    policy, res = train_on_dataset(pixel_demos, "mse", TrainConfig(steps=60, batch_size=32, lr=3e-3, progress=False), tmp_path / "r",
                                   hidden=32, depth=1, image_features=16, crop=[40, 40])
    assert np.mean(res.losses[-10:]) < 0.5 * np.mean(res.losses[:5])
    steps = pixel_demos.load_steps()
    batch = Windows(steps).batch(torch.arange(4))
    obs = {OBS: batch[OBS], IMAGE: batch[IMAGE]}
    policy.eval()
    assert torch.equal(policy.predict_action_chunk(obs), policy.predict_action_chunk(obs))  # centre crop: deterministic
    policy.train()
    z = policy.read(obs)
    assert not torch.equal(policy.backbone(z), policy.backbone(z))  # random crops
    policy.eval()


def test_a_state_env_cannot_feed_a_pixel_policy(pixel_demos, tmp_path):
    policy, _ = train_on_dataset(pixel_demos, "mse", TrainConfig(steps=1, batch_size=4, progress=False), hidden=16, depth=1, image_features=8)
    with pytest.raises(IlkitError, match="policy expects observations"):
        check_policy(policy, make_env("fork"))
    with pytest.raises(IlkitError, match="reads camera images"):
        policy.predict_action_chunk(torch.zeros(1, 1, 2))
