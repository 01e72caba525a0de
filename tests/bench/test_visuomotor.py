"""``ilkit bench visuomotor``: rows per condition x head, shared demos, eval options, resumption, config errors."""

import json

import pytest

from ilkit.bench import visuomotor
from ilkit.bench.visuomotor import Condition, VisuomotorConfig, render_text, run_visuomotor
from ilkit.config import from_dict
from ilkit.errors import IlkitError


def tiny(tmp_path, **more):
    data = {"env": "fork", "demos": 2, "heads": ["mse"], "episodes": 2, "num_envs": 2, "out": str(tmp_path / "run"),
            "conditions": [{"name": "clean", "demo_env_kwargs": {"obs": "pixels", "image_size": 32}},
                           {"name": "hand", "demo_env_kwargs": {"obs": "pixels", "image_size": 32, "person": "hand"},
                            "eval_env_kwargs": {"obs": "pixels", "image_size": 32}, "policy": {"crop": [30, 12]}, "train": {"steps": 3}}],
            "policy": {"chunk": 2, "hidden": 16, "depth": 1, "image_features": 4},
            "train": {"steps": 2, "batch_size": 4, "progress": False}, **more}
    return from_dict(VisuomotorConfig, data, "test")


def test_rows_demos_and_resumption(tmp_path, monkeypatch):
    cfg = tiny(tmp_path)
    rows = run_visuomotor(cfg, log=None)
    assert [(r["condition"], r["policy"]) for r in rows] == [("-", "expert"), ("clean", "mse"), ("hand", "mse")]
    assert rows[0]["success_rate"] == 1.0 and all(r["demos"] == 2 for r in rows[1:])
    assert all(r["collision_rate"] is not None and r["final_coverage"] is None for r in rows)
    out = tmp_path / "run"
    assert sorted(p.name for p in out.glob("demos-*")) == ["demos-image_size=32,obs=pixels",
                                                          "demos-image_size=32,obs=pixels,person=hand"]
    hand = json.loads((out / "run-hand-mse" / "config.json").read_text())
    assert hand["dataset"]["env_kwargs"]["person"] == "hand" and hand["policy"]["crop"] == [30, 12]
    assert cfg.train_config(cfg.conditions[1]).steps == 3 and cfg.train_config(cfg.conditions[0]).steps == 2
    text = render_text(rows, cfg)
    assert "hand: demos" in text and "eval {'obs': 'pixels', 'image_size': 32}" in text

    def fail(*a, **k):
        raise AssertionError("a finished row was trained again")

    monkeypatch.setattr(visuomotor, "train_on_dataset", fail)
    assert run_visuomotor(cfg, log=None) == rows  # same config: the rows on disk are kept
    cfg.heads = []  # fewer heads: the others' rows are dropped, none retrained
    assert [r["policy"] for r in run_visuomotor(cfg, log=None)] == ["expert"]


@pytest.mark.parametrize("change, message", [
    ({"heads": ["nope"]}, "unknown policy 'nope'"),
    ({"conditions": [{"name": "a"}, {"name": "a"}]}, "condition names must differ"),
    ({"demos": 0}, "demos, episodes and num_envs must be >= 1"),
    ({"env": "nowhere"}, "unknown env 'nowhere'"),
    ({"conditions": [{"name": "a", "policy": {"chunk": 0}}]}, "condition 'a' policy"),
    ({"conditions": [{"name": "a", "train": {"stepz": 1}}]}, "condition 'a' train: unknown setting stepz"),
])
def test_config_errors_are_one_line(tmp_path, change, message):
    with pytest.raises(IlkitError) as e:
        tiny(tmp_path, **change)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_condition_eval_options_default_to_the_demos():
    assert Condition("c", {"obs": "pixels"}).eval_kwargs == {"obs": "pixels"}
    assert Condition("c", {"obs": "pixels", "person": "hand"}, {"obs": "pixels"}).eval_kwargs == {"obs": "pixels"}
