"""Every head in the registry through the same tests: multimodality, chunk shapes, padding, save/load.

A new head added to HEADS is picked up by every parametrized test here automatically.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ilkit.data.normalizer import Normalizer
from ilkit.data.schema import ACTION, ACTION_IS_PAD, OBS
from ilkit.errors import IlkitError
from ilkit.policies import HEADS, PolicyConfig, build_policy, load_policy, save_policy

UNIMODAL = {"mse", "gaussian"}  # heads that cannot represent two modes: the tests assert their collapse
CHOICES = 3  # discrete toy: choices 0 and 2 are the modes, 1 is "the average"
# Small, fast settings per head for the toy problems (the defaults are sized for real tasks).
TOY_KWARGS = {
    "ar": {"bins": 32, "made_hidden": 64, "d_model": 32, "layers": 1, "n_heads": 2},
    "diffusion": {"hidden": 64, "depth": 2},
    "flow": {"hidden": 64, "depth": 2},
}


def make_policy(name: str, chunk: int = 1, action_dim: int = 1, seed: int = 0) -> torch.nn.Module:
    torch.manual_seed(seed)
    discrete = HEADS[name].discrete
    cfg = PolicyConfig(head=name, obs_shape=(2,), action_dim=action_dim, action_choices=CHOICES if discrete else None,
                       chunk=chunk, hidden=32, depth=1, head_kwargs=TOY_KWARGS.get(name, {}))
    norm = Normalizer({OBS: ("identity", np.zeros(2), np.ones(2)),
                       ACTION: ("identity", np.zeros(action_dim), np.ones(action_dim))})
    return build_policy(cfg, norm)


def bimodal_batch(name: str, B: int, gen: torch.Generator, chunk: int = 1) -> dict[str, torch.Tensor]:
    """The same state every time; the action is one of two modes (whole chunk), 50/50."""
    side = torch.randint(0, 2, (B, 1, 1), generator=gen)
    if HEADS[name].discrete:
        action = (2 * side).expand(B, chunk, 1).long()
    else:
        action = (2.0 * side - 1.0).expand(B, chunk, 1)
    return {OBS: torch.zeros(B, 1, 2), ACTION: action, ACTION_IS_PAD: torch.zeros(B, chunk, dtype=torch.bool)}


def train_toy(name: str, steps: int = 300, chunk: int = 1) -> tuple[torch.nn.Module, list[float]]:
    policy = make_policy(name, chunk)
    gen = torch.Generator().manual_seed(1)
    opt = torch.optim.Adam(policy.parameters(), lr=3e-3)
    losses = []
    for _ in range(steps):
        loss, _ = policy.compute_loss(bimodal_batch(name, 128, gen, chunk))
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    policy.eval()
    return policy, losses


@pytest.mark.parametrize("name", list(HEADS))
def test_bimodal_toy(name):
    policy, losses = train_toy(name)
    assert np.mean(losses[-30:]) < np.mean(losses[:10]), "loss did not decrease"
    s = policy.sample(torch.zeros(1, 1, 2), 1000, generator=torch.Generator().manual_seed(0))
    assert s.shape == (1, 1000, 1, 1)
    a = s.flatten().double().numpy()
    if HEADS[name].discrete:
        low, high, mid = np.mean(a == 0), np.mean(a == 2), np.mean(a == 1)
    else:
        low, high, mid = np.mean(np.abs(a + 1) < 0.5), np.mean(np.abs(a - 1) < 0.5), np.mean(np.abs(a) < 0.25)
    if name in UNIMODAL:
        # collapse: the point estimate sits between the modes, and samples land there
        centre = policy.predict_action_chunk(torch.zeros(1, 1, 2)).flatten() if name == "mse" else torch.tensor([a.mean()])
        assert abs(float(centre[0])) < 0.25, centre
        assert mid >= 0.10, (low, high, mid)
    else:
        assert 0.3 <= low <= 0.7 and 0.3 <= high <= 0.7, (low, high, mid)
        assert mid < 0.10, (low, high, mid)


@pytest.mark.parametrize("name", list(HEADS))
def test_chunk_shapes(name):
    policy = make_policy(name, chunk=4, action_dim=2 if not HEADS[name].discrete else 1)
    obs = torch.randn(3, 1, 2)
    Da = policy.config.action_dim
    assert policy.predict_action_chunk(obs).shape == (3, 4, Da)
    assert policy.sample(obs, 5).shape == (3, 5, 4, Da)
    if HEADS[name].discrete:
        assert policy.sample(obs, 5).dtype == torch.long


@pytest.mark.parametrize("name", list(HEADS))
def test_padding_mask_is_respected(name):
    policy = make_policy(name, chunk=4)
    batch = bimodal_batch(name, 16, torch.Generator().manual_seed(0), chunk=4)
    batch[ACTION_IS_PAD][:, 2:] = True  # the last two steps of every window are padding
    changed = {**batch, ACTION: batch[ACTION].clone()}
    changed[ACTION][:, 2:] = 0 if HEADS[name].discrete else 0.37  # different values in padded steps only

    def loss(b):
        torch.manual_seed(5)  # diffusion/flow draw noise and times inside the loss
        return policy.compute_loss(b)[0].item()

    assert loss(changed) == pytest.approx(loss(batch), abs=1e-6)
    real = {**batch, ACTION: batch[ACTION].clone()}
    real[ACTION][:, 0] = 1 if HEADS[name].discrete else 0.37  # a real step: the loss must notice
    assert loss(real) != pytest.approx(loss(batch), abs=1e-6)


@pytest.mark.parametrize("name", list(HEADS))
def test_save_load_gives_identical_samples(name, tmp_path):
    policy, _ = train_toy(name, steps=5, chunk=2)
    save_policy(policy, tmp_path / "run")
    again = load_policy(tmp_path / "run")
    obs = torch.randn(2, 1, 2)
    a = policy.sample(obs, 7, generator=torch.Generator().manual_seed(3))
    b = again.sample(obs, 7, generator=torch.Generator().manual_seed(3))
    assert torch.equal(a, b)
    c = again.predict_action_chunk(obs, generator=torch.Generator().manual_seed(4))
    assert torch.equal(c, policy.predict_action_chunk(obs, generator=torch.Generator().manual_seed(4)))


@pytest.mark.parametrize("name", list(HEADS))
def test_inference_options(name):
    policy = make_policy(name, chunk=2)
    obs = torch.randn(4, 1, 2)
    head = HEADS[name]
    if head.has_mode:
        policy.set_inference(deterministic=True)
        a = policy.predict_action_chunk(obs, generator=torch.Generator().manual_seed(0))
        b = policy.predict_action_chunk(obs, generator=torch.Generator().manual_seed(1))
        assert torch.equal(a, b), "deterministic predictions must not depend on the seed"
    else:
        with pytest.raises(IlkitError, match="no mean or mode"):
            policy.set_inference(deterministic=True)
    if head.has_steps:
        policy.set_inference(steps=3)
        assert policy.head.inference_steps == 3
        with pytest.raises(IlkitError, match=">= 1"):
            policy.set_inference(steps=0)
    else:
        with pytest.raises(IlkitError, match="no sampling steps"):
            policy.set_inference(steps=3)
    if head.has_temperature:
        policy.set_inference(deterministic=True)
        mode = policy.predict_action_chunk(obs)
        policy.set_inference(deterministic=False, temperature=1e-4)  # a near-zero temperature draws the mode
        for seed in (0, 1):
            assert torch.equal(policy.predict_action_chunk(obs, generator=torch.Generator().manual_seed(seed)), mode)
        with pytest.raises(IlkitError, match="> 0"):
            policy.set_inference(temperature=0.0)
    else:
        with pytest.raises(IlkitError, match="no softmax temperature"):
            policy.set_inference(temperature=0.5)


def test_bad_head_option_is_one_line_error():
    with pytest.raises(IlkitError, match="components=0"):
        HEADS["mdn"](8, 1, 1, components=0)
    cfg = PolicyConfig(head="flow", head_kwargs={"nope": 1})
    with pytest.raises(IlkitError, match="bad head option"):
        build_policy(cfg, Normalizer({}))
