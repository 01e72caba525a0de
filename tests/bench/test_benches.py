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
from ilkit.bench.dagger import REPEAT_STRIDE, BenchConfig, bench_output, each_figure, resolvable, run_bench, save_plot
from ilkit.config import from_dict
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


def quick(**dagger):
    """BenchConfig.quick on a 10-step track, with ``dagger`` settings changed."""
    cfg = BenchConfig.quick()
    cfg.dagger = replace(cfg.dagger, env_kwargs={"horizon": 10}, **dagger)
    return cfg


def with_dagger(cfg, **dagger):
    return replace(cfg, dagger=replace(cfg.dagger, **dagger))


def test_bench_dagger_quick_rows_have_the_issue_keys(tmp_path):
    cfg = quick()
    rows, skipped = run_bench(["track", "no-such-env"], cfg, tmp_path)
    assert skipped == ["no-such-env"]
    out = bench_output(cfg, rows, skipped)
    assert set(out) == {"bench", "config", "seeds", "rows", "skipped"}  # the curves only: no verdicts, no machine
    assert out["config"]["dagger"]["train"]["steps"] == 20 and out["config"]["dagger"]["env_kwargs"] == {"horizon": 10}
    keys = {"env", "method", "sampler", "expert_labels", "success_rate", "mean_return", "expert_success_rate", "expert_mean_return"}
    assert all(keys <= set(r) for r in rows)
    assert {(r["method"], r["sampler"]) for r in rows} == {("bc", "uniform"), ("dagger", "uniform"), ("dagger", "balanced:0.5"),
                                                            ("hg-dagger", "uniform"), ("hg-dagger", "balanced:0.5")}
    assert all(r["expert_success_rate"] == 1.0 for r in rows)


def test_bench_dagger_keeps_its_runs_in_a_workdir_and_a_kept_run_resumes(tmp_path):
    cfg = quick()
    cfg.methods = ("hg-dagger",)
    rows, _ = run_bench(["track"], cfg, tmp_path / "w")
    run = tmp_path / "w" / "track" / "hg-dagger-balanced0.5"
    kept = [json.loads(x) for x in (run / "rounds.jsonl").read_text().splitlines()]
    assert [r["expert_labels"] for r in kept] == [r["expert_labels"] for r in rows if r["sampler"] == "balanced:0.5" and r["method"] == "hg-dagger"]
    more = DaggerRun.resume(run, rounds=cfg.dagger.rounds + 1).run()
    assert [r["round"] for r in more] == list(range(cfg.dagger.rounds + 2)) and more[: cfg.dagger.rounds + 1] == kept
    with pytest.raises(IlkitError, match="--workdir .* is not a new or empty folder"):
        run_bench(["track"], cfg, tmp_path / "w")  # its demos would be appended to


def test_bench_dagger_resume_reuses_the_workdir_and_extends_its_runs(tmp_path, monkeypatch):
    import ilkit.bench.dagger as bench

    cfg = quick()
    cfg.methods, cfg.samplers, cfg.bc_demos = ("hg-dagger",), ("uniform",), (2,)
    w = tmp_path / "w"
    first, _ = run_bench(["track"], cfg, w)
    with pytest.raises(IlkitError, match=r"bench.json has dagger.train.steps = 20, this run 21 \(only dagger.rounds, bc_demos"):
        run_bench(["track"], with_dagger(cfg, train=replace(cfg.dagger.train, steps=21)), w, resume=True)
    kept = w / "track" / "hg-dagger-uniform" / "round_000" / "model.safetensors"
    stamp = kept.stat().st_mtime_ns
    fits = []
    real = bench.train_on_dataset
    monkeypatch.setattr(bench, "train_on_dataset", lambda ds, *a, episodes, **k: fits.append(len(episodes)) or real(ds, *a, episodes=episodes, **k))
    more = replace(with_dagger(cfg, rounds=cfg.dagger.rounds + 1), bc_demos=(2, 4))
    rows, _ = run_bench(["track"], more, w, resume=True)
    assert fits == [4], "only the new BC point is trained"
    assert [m.seed for m in Dataset(w / "track" / "demos").episodes] == [0, 1, 2, 3]  # as one collection of 4 would be
    assert len(Dataset(w / "track" / "init").episodes) == cfg.init_demos
    hg = [r for r in rows if r["method"] == "hg-dagger"]
    assert [r["round"] for r in hg] == list(range(cfg.dagger.rounds + 2))
    assert hg[: cfg.dagger.rounds + 1] == [r for r in first if r["method"] == "hg-dagger"] and kept.stat().st_mtime_ns == stamp
    assert [r for r in rows if r["method"] == "bc"][0] == [r for r in first if r["method"] == "bc"][0]
    saved = json.loads((w / "bench.json").read_text())
    assert saved["dagger"]["rounds"] == cfg.dagger.rounds + 1 and saved["dagger"]["policy"]["hidden"] == 16  # the nested config
    saved["dagger"]["gate"].pop("deviation")  # a workdir kept before the setting existed ran the action gate
    (w / "bench.json").write_text(json.dumps(saved))
    again, _ = run_bench(["track"], cfg, w, resume=True)  # fewer rounds than the kept run: cut, nothing trained
    assert again == first and fits == [4]
    assert json.loads((w / "bench.json").read_text())["dagger"]["rounds"] == cfg.dagger.rounds
    flat = {"policy": "mse", "hidden": 16, "depth": 1, "steps": 20, "rounds": 1, "per_round": 1, "eval_episodes": 2, "tau": 0.3,
            "env_kwargs": {"horizon": 10}, "query": "all", "refine_bc": False, "bc_demos": [2], "init_demos": 2,
            "methods": ["hg-dagger"], "samplers": ["uniform"], "seed": 0, "repeats": 1}
    (w / "bench.json").write_text(json.dumps(flat))  # a workdir kept before BenchConfig.dagger
    assert run_bench(["track"], cfg, w, resume=True)[0] == first and fits == [4]
    (w / "bench.json").write_text(json.dumps({**flat, "steps": 30}))
    with pytest.raises(IlkitError, match=r"has dagger.train.steps = 30, this run 20"):
        run_bench(["track"], cfg, w, resume=True)


def test_bench_dagger_resume_reads_a_subset_of_its_seeds_or_adds_repeats(tmp_path, monkeypatch):
    import ilkit.bench.dagger as bench

    cfg = quick()
    cfg.methods, cfg.samplers, cfg.bc_demos, cfg.repeats = ("hg-dagger",), ("uniform",), (2,), 3
    w = tmp_path / "w"
    full, _ = run_bench(["track"], cfg, w)
    monkeypatch.setattr(bench, "train_on_dataset", lambda *a, **k: pytest.fail("a kept BC point was retrained"))
    monkeypatch.setattr(bench.DaggerRun, "run", lambda self, *a, **k: pytest.fail("a kept run was extended"))
    part, _ = run_bench(["track"], replace(cfg, seed=REPEAT_STRIDE, repeats=2), w, resume=True)
    assert [r["runs"] for r in part] == [r["runs"][1:] for r in full]  # the mean of seeds 1,000,000 and 2,000,000
    assert [r["success_rate"] for r in part] == pytest.approx([sum(x["success_rate"] for x in r["runs"][1:]) / 2 for r in full])
    saved = json.loads((w / "bench.json").read_text())
    assert (saved["seed"], saved["repeats"]) == (0, 3)  # the workdir still holds three seeds
    for seed, repeats in ((0, 1), (REPEAT_STRIDE, 3), (5 * REPEAT_STRIDE, 2)):
        with pytest.raises(IlkitError, match=f"has seed = 0, repeats = 3, this run --seed {seed} --repeats {repeats}"):
            run_bench(["track"], replace(cfg, seed=seed, repeats=repeats), w, resume=True)
    monkeypatch.undo()
    more, _ = run_bench(["track"], replace(cfg, repeats=4), w, resume=True)  # one more seed, the kept three reused
    assert [r["runs"][:3] for r in more] == [r["runs"] for r in full] and len(more[0]["runs"]) == 4
    assert json.loads((w / "bench.json").read_text())["repeats"] == 4


def test_bench_dagger_jobs_run_the_repeats_side_by_side_with_the_serial_rows(tmp_path):
    cfg = quick()
    cfg.methods, cfg.samplers, cfg.repeats = ("hg-dagger",), ("uniform",), 2
    serial, _ = run_bench(["track"], cfg, tmp_path / "serial")
    side, _ = run_bench(["track"], cfg, tmp_path / "side", jobs=2)
    assert side == serial
    assert (tmp_path / "side" / "track" / f"seed{REPEAT_STRIDE}" / "hg-dagger-uniform" / "rounds.jsonl").is_file()
    with pytest.raises(IlkitError, match="--jobs 0"):
        run_bench(["track"], cfg, tmp_path / "none", jobs=0)


def test_bench_dagger_methods_rollout_cap_beta_retrain_risk_and_gate(tmp_path):
    cfg = quick(rollout_steps=4, beta="constant:0.5", retrain="finetune", finetune_steps=5)
    cfg.methods = ("dagger",)
    cfg.dagger.gate = replace(cfg.dagger.gate, risk="none", window=3, recover_steps=2, novelty=0.5)  # read by HG-DAgger only
    rows, _ = run_bench(["track"], cfg, tmp_path)
    assert {r["method"] for r in rows} == {"bc", "dagger"}
    assert {r["sampler"] for r in rows if r["method"] == "dagger"} == {"uniform", "balanced:0.5"}
    run = tmp_path / "track" / "dagger-uniform"
    assert {m.length for m in Dataset(run / "rollouts").episodes} == {4}  # cut at rollout_steps; the horizon is 10
    saved = json.loads((run / "dagger.json").read_text())
    assert (saved["beta"], saved["retrain"], saved["finetune_steps"]) == ("constant:0.5", "finetune", 5)
    assert saved["gate"] is None  # plain DAgger: the gate settings are HG-DAgger's only
    assert [json.loads(x)["beta"] for x in (run / "rounds.jsonl").read_text().splitlines()] == [None, 0.5]
    for bad in (dict(methods=["bc"]), dict(methods=[]), dict(dagger=dict(rollout_steps=0)), dict(dagger=dict(beta="constant:2")),
                dict(dagger=dict(retrain="warm")), dict(dagger=dict(finetune_steps=5)), dict(dagger=dict(gate=dict(risk="always"))),
                dict(dagger=dict(gate=dict(recover_steps=0))), dict(dagger=dict(gate=dict(deviation="score"))),
                dict(dagger=dict(gate=dict(novelty=-1.0))), dict(dagger=dict(seed=3)), dict(dagger=dict(sampler="iwr"))):
        with pytest.raises(IlkitError, match="--methods|rollout_steps|beta|retrain|finetune_steps|gate.risk|gate.recover_steps|"
                                             "gate.deviation|gate.novelty|the bench sets it for each curve"):
            from_dict(BenchConfig, bad)


def test_bench_dagger_gate_and_query_go_to_their_own_methods(tmp_path):
    cfg = from_dict(BenchConfig, {"dagger": {"query": {"kind": "novelty", "threshold": 0.5}, "gate": {"tau": 0.2}}})
    hg = cfg.dagger.curve("hg-dagger", "track", "uniform", "d", 0, {}, None)
    plain = cfg.dagger.curve("dagger", "track", "uniform", "d", 0, {}, None)
    assert (hg.gate.tau, hg.query, plain.gate, plain.query.kind) == (0.2, None, None, "novelty")
    assert from_dict(BenchConfig, {"dagger": {"gate": None}}).dagger.gate == from_dict(BenchConfig, {}).dagger.gate  # None: the default gate
    assert BenchConfig().dagger.train.steps == 1500 and BenchConfig().dagger.policy.hidden == 128  # the bench's own defaults


def test_bench_dagger_samplers_choose_the_curves(tmp_path):
    cfg = quick()
    cfg.methods, cfg.samplers = ("hg-dagger",), ("iwr", "weights:intervention=3")
    rows, _ = run_bench(["track"], cfg, tmp_path)
    assert {r["sampler"] for r in rows if r["method"] != "bc"} == {"iwr", "weights:intervention=3"}
    saved = json.loads((tmp_path / "track" / "hg-dagger-weightsintervention3" / "dagger.json").read_text())
    assert saved["sampler"] == "weights:intervention=3"
    for bad in (("uniform", "uniform"), (), ("balanced:2",)):
        with pytest.raises(IlkitError, match="sampler"):
            BenchConfig(samplers=bad)


def test_bench_dagger_chunk_and_executor_reach_every_policy(tmp_path, monkeypatch):
    import ilkit.bench.dagger as bench

    cfg = quick()
    cfg.methods = ("hg-dagger",)
    cfg.dagger.policy = replace(cfg.dagger.policy, chunk=3, execute="receding:2")
    cfg.dagger.train = replace(cfg.dagger.train, batch_size=32, lr=2e-3)
    seen = []
    real = bench.train_on_dataset
    monkeypatch.setattr(bench, "train_on_dataset", lambda ds, head, tcfg, *a, **k: seen.append((head, tcfg, k)) or real(ds, head, tcfg, *a, **k))
    run_bench(["track"], cfg, tmp_path)
    head, tcfg, spec = seen[0]  # BC trains dagger.policy with dagger.train
    assert (head, spec["chunk"], spec["execute"], spec["hidden"], spec["depth"]) == ("mse", 3, "receding:2", 16, 1)
    assert (tcfg.steps, tcfg.batch_size, tcfg.lr, tcfg.progress) == (20, 32, 2e-3, False)
    run = tmp_path / "track" / "hg-dagger-uniform"
    saved_run = json.loads((run / "dagger.json").read_text())
    assert (saved_run["policy"]["chunk"], saved_run["policy"]["execute"], saved_run["train"]["batch_size"]) == (3, "receding:2", 32)
    for policy_dir in (run, run / "round_000"):
        saved = json.loads((policy_dir / "config.json").read_text())["policy"]
        assert (saved["chunk"], saved["execute"]) == (3, "receding:2")
    for bad in (dict(chunk=0), dict(chunk=2, execute="receding:5"), dict(execute="sometimes"), dict(head="bogus")):
        with pytest.raises(IlkitError, match="chunk|execut|unknown policy"):
            from_dict(BenchConfig, {"dagger": {"policy": bad}})


def test_bench_dagger_repeats_average_seeds_and_keep_each_seed(tmp_path):
    cfg = quick()
    cfg.methods, cfg.repeats = ("dagger",), 2
    rows, _ = run_bench(["track"], cfg, tmp_path)
    single, _ = run_bench(["track"], replace(cfg, repeats=1, seed=REPEAT_STRIDE), tmp_path / "alone")
    assert len(rows) == len(single) and all(len(r["runs"]) == 2 for r in rows)
    for row, one in zip(rows, single):  # the second repeat is the same as running its seed alone
        kept = ("expert_labels", "success_rate", "mean_return", "expert_success_rate", "expert_mean_return")
        assert row["runs"][1] == {"seed": REPEAT_STRIDE, **{k: one[k] for k in kept}}
        assert row["success_rate"] == pytest.approx((row["runs"][0]["success_rate"] + one["success_rate"]) / 2)
    assert (tmp_path / "track" / "seed0" / "dagger-uniform" / "rounds.jsonl").exists()
    episode_seeds = [{m.seed for d in ("demos", "init") for m in Dataset(tmp_path / "track" / f"seed{s}" / d).episodes}
                     for s in (0, REPEAT_STRIDE)]
    assert not episode_seeds[0] & episode_seeds[1]  # independent repeats: no demo episode in common
    with pytest.raises(IlkitError, match="repeats 0"):
        BenchConfig(repeats=0)


def test_bench_dagger_train_seeds_average_every_point_bc_included(tmp_path):
    cfg = quick()
    cfg.methods = ("hg-dagger",)
    single, _ = run_bench(["track"], cfg, tmp_path / "one")
    rows, _ = run_bench(["track"], with_dagger(cfg, train_seeds=2), tmp_path / "two")
    assert [r["expert_labels"] for r in rows] == [r["expert_labels"] for r in single]
    for row, one in zip(rows, single):
        assert len(row["success_rates"]) == 2 and row["success_rates"][0] == one["success_rate"]
        assert row["success_rate"] == pytest.approx(np.mean(row["success_rates"]))
    assert json.loads((tmp_path / "two" / "track" / "hg-dagger-uniform" / "dagger.json").read_text())["train_seeds"] == 2
    repeated, _ = run_bench(["track"], replace(with_dagger(cfg, train_seeds=2), repeats=2), tmp_path / "rep")
    assert "success_rates" not in repeated[0] and all(len(run["success_rates"]) == 2 for r in repeated for run in r["runs"])
    with pytest.raises(IlkitError, match="train_seeds and num_envs must be >= 1"):
        from_dict(BenchConfig, {"dagger": {"train_seeds": 0}})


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
    path = save_plot(rows, tmp_path / "figs" / "dagger.png")
    assert path.is_file() and path.stat().st_size > 10_000
    panels = []
    save_plot(rows, tmp_path / "figs" / "more.png", lambda ax, env, er: panels.append((env, len(er))))
    assert panels == [("a", 3), ("b", 2)]  # each panel is handed to the decorator with its env's rows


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
