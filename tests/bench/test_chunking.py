"""``ilkit bench chunking``: its measures, its env selection, and a tiny end-to-end run."""

import json
import sys

import numpy as np
import pytest

from ilkit.bench import chunking
from ilkit.bench.chunking import ChunkingConfig, brittleness_checks, default_envs, perturb_levels, smoothness
from ilkit.envs import registry
from ilkit.errors import IlkitError


def test_smoothness_is_mean_absolute_step_change_within_episodes():
    a = np.array([[0.0], [1.0], [3.0]])  # |1| + |2| -> 1.5
    b = np.array([[10.0], [10.0]])  # 0; the jump from a to b is between episodes and does not count
    assert smoothness([a, b]) == pytest.approx((1 + 2 + 0) / 3)
    assert smoothness([np.array([[0.0, 0.0], [1.0, 3.0]])]) == pytest.approx(2.0)  # mean over dims


def test_perturb_levels_only_for_envs_with_the_disturbance_option():
    assert perturb_levels("fork", (0.0, 0.5)) == [0.0, 0.5]  # gust, the default
    assert perturb_levels("fork", (0.0, 0.5), "perturb") == [0.0, 0.5]
    assert perturb_levels("fork", (0.0, 0.5), "nope") == [0.0]
    assert perturb_levels("CartPole-v1", (0.0, 0.5)) == [0.0]
    assert ChunkingConfig().disturbance == "gust"


def test_default_envs_include_metaworld_only_when_it_resolves(monkeypatch):
    assert default_envs()[0] == "fork"
    if not any(p.startswith("metaworld") for p in registry.PREFIXES):
        assert "metaworld/reach-v3" not in default_envs()
    fake = registry.EnvSpec("reach-v3", registry.ENVS["fork"].make, registry.ENVS["fork"].expert)
    monkeypatch.setitem(registry.PREFIXES, "metaworld/", lambda task: fake)
    assert default_envs() == ("fork", "metaworld/reach-v3")


def test_brittleness_check_compares_drops_under_perturbation():
    def row(p, ex, s):
        return {"env": "fork", "perturb": p, "chunk": 8, "executor": ex, "success_rate": s}

    rows = [row(0.0, "open-loop", 0.9), row(1.0, "open-loop", 0.5), row(0.0, "receding:1", 0.8), row(1.0, "receding:1", 0.2),
            row(0.0, "receding:k/2", 0.9), row(1.0, "receding:k/2", 0.8)]
    (c,) = brittleness_checks(rows)
    assert c["drops"] == pytest.approx({"open-loop": 0.4, "receding:1": 0.6, "receding:k/2": 0.1})
    assert c["pass"]  # receding:k/2 recovers better than open loop, even though receding:1 does not
    rows[5]["success_rate"] = 0.4
    assert not brittleness_checks(rows)[0]["pass"]


@pytest.mark.parametrize("kwargs, message", [
    ({"policy": "nope"}, "--policy 'nope' is not a head"),
    ({"perturb": (1.5,)}, "--perturb values are probabilities"),
    ({"executors": ("receding:9",), "chunks": (4,)}, "receding:9 needs 1 <= M <= chunk"),
    ({"chunks": (0,)}, "--chunks must be integers >= 1"),
    ({"disturbance": "gust=1"}, "not an env option name"),
])
def test_config_validation(kwargs, message):
    with pytest.raises(IlkitError, match=message):
        ChunkingConfig(**kwargs)


def test_bench_chunking_cli_tiny(tmp_path, monkeypatch, capsys):
    from ilkit.cli import main

    monkeypatch.setattr(sys, "argv", ["ilkit", "bench", "chunking", "--envs", "fork", "--perturb", "0,1", "--chunks", "1,4",
                                      "--executors", "open-loop,receding:1,ensemble:0.01", "--demos", "3", "--steps", "5",
                                      "--episodes", "2", "--out", str(tmp_path), "--json"])
    with pytest.raises(SystemExit) as e:
        main()
    out = capsys.readouterr().out
    assert e.value.code in (0, None)
    obj = json.loads(out.strip().splitlines()[-1])
    assert obj["bench"] == "chunking" and len(obj["rows"]) == 2 * 2 * 3
    assert set(obj["rows"][0]) == set(chunking.COLUMNS)
    k4 = {(r["perturb"], r["executor"]): r for r in obj["rows"] if r["chunk"] == 4}
    assert k4[(0.0, "open-loop")]["queries_per_episode"] < k4[(0.0, "receding:1")]["queries_per_episode"]
    assert (tmp_path / "chunking.png").stat().st_size > 0
    assert len(obj["checks"]) == 1 and obj["checks"][0]["chunk"] == 4
