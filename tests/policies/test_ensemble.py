"""Ensembles: how members combine, their spread, and the on-disk round trip through load_policy."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ilkit.algos import TrainConfig, train_ensemble
from ilkit.collect import collect
from ilkit.data import Dataset
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_policy
from ilkit.policies import Ensemble, load_policy
from tests.policies.test_heads import make_policy


def members(name: str, n: int = 3) -> list[torch.nn.Module]:
    return [make_policy(name, chunk=2, seed=s) for s in range(n)]


def test_mean_combine_is_the_members_mean_and_vote_for_discrete():
    obs = torch.randn(5, 1, 2)
    ms = members("mse")
    ens = Ensemble(ms)
    assert ens.combine == "mean"
    want = torch.stack([m.predict_action_chunk(obs) for m in ms]).mean(0)
    assert torch.allclose(ens.predict_action_chunk(obs), want)
    cat = members("categorical", 3)
    for m in cat:
        m.set_inference(deterministic=True)
    vote = Ensemble(cat, "mean").predict_action_chunk(obs)
    each = torch.stack([m.predict_action_chunk(obs) for m in cat])  # (3, B, k, 1)
    agree = (each == vote.unsqueeze(0)).sum(0)
    most = torch.stack([(each == each[i]).sum(0) for i in range(3)]).max(0).values  # the largest group per element
    assert vote.dtype == torch.long and torch.equal(agree, most), "the vote must be the most common choice"
    assert bool((most >= 2).any()), "the toy should have some majorities"


def test_mixture_draws_come_from_single_members():
    obs = torch.randn(64, 1, 2)
    ms = members("mse")
    ens = Ensemble(ms, "mixture")
    each = torch.stack([m.predict_action_chunk(obs) for m in ms])  # (3, B, k, 1)
    got = ens.predict_action_chunk(obs, generator=torch.Generator().manual_seed(0))
    which = (each == got.unsqueeze(0)).all(dim=(2, 3))  # (3, B): which member each row equals
    assert bool(which.any(0).all()), "every row must be one member's chunk, not a blend"
    assert int(which.any(1).sum()) == 3, "64 rows should draw from all three members"
    draws = ens.sample(obs[:2], 300, generator=torch.Generator().manual_seed(1))  # (2, 300, k, 1)
    assert draws.shape == (2, 300, 2, 1)
    near = lambda a, b: ((a - b).abs() < 1e-5).all(dim=(1, 2))  # batch size changes the last float bits
    from_member = [near(draws[0], each[i, 0]).float().mean().item() for i in range(3)]
    assert all(0.2 < f < 0.47 for f in from_member), from_member


def test_disagreement_is_zero_for_identical_members_and_positive_otherwise():
    obs = torch.randn(4, 1, 2)
    same = Ensemble([make_policy("mse", chunk=2, seed=0) for _ in range(3)])
    assert torch.allclose(same.disagreement(obs), torch.zeros(4))
    assert bool((Ensemble(members("mse")).disagreement(obs) > 0).all())


def test_members_must_match_and_combine_is_checked():
    with pytest.raises(IlkitError, match="must share head"):
        Ensemble([make_policy("mse", chunk=2), make_policy("mse", chunk=1)])
    with pytest.raises(IlkitError, match="combine 'median'"):
        Ensemble(members("mse"), "median")
    assert Ensemble(members("mdn")).combine == "mixture"


def test_train_ensemble_round_trip_and_evaluation(tmp_path):
    data = tmp_path / "demos"
    collect("fork", data, 3, seed=0)
    cfg = TrainConfig(steps=20, batch_size=32, seed=3, progress=False)
    ens, res = train_ensemble(Dataset(data), "mse", cfg, 2, tmp_path / "run", hidden=16, depth=1)
    assert len(res.losses) == 20 and res.seconds > 0
    assert [p.name for p in sorted((tmp_path / "run").iterdir())] == ["config.json", "member-0", "member-1"]
    loaded = load_policy(tmp_path / "run")
    assert isinstance(loaded, Ensemble) and len(loaded) == 2 and loaded.combine == "mean"
    obs = torch.randn(3, 1, *ens.config.obs_shape)
    assert torch.equal(loaded.predict_action_chunk(obs), ens.predict_action_chunk(obs))
    # members are seeds 3 and 4: different weights
    w = [dict(m.named_parameters())["head.out.weight"] for m in loaded.members]
    assert not torch.equal(w[0], w[1])
    report, _ = evaluate_policy(loaded, "fork", 2, seed=50)
    assert report.episodes == 2 and np.isfinite(report.mean_return)


def test_bad_ensemble_config_is_one_line_error(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text('{"ensemble": {"members": []}}')
    with pytest.raises(IlkitError, match="ensemble.members"):
        load_policy(run)
    with pytest.raises(IlkitError, match="--ensemble must be >= 1"):
        train_ensemble(None, "mse", TrainConfig(steps=1), 0)  # type: ignore[arg-type]
