"""benchmarks/pool.py and dagger_target.py: seed sets run apart pool into the rows and verdicts of one --repeats bench."""

import json
from dataclasses import replace

import pytest
import torch

from ilkit.bench.dagger import REPEAT_STRIDE, BenchConfig, bench_output, repeat_seeds, run_bench
from ilkit.errors import IlkitError
from machine import cpu_model, machine
from pool import pool
from verdicts import verdicts, with_seed_verdicts

from .conftest import BENCHMARKS


def output(cfg, rows, skipped):
    """A bench's --json object with the fingerprint of the machine it ran on (``python benchmarks/machine.py``)."""
    return {**bench_output(cfg, rows, skipped), "machine": machine()}


def quick(**dagger):
    """BenchConfig.quick on a 10-step track, with ``dagger`` settings changed."""
    cfg = BenchConfig.quick()
    cfg.dagger = replace(cfg.dagger, env_kwargs={"horizon": 10}, **dagger)
    return cfg


def write(path, obj):
    path.write_text("a progress line first\n" + json.dumps(obj) + "\n")  # the --json object is the last line
    return path


@pytest.fixture(scope="module")
def benches(tmp_path_factory):
    """A three-seed bench, and its seeds as two benches run apart: seeds 0 and 1,000,000 (read back from
    the three-seed workdir) and 2,000,000 alone (a fresh workdir, a single-seed output)."""
    tmp = tmp_path_factory.mktemp("pool")
    cfg = quick()
    cfg.methods, cfg.samplers, cfg.repeats = ("hg-dagger",), ("uniform", "balanced:0.5"), 3
    full = run_bench(["track"], cfg, tmp / "w")
    first = replace(cfg, repeats=2)
    last = replace(cfg, seed=2 * REPEAT_STRIDE, repeats=1)
    a = write(tmp / "a.json", output(first, *run_bench(["track"], first, tmp / "w", resume=True)))
    b = write(tmp / "b.json", output(last, *run_bench(["track"], last, tmp / "one")))
    full = json.loads(json.dumps(output(cfg, *full)))
    per_seed = [[{**{k: v for k, v in r.items() if k != "runs"}, **r["runs"][i]} for r in full["rows"]]
                for i in range(len(full["seeds"]))]  # each seed's own rows, as the bench measured them
    full["targets"] = with_seed_verdicts(verdicts(full["rows"]), [verdicts(rows) for rows in per_seed])
    return {"full": full, "a": a, "b": b, "tmp": tmp}


def test_pooled_seed_sets_give_the_rows_and_verdicts_of_one_repeats_bench(benches):
    full = benches["full"]
    res = pool([benches["b"], benches["a"]])  # in any order: the seeds are averaged in seed order
    assert res["seeds"] == full["seeds"] == repeat_seeds(0, 3)
    assert res["rows"] == full["rows"] and res["targets"] == full["targets"]
    assert all(len(v["per_seed"]) == 3 for v in res["targets"])
    assert res["config"] == {**full["config"], "seed": None, "repeats": None}
    assert {(v["method"], v["sampler"]) for v in res["targets"]} == {("hg-dagger", "uniform"), ("hg-dagger", "balanced:0.5")}
    assert all(set(v["per_seed"]) <= {"PASS", "FAIL", "UNDECIDED"} and "(per seed: " in v["line"] for v in res["targets"])
    # a pooled output is a bench output: pooling it with nothing else gives it back
    again = pool([write(benches["tmp"] / "pooled.json", res)])
    assert again["rows"] == full["rows"] and again["targets"] == full["targets"]
    # each file's machine is kept, in the files' order, through a second pooling too
    assert full["machine"] == machine() and full["machine"]["torch_threads"] == torch.get_num_threads()
    assert res["machines"] == [json.loads(benches[k].read_text().splitlines()[-1])["machine"] for k in ("b", "a")] == again["machines"]
    old = edited(benches, "no_machine.json", lambda o: o.pop("machine"))
    assert pool([old, benches["b"]])["machines"] == [None, full["machine"]]


def test_pool_seeds_reads_one_seed_set_of_an_output_as_that_sets_own_bench(benches):
    full = write(benches["tmp"] / "full.json", benches["full"])
    a = json.loads(benches["a"].read_text().splitlines()[-1])  # seeds 0 and 1,000,000 as a --repeats 2 bench
    two = pool([full], seeds=[REPEAT_STRIDE, 0])
    assert two["seeds"] == a["seeds"] and two["rows"] == a["rows"] and two["targets"] == pool([benches["a"]])["targets"]
    assert pool([full], seeds=[2 * REPEAT_STRIDE])["rows"] == pool([benches["b"]])["rows"]
    with pytest.raises(IlkitError, match=r"pool --seeds: 7: the files hold seeds 0, 1000000, 2000000"):
        pool([full], seeds=[0, 7])


def edited(benches, name, change):
    return edited_file(benches["a"], benches["tmp"] / name, change)


def edited_file(path, to, change):
    obj = json.loads(path.read_text().splitlines()[-1])
    change(obj)
    return write(to, obj)


def test_pool_refuses_benches_that_are_not_alike_with_one_line_errors(benches):
    a, b, tmp = benches["a"], benches["b"], benches["tmp"]
    with pytest.raises(IlkitError, match=f"seed 0 is in both {a} and {a}"):
        pool([a, a])
    other = edited(benches, "steps.json", lambda o: o["config"]["dagger"]["train"].update(steps=21))
    with pytest.raises(IlkitError, match=r"differ in dagger.train.steps: 20 and 21"):
        pool([b, other])
    older = edited(benches, "older.json", lambda o: o["config"]["dagger"]["gate"].pop("deviation"))  # kept before the setting existed
    assert pool([older, b])["rows"] == pool([benches["a"], b])["rows"]
    regret = edited(benches, "regret.json", lambda o: o["config"]["dagger"]["gate"].update(deviation="regret"))
    with pytest.raises(IlkitError, match=r"differ in dagger.gate.deviation: 'action' and 'regret'"):
        pool([older, regret])
    flat = {"policy": "mse", "hidden": 16, "depth": 1, "steps": 20, "rounds": 1, "per_round": 1, "eval_episodes": 2, "tau": 0.3,
            "env_kwargs": {"horizon": 10}, "query": "all", "refine_bc": False, "bc_demos": [2, 4], "init_demos": 2,
            "methods": ["hg-dagger"], "samplers": ["uniform", "balanced:0.5"], "seed": 0, "repeats": 2}
    kept = edited(benches, "flat.json", lambda o: o.update(config=flat))  # an output from before BenchConfig.dagger
    assert pool([kept, b])["rows"] == pool([benches["a"], b])["rows"]
    short = edited(benches, "short.json", lambda o: o["rows"].pop())
    with pytest.raises(IlkitError, match=r"seed 0 \(.*short.json\) has no track hg-dagger balanced:0.5 round 1, which other "
                                         r"seeds have \(1 such points; pool benches with the same bc_demos"):
        pool([b, short])
    swapped = edited(benches, "swapped.json", lambda o: o["rows"].insert(0, o["rows"].pop(2)))  # the order does not matter
    assert pool([b, swapped])["rows"] == pool([b, benches["a"]])["rows"]
    old = edited(benches, "old.json", lambda o: o.pop("seeds"))
    with pytest.raises(IlkitError, match=r"old.json: field 'seeds' is missing .* rerun its command with --resume"):
        pool([old])
    wrong = edited(benches, "wrong.json", lambda o: o.update(seeds=[0, 7]))
    with pytest.raises(IlkitError, match=r"row 0 has figures for seeds \[0, 1000000\], its field 'seeds' says \[0, 7\]"):
        pool([wrong])
    torn = edited(benches, "torn.json", lambda o: o["rows"][1].pop("success_rate"))
    with pytest.raises(IlkitError, match=r"torn.json: row 1 is not a bench row \(it needs env, method"):
        pool([torn])
    (tmp / "text.json").write_text("not json\n")
    with pytest.raises(IlkitError, match="text.json: its last line is not JSON"):
        pool([tmp / "text.json"])
    (tmp / "chunking.json").write_text(json.dumps({"bench": "chunking", "rows": []}) + "\n")
    with pytest.raises(IlkitError, match="not the --json output of ilkit bench dagger"):
        pool([tmp / "chunking.json"])
    with pytest.raises(IlkitError, match="give one or more"):
        pool([])


def test_pool_merges_benches_that_ran_other_samplers_at_the_same_seeds(benches):
    """Uniform at three seeds in one bench, balanced:0.5 with BC at one point in one bench per seed:
    pooled, the rows and verdicts of the bench that ran both."""
    tmp, full = benches["tmp"], benches["full"]
    cfg = quick()
    cfg.methods = ("hg-dagger",)
    uniform = replace(cfg, samplers=("uniform",), repeats=3)
    u = write(tmp / "u.json", output(uniform, *run_bench(["track"], uniform, tmp / "u")))
    each = []
    for s in repeat_seeds(0, 3):
        one = replace(cfg, samplers=("balanced:0.5",), bc_demos=(2,), seed=s)
        each.append(write(tmp / f"bal{s}.json", output(one, *run_bench(["track"], one, tmp / f"bal{s}"))))
    res = pool([u, *each[::-1]])
    assert res["seeds"] == full["seeds"] and res["rows"] == full["rows"] and res["targets"] == full["targets"]
    assert ({k: res["config"][k] for k in ("bc_demos", "samplers")}, res["config"]["dagger"]["rounds"]) == \
        ({"bc_demos": [2, 4], "samplers": ["uniform", "balanced:0.5"]}, 1)
    # the balanced seeds alone lack BC's point at 4 demos at no seed, so they pool by themselves too
    assert [r["sampler"] for r in pool(each)["rows"]] == ["uniform", "balanced:0.5", "balanced:0.5"]
    with pytest.raises(IlkitError, match=r"seed 0 is in both .*u.json and .*u.json"):
        pool([u, u])
    with pytest.raises(IlkitError, match=r"seed 1000000 \(.*u.json\) has no track hg-dagger balanced:0.5 round 0, which other seeds have"):
        pool([u, each[0]])
    odd = json.loads(each[0].read_text().splitlines()[-1])
    odd["rows"][0]["success_rate"] += 0.25
    with pytest.raises(IlkitError, match=r"seed 0 track bc at 2 demos differs between .*u.json and .*odd.json \(success_rate "):
        pool([u, write(tmp / "odd.json", odd), *each[1:]])


def test_pool_compares_a_methods_own_settings_only_among_the_files_that_ran_it(benches):
    """Plain DAgger with its BC grid at two seeds, HG-DAgger with another gate and BC at one point at the same
    seeds: the gate is HG-DAgger's alone, beta plain DAgger's, so they pool; two HG-DAgger files must agree."""
    tmp = benches["tmp"]
    cfg = quick()
    cfg.samplers, cfg.repeats = ("uniform",), 2
    plain = replace(cfg, methods=("dagger",), dagger=replace(cfg.dagger, beta="exponential:0.5"))
    d = write(tmp / "plain.json", output(plain, *run_bench(["track"], plain, tmp / "plain")))
    gated = replace(cfg, methods=("hg-dagger",), bc_demos=(2,), dagger=replace(cfg.dagger, gate=replace(cfg.dagger.gate, tau=0.7, recover_steps=2)))
    g = write(tmp / "gated.json", output(gated, *run_bench(["track"], gated, tmp / "gated")))
    res = pool([d, g])
    assert [(r["method"], r.get("round"), r.get("demos")) for r in res["rows"]] == [
        ("bc", None, 2), ("bc", None, 4), ("dagger", 0, 2), ("dagger", 1, 2), ("hg-dagger", 0, 2), ("hg-dagger", 1, 2)]
    got = (res["config"]["methods"], res["config"]["dagger"]["beta"], res["config"]["dagger"]["gate"]["tau"],
           res["config"]["dagger"]["gate"]["recover_steps"])
    assert got == (["dagger", "hg-dagger"], "exponential:0.5", 0.7, 2)  # each method's settings from the file that ran it
    bc = [r for r in res["rows"] if r["method"] == "bc" and r["demos"] == 2]
    assert bc == [r for r in pool([d])["rows"] if r["method"] == "bc" and r["demos"] == 2]  # the shared point agrees
    other = edited_file(g, tmp / "gated_tau.json", lambda o: o["config"]["dagger"]["gate"].update(tau=0.3))
    with pytest.raises(IlkitError, match=r"gated.json and .*gated_tau.json differ in dagger.gate.tau: 0.7 and 0.3"):
        pool([d, g, other])
    plain_steps = edited_file(d, tmp / "plain_steps.json", lambda o: o["config"]["dagger"]["train"].update(steps=21))
    with pytest.raises(IlkitError, match=r"differ in dagger.train.steps: 21 and 20"):  # a setting every row reads is always compared
        pool([plain_steps, g])


def test_dagger_target_script_prints_the_table_verdicts_and_one_json_object(benches):
    import subprocess
    import sys

    plot = benches["tmp"] / "pool.png"
    cmd = [sys.executable, str(BENCHMARKS / "dagger_target.py"), str(benches["a"]), str(benches["b"]), "--plot", str(plot)]
    text = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=True).stdout
    assert "seeds 0, 1000000, 2000000" in text and "(per seed: " in text and plot.stat().st_size > 10_000
    assert "95% of expert success" in text and any(v in text for v in (": PASS", ": FAIL", ": UNDECIDED"))
    out = json.loads(subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=300, check=True).stdout.splitlines()[-1])
    assert out["rows"] == benches["full"]["rows"] and out["targets"] == benches["full"]["targets"] and out["plot"] == str(plot)
    one = subprocess.run(cmd + ["--seeds", "2000000"], capture_output=True, text=True, timeout=300, check=True).stdout
    assert "seeds 2000000\n" in one
    for extra, message in ((["--seeds", "x"], "--seeds 'x': expected comma-separated int values"),
                           (["--plot", "/nonexistent/p.txt"], "use a file ending in .png")):
        bad = subprocess.run(cmd + extra, capture_output=True, text=True, timeout=300)
        assert bad.returncode == 2 and message in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    bad = subprocess.run([sys.executable, str(BENCHMARKS / "dagger_target.py"), "/nonexistent/a.json"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "/nonexistent/a.json: no such file" in bad.stderr


def test_machine_script_prints_the_fingerprint_as_json():
    import subprocess
    import sys

    out = json.loads(subprocess.run([sys.executable, str(BENCHMARKS / "machine.py")], capture_output=True, text=True, timeout=300,
                                    check=True).stdout)
    assert set(out) == {"cpu", "cpu_capability", "cores", "torch", "torch_threads", "omp_num_threads"} and out["torch"] == torch.__version__


def test_cpu_model_names_the_first_processor_with_its_family_and_model(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 1\nmodel name\t: AMD EPYC\n\n"
                    "processor\t: 1\nmodel name\t: Other\n")
    assert cpu_model(info) == "AMD EPYC (family 25, model 1)"
    info.write_text("model name\t: Apple M2\n")
    assert cpu_model(info) == "Apple M2"
    assert cpu_model(tmp_path / "absent")  # elsewhere: what platform says
