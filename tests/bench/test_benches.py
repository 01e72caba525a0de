"""Bench helpers: exponent fits, env filtering, and smoke runs of bench compounding and bench dagger."""

import json
import os
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from ilkit.algos.dagger.loop import DaggerRun
from ilkit.bench.compounding import CompoundingConfig, fit_exponent, geometric_mean, run_compounding
from ilkit.bench.dagger import REPEAT_STRIDE, BenchConfig, each_figure, resolvable, run_bench, save_plot
from ilkit.bench.verdicts import verdicts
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


def test_bench_dagger_keeps_its_runs_in_a_workdir_and_a_kept_run_resumes(tmp_path):
    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.refine_bc = {"horizon": 10}, ("hg-dagger",), False
    rows, _, _ = run_bench(["track"], cfg, tmp_path / "w")
    run = tmp_path / "w" / "track" / "hg-dagger-balanced0.5"
    kept = [json.loads(x) for x in (run / "rounds.jsonl").read_text().splitlines()]
    assert [r["expert_labels"] for r in kept] == [r["expert_labels"] for r in rows if r["sampler"] == "balanced:0.5" and r["method"] == "hg-dagger"]
    more = DaggerRun.resume(run, rounds=cfg.rounds + 1).run()
    assert [r["round"] for r in more] == list(range(cfg.rounds + 2)) and more[: cfg.rounds + 1] == kept
    with pytest.raises(IlkitError, match="--workdir .* is not a new or empty folder"):
        run_bench(["track"], cfg, tmp_path / "w")  # its demos would be appended to


def test_bench_dagger_resume_reuses_the_workdir_and_extends_its_runs(tmp_path, monkeypatch):
    import ilkit.bench.dagger as bench

    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.samplers, cfg.refine_bc, cfg.bc_demos = {"horizon": 10}, ("hg-dagger",), ("uniform",), False, (2,)
    w = tmp_path / "w"
    first, _, _ = run_bench(["track"], cfg, w)
    with pytest.raises(IlkitError, match=r"bench.json has steps = 20, this run --steps 21 \(only --rounds, --bc-demos"):
        run_bench(["track"], replace(cfg, steps=21), w, resume=True)
    kept = w / "track" / "hg-dagger-uniform" / "round_000" / "model.safetensors"
    stamp = kept.stat().st_mtime_ns
    fits = []
    real = bench.train_on_dataset
    monkeypatch.setattr(bench, "train_on_dataset", lambda ds, *a, episodes, **k: fits.append(len(episodes)) or real(ds, *a, episodes=episodes, **k))
    more = replace(cfg, rounds=cfg.rounds + 1, bc_demos=(2, 4))
    rows, _, _ = run_bench(["track"], more, w, resume=True)
    assert fits == [4], "only the new BC point is trained"
    assert [m.seed for m in Dataset(w / "track" / "demos").episodes] == [0, 1, 2, 3]  # as one collection of 4 would be
    assert len(Dataset(w / "track" / "init").episodes) == cfg.init_demos
    hg = [r for r in rows if r["method"] == "hg-dagger"]
    assert [r["round"] for r in hg] == list(range(cfg.rounds + 2))
    assert hg[: cfg.rounds + 1] == [r for r in first if r["method"] == "hg-dagger"] and kept.stat().st_mtime_ns == stamp
    assert [r for r in rows if r["method"] == "bc"][0] == [r for r in first if r["method"] == "bc"][0]
    saved = json.loads((w / "bench.json").read_text())
    saved.pop("gate_deviation")  # a workdir kept before the setting existed ran the action gate
    (w / "bench.json").write_text(json.dumps(saved))
    again, _, _ = run_bench(["track"], cfg, w, resume=True)  # fewer rounds than the kept run: cut, nothing trained
    assert again == first and fits == [4]
    assert json.loads((w / "bench.json").read_text())["rounds"] == cfg.rounds


def test_bench_dagger_resume_reads_a_subset_of_its_seeds_or_adds_repeats(tmp_path, monkeypatch):
    import ilkit.bench.dagger as bench

    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.samplers, cfg.refine_bc, cfg.bc_demos = {"horizon": 10}, ("hg-dagger",), ("uniform",), False, (2,)
    cfg.repeats = 3
    w = tmp_path / "w"
    full, full_verdicts, _ = run_bench(["track"], cfg, w)
    monkeypatch.setattr(bench, "train_on_dataset", lambda *a, **k: pytest.fail("a kept BC point was retrained"))
    monkeypatch.setattr(bench.DaggerRun, "run", lambda self, *a, **k: pytest.fail("a kept run was extended"))
    part, part_verdicts, _ = run_bench(["track"], replace(cfg, seed=REPEAT_STRIDE, repeats=2), w, resume=True)
    assert [r["runs"] for r in part] == [r["runs"][1:] for r in full]  # the mean of seeds 1,000,000 and 2,000,000
    assert [r["success_rate"] for r in part] == pytest.approx([sum(x["success_rate"] for x in r["runs"][1:]) / 2 for r in full])
    assert [v["per_seed"] for v in part_verdicts] == [v["per_seed"][1:] for v in full_verdicts]
    saved = json.loads((w / "bench.json").read_text())
    assert (saved["seed"], saved["repeats"]) == (0, 3)  # the workdir still holds three seeds
    for seed, repeats in ((0, 1), (REPEAT_STRIDE, 3), (5 * REPEAT_STRIDE, 2)):
        with pytest.raises(IlkitError, match=f"has seed = 0, repeats = 3, this run --seed {seed} --repeats {repeats}"):
            run_bench(["track"], replace(cfg, seed=seed, repeats=repeats), w, resume=True)
    monkeypatch.undo()
    more, _, _ = run_bench(["track"], replace(cfg, repeats=4), w, resume=True)  # one more seed, the kept three reused
    assert [r["runs"][:3] for r in more] == [r["runs"] for r in full] and len(more[0]["runs"]) == 4
    assert json.loads((w / "bench.json").read_text())["repeats"] == 4


def test_bench_dagger_refines_bc_on_each_seeds_own_demos(tmp_path, monkeypatch):
    import ilkit.bench.dagger as bench

    seen = {}

    def refine(runs, train):  # stands in for the bisection: asks for 3 demos (one row per run)
        seen["rows"] = train(3)
        return [3]

    monkeypatch.setattr(bench, "refine_bc", refine)
    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.repeats = {"horizon": 10}, ("hg-dagger",), 2
    run_bench(["track"], cfg, tmp_path)
    for r, s in zip(seen["rows"], (0, REPEAT_STRIDE)):
        demos = Dataset(tmp_path / "track" / f"seed{s}" / "demos")
        assert (r["method"], r["demos"], r["expert_labels"]) == ("bc", 3, sum(m.length for m in demos.episodes[:3]))
        assert r["expert_success_rate"] == 1.0 and 0.0 <= r["success_rate"] <= 1.0
    monkeypatch.setattr(bench, "refine_bc", lambda runs, train: pytest.fail("refine_bc ran with --no-refine-bc"))
    run_bench(["track"], replace(cfg, refine_bc=False, repeats=1), tmp_path / "off")


def test_bench_dagger_jobs_run_the_repeats_side_by_side_with_the_serial_rows(tmp_path):
    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.samplers, cfg.repeats = {"horizon": 10}, ("hg-dagger",), ("uniform",), 2
    serial, serial_verdicts, _ = run_bench(["track"], cfg, tmp_path / "serial")
    side, side_verdicts, _ = run_bench(["track"], cfg, tmp_path / "side", jobs=2)
    assert side == serial and side_verdicts == serial_verdicts
    assert (tmp_path / "side" / "track" / f"seed{REPEAT_STRIDE}" / "hg-dagger-uniform" / "rounds.jsonl").is_file()
    with pytest.raises(IlkitError, match="--jobs 0"):
        run_bench(["track"], cfg, tmp_path / "none", jobs=0)


def test_bench_dagger_methods_rollout_cap_beta_retrain_risk_and_gate(tmp_path):
    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.rollout_steps, cfg.beta = {"horizon": 10}, ("dagger",), 4, "constant:0.5"
    cfg.retrain, cfg.finetune_steps, cfg.risk, cfg.gate_window, cfg.recover_steps = "finetune", 5, "none", 3, 2
    cfg.gate_novelty = 0.5  # read by HG-DAgger only
    rows, verdict, _ = run_bench(["track"], cfg, tmp_path)
    assert {r["method"] for r in rows} == {"bc", "dagger"} and [v["method"] for v in verdict] == ["dagger"] * 2
    run = tmp_path / "track" / "dagger-uniform"
    assert {m.length for m in Dataset(run / "rollouts").episodes} == {4}  # cut at --rollout-steps; the horizon is 10
    saved = json.loads((run / "dagger.json").read_text())
    assert (saved["beta"], saved["retrain"], saved["finetune_steps"]) == ("constant:0.5", "finetune", 5)
    assert saved["gate"] is None  # plain DAgger: the gate settings are HG-DAgger's only
    assert [json.loads(x)["beta"] for x in (run / "rounds.jsonl").read_text().splitlines()] == [None, 0.5]
    for bad in (dict(methods=("bc",)), dict(methods=()), dict(rollout_steps=0), dict(beta="constant:2"), dict(retrain="warm"),
                dict(finetune_steps=5), dict(risk="always"), dict(recover_steps=0), dict(gate_deviation="score"), dict(gate_novelty=-1.0)):
        with pytest.raises(IlkitError, match="--methods|--rollout-steps|beta|retrain|finetune_steps|risk|recover-steps|recover_steps|gate-deviation|gate.novelty|gate-novelty"):
            BenchConfig(**bad)


def test_bench_dagger_samplers_choose_the_curves(tmp_path):
    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.samplers = {"horizon": 10}, ("hg-dagger",), ("iwr", "weights:intervention=3")
    rows, verdict, _ = run_bench(["track"], cfg, tmp_path)
    assert {r["sampler"] for r in rows if r["method"] != "bc"} == {"iwr", "weights:intervention=3"}
    assert [v["sampler"] for v in verdict] == ["iwr", "weights:intervention=3"]
    saved = json.loads((tmp_path / "track" / "hg-dagger-weightsintervention3" / "dagger.json").read_text())
    assert saved["sampler"] == "weights:intervention=3"
    for bad in (("uniform", "uniform"), (), ("balanced:2",)):
        with pytest.raises(IlkitError, match="sampler"):
            BenchConfig(samplers=bad)


def test_bench_dagger_chunk_and_executor_reach_every_policy(tmp_path):
    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.chunk, cfg.execute = {"horizon": 10}, ("hg-dagger",), 3, "receding:2"
    run_bench(["track"], cfg, tmp_path)
    run = tmp_path / "track" / "hg-dagger-uniform"
    saved_run = json.loads((run / "dagger.json").read_text())
    assert (saved_run["chunk"], saved_run["execute"]) == (3, "receding:2")
    for policy_dir in (run, run / "round_000"):
        saved = json.loads((policy_dir / "config.json").read_text())["policy"]
        assert (saved["chunk"], saved["execute"]) == (3, "receding:2")
    for bad in (dict(chunk=0), dict(chunk=2, execute="receding:5"), dict(execute="sometimes")):
        with pytest.raises(IlkitError, match="--chunk|--execute"):
            BenchConfig(**bad)


def test_bench_dagger_repeats_average_seeds_and_keep_each_seed(tmp_path):
    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.repeats = {"horizon": 10}, ("dagger",), 2
    cfg.refine_bc = False  # the mean and the single seed could refine BC's grid differently
    rows, verdict, _ = run_bench(["track"], cfg, tmp_path)
    single, _, _ = run_bench(["track"], replace(cfg, repeats=1, seed=REPEAT_STRIDE), tmp_path / "alone")
    assert len(rows) == len(single) and all(len(r["runs"]) == 2 for r in rows)
    for row, one in zip(rows, single):  # the second repeat is the same as running its seed alone
        kept = ("expert_labels", "success_rate", "mean_return", "expert_success_rate", "expert_mean_return")
        assert row["runs"][1] == {"seed": REPEAT_STRIDE, **{k: one[k] for k in kept}}
        assert row["success_rate"] == pytest.approx((row["runs"][0]["success_rate"] + one["success_rate"]) / 2)
    assert (tmp_path / "track" / "seed0" / "dagger-uniform" / "rounds.jsonl").exists()
    episode_seeds = [{m.seed for d in ("demos", "init") for m in Dataset(tmp_path / "track" / f"seed{s}" / d).episodes}
                     for s in (0, REPEAT_STRIDE)]
    assert not episode_seeds[0] & episode_seeds[1]  # independent repeats: no demo episode in common
    assert all(len(v["per_seed"]) == 2 and "(per seed: " in v["line"] for v in verdict)
    assert all(set(v["per_seed"]) <= {"PASS", "FAIL", "UNDECIDED"} for v in verdict)
    with pytest.raises(IlkitError, match="--repeats 0"):
        BenchConfig(repeats=0)


def test_bench_dagger_train_seeds_average_every_point_bc_included(tmp_path):
    cfg = BenchConfig.quick()
    cfg.env_kwargs, cfg.methods, cfg.refine_bc = {"horizon": 10}, ("hg-dagger",), False  # one grid for every run compared
    single, _, _ = run_bench(["track"], cfg, tmp_path / "one")
    rows, _, _ = run_bench(["track"], replace(cfg, train_seeds=2), tmp_path / "two")
    assert [r["expert_labels"] for r in rows] == [r["expert_labels"] for r in single]
    for row, one in zip(rows, single):
        assert len(row["success_rates"]) == 2 and row["success_rates"][0] == one["success_rate"]
        assert row["success_rate"] == pytest.approx(np.mean(row["success_rates"]))
    assert json.loads((tmp_path / "two" / "track" / "hg-dagger-uniform" / "dagger.json").read_text())["train_seeds"] == 2
    repeated, _, _ = run_bench(["track"], replace(cfg, train_seeds=2, repeats=2), tmp_path / "rep")
    assert "success_rates" not in repeated[0] and all(len(run["success_rates"]) == 2 for r in repeated for run in r["runs"])
    with pytest.raises(IlkitError, match="--train-seeds 0"):
        BenchConfig(train_seeds=0)


def test_bench_dagger_plot_shows_every_env_and_each_points_figures(tmp_path):
    def row(env, method, sampler, labels, success, ret, **more):
        return {"env": env, "method": method, "sampler": sampler, "expert_labels": labels, "success_rate": success,
                "mean_return": ret, "expert_success_rate": 1.0 if env == "a" else 0.0, "expert_mean_return": 100.0, **more}

    def runs(*pairs):
        return [{"expert_labels": n, "success_rate": s} for n, s in pairs]
    rows = [row("a", "bc", "uniform", 100, 0.5, 5.0, runs=runs((90, 0.4), (110, 0.6))),
            row("a", "bc", "uniform", 200, 1.0, 9.0, runs=runs((200, 1.0), (200, 1.0))),
            row("a", "hg-dagger", "uniform", 120, 0.9, 8.0, runs=runs((100, 0.9), (140, 0.9))),
            row("b", "bc", "uniform", 50, 0.0, -20.0, mean_returns=[-30.0, -10.0], success_rates=[0.0, 0.0]),
            row("b", "dagger", "balanced:0.5", 60, 0.0, 40.0)]
    assert each_figure(rows[0], "success_rate") == [(90, 0.4), (110, 0.6)]
    assert each_figure(rows[3], "mean_return") == [(50, -30.0), (50, -10.0)] and each_figure(rows[4], "mean_return") == [(60, 40.0)]
    path = save_plot(rows, verdicts(rows), tmp_path / "figs" / "dagger.png")
    assert path.is_file() and path.stat().st_size > 10_000


def _children(pid: int) -> list[int]:
    """The live processes whose parent is ``pid`` and that run a multiprocessing worker (Linux /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = open(f"/proc/{entry}/stat").read()
                cmd = open(f"/proc/{entry}/cmdline", "rb").read()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[1]) == pid and fields[0] != "Z" and b"spawn_main" in cmd:
                out.append(int(entry))
    return out


def _alive(pid: int) -> bool:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_bench_workers_end_when_the_bench_is_killed():
    code = "from ilkit.bench.workers import in_workers\nimport time\nin_workers(time.sleep, [(120,), (120,)], 2)"
    bench = subprocess.Popen([sys.executable, "-c", code])
    try:
        deadline = time.time() + 60
        while len(workers := _children(bench.pid)) < 2 and time.time() < deadline:
            time.sleep(0.2)
        assert len(workers) == 2
    finally:
        bench.kill()
        bench.wait()
    deadline = time.time() + 20
    while any(_alive(w) for w in workers) and time.time() < deadline:
        time.sleep(0.2)
    left = [w for w in workers if _alive(w)]
    for w in left:  # do not leave them running if the test fails
        os.kill(w, 9)
    assert not left
