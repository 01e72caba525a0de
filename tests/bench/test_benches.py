"""Bench helpers: exponent fits, target verdicts, env filtering, and a smoke run of bench dagger."""

import json

import numpy as np
import pytest

from ilkit.bench.compounding import CompoundingConfig, fit_exponent, geometric_mean, run_compounding
from ilkit.bench.dagger import BenchConfig, labels_to_reach, resolvable, run_bench, verdicts
from ilkit.data import Dataset
from ilkit.errors import IlkitError


def test_fit_exponent_recovers_power_laws():
    T = np.array([25, 50, 100, 200, 400])
    assert fit_exponent(T, 3e-4 * T ** 2) == pytest.approx(2.0)
    assert fit_exponent(T, 0.1 * T) == pytest.approx(1.0)


def test_compounding_rows_use_the_geometric_mean_of_the_repeats(tmp_path):
    cfg = CompoundingConfig(horizons=(8, 16), episodes=2, init_demos=1, rounds=1, per_round=1, steps=10, hidden=8, depth=1,
                            eval_episodes=2, seeds=2)
    res = run_compounding(cfg, tmp_path)
    assert [(r["method"], r["horizon"]) for r in res["rows"]] == [("bc", 8), ("dagger", 8), ("bc", 16), ("dagger", 16)]
    for r in res["rows"]:
        assert len(r["cost_per_seed"]) == 2 and r["cost"] == pytest.approx(geometric_mean(r["cost_per_seed"]))
    assert res["rows"][0]["expert_labels"] == res["rows"][1]["expert_labels"] == 16  # labels matched: 2 episodes x T
    assert len(res["exponents_per_seed"]["bc"]) == 2 and res["noise"] == 0.3
    assert geometric_mean([1e-2, 1e2]) == pytest.approx(1.0)


def row(method, sampler, labels, success):
    return {"env": "e", "method": method, "sampler": sampler, "expert_labels": labels, "success_rate": success,
            "mean_return": success, "expert_success_rate": 1.0, "expert_mean_return": 1.0}


def test_verdicts_compare_labels_to_reach_95_percent():
    rows = [row("bc", "uniform", n, s) for n, s in ((100, 0.5), (200, 0.8), (400, 0.96))]
    rows += [row("dagger", "uniform", 100, 0.6), row("dagger", "uniform", 200, 0.97)]  # 200 <= 400/2: pass
    rows += [row("dagger", "balanced:0.5", 300, 0.99)]  # 300 > 200: fail
    rows += [row("hg-dagger", s, 150, 0.5) for s in ("uniform", "balanced:0.5")]  # never: fail
    assert labels_to_reach([r for r in rows if r["method"] == "bc"], True) == 400
    got = {(v["method"], v["sampler"]): v["pass"] for v in verdicts(rows)}
    assert got == {("dagger", "uniform"): True, ("dagger", "balanced:0.5"): False,
                   ("hg-dagger", "uniform"): False, ("hg-dagger", "balanced:0.5"): False}


def test_unresolvable_envs_are_skipped():
    assert resolvable("fork") and not resolvable("no-such-env") and not resolvable("CartPole-v1")  # no expert


def test_bench_dagger_quick_rows_have_the_issue_keys(tmp_path):
    cfg = BenchConfig.quick()
    cfg.env_kwargs = {"horizon": 10}
    rows, verdict, skipped = run_bench(["track", "no-such-env"], cfg, tmp_path)
    assert skipped == ["no-such-env"] and len(verdict) == 4
    keys = {"env", "method", "sampler", "expert_labels", "success_rate", "mean_return", "expert_success_rate", "expert_mean_return"}
    assert all(keys <= set(r) for r in rows)
    assert {(r["method"], r["sampler"]) for r in rows} == {("bc", "uniform"), ("dagger", "uniform"), ("dagger", "balanced:0.5"),
                                                            ("hg-dagger", "uniform"), ("hg-dagger", "balanced:0.5")}
    assert all(r["expert_success_rate"] == 1.0 for r in rows)


def test_bench_dagger_methods_rollout_cap_and_beta(tmp_path):
    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.rollout_steps, cfg.beta = {"horizon": 10}, ("dagger",), 4, "constant:0.5"
    rows, verdict, _ = run_bench(["track"], cfg, tmp_path)
    assert {r["method"] for r in rows} == {"bc", "dagger"} and [v["method"] for v in verdict] == ["dagger"] * 2
    run = tmp_path / "track" / "dagger-uniform"
    assert {m.length for m in Dataset(run / "rollouts").episodes} == {4}  # cut at --rollout-steps; the horizon is 10
    assert json.loads((run / "dagger.json").read_text())["beta"] == "constant:0.5"
    assert [json.loads(x)["beta"] for x in (run / "rounds.jsonl").read_text().splitlines()] == [None, 0.5]
    for bad in (dict(methods=("bc",)), dict(methods=()), dict(rollout_steps=0), dict(beta="constant:2")):
        with pytest.raises(IlkitError, match="--methods|--rollout-steps|--beta"):
            BenchConfig(**bad)

