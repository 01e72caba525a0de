"""Data-parallel training: ``ilkit train --nproc 2`` (two gloo ranks under torchrun) ends with the weights of
one process on the same global batch, only rank 0 writes, and bad process counts are one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest
import torch
from safetensors.torch import load_file

from ilkit.algos import distributed
from ilkit.algos import train_state as ts
from ilkit.api import train
from ilkit.collect import collect
from ilkit.data import Dataset

ILKIT = [sys.executable, "-m", "ilkit.cli"]
SETTINGS = {"policy": "mse", "chunk": 1, "hidden": 16, "depth": 1, "steps": 6, "batch_size": 32, "warmup_steps": 2,
            "log_every": 2, "checkpoint_every": 3, "progress": False}
"""chunk 1: no padded steps, so the mean of the two shards' losses is the loss of the whole batch."""

# Loaded by every process of the run (PYTHONPATH): under torchrun it records, per rank, every write the rank
# makes under the run directory (open for writing, rename, mkdir, remove) through Python's audit hooks, and
# the size of every batch it gathers.
AUDIT = textwrap.dedent(
    """
    import atexit, os, sys
    if "RANK" in os.environ and os.environ.get("ILKIT_TEST_RUN"):
        run, seen = os.path.realpath(os.environ["ILKIT_TEST_RUN"]), []
        def hook(event, args):
            if event == "open" and isinstance(args[0], (str, bytes, os.PathLike)):
                writes = isinstance(args[1], str) and any(c in args[1] for c in "wax+")
                writes = writes or (isinstance(args[2], int) and args[2] & (os.O_WRONLY | os.O_RDWR | os.O_CREAT))
                paths = [args[0]] if writes else []
            elif event == "os.rename":  # also os.replace: the target names the file written
                paths = [args[1]]
            elif event in ("os.mkdir", "os.remove", "os.rmdir"):
                paths = [args[0]]
            else:
                return
            for p in paths:
                p = os.fsdecode(p)
                if os.path.realpath(p).startswith(run):
                    seen.append(event + " " + os.path.basename(p))
        sys.addaudithook(hook)
        from ilkit.data.windows import Windows
        gather = Windows.batch
        def batch(self, idx):
            seen.append("batch " + str(len(idx)))
            return gather(self, idx)
        Windows.batch = batch
        def report(rank=os.environ["RANK"], out=os.environ["ILKIT_TEST_AUDIT"]):
            with open(os.path.join(out, "rank-" + rank + ".txt"), "w") as f:
                f.write("\\n".join(seen))
        atexit.register(report)
    """
)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Dataset:
    root = tmp_path_factory.mktemp("ddp") / "fork"
    collect("fork", root, 3, seed=0)
    return Dataset(root)


def _flags(settings: dict) -> list[str]:
    flags = ["--policy", settings["policy"], "--chunk", str(settings["chunk"]), "--steps", str(settings["steps"])]
    for key in ("hidden", "depth"):
        flags += ["--set", f"policy.{key}={settings[key]}"]
    for key in ("batch_size", "warmup_steps", "log_every", "checkpoint_every"):
        flags += ["--set", f"train.{key}={settings[key]}"]
    return flags


def test_two_gloo_ranks_match_one_process_and_only_rank_0_writes(tiny, tmp_path):
    site, audit, run = tmp_path / "site", tmp_path / "audit", tmp_path / "ddp"
    site.mkdir()
    audit.mkdir()
    (site / "sitecustomize.py").write_text(AUDIT)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]),
           "ILKIT_TEST_RUN": str(run), "ILKIT_TEST_AUDIT": str(audit), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([*ILKIT, "train", str(tiny.root), "--out", str(run), *_flags(SETTINGS), "--nproc", "2", "--json"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["processes"] == 2 and out["steps"] == SETTINGS["steps"]

    _, one = train(tiny, tmp_path / "one", **SETTINGS)
    two, ref = load_file(str(run / "model.safetensors")), load_file(str(tmp_path / "one" / "model.safetensors"))
    assert two.keys() == ref.keys()
    for key in ref:
        torch.testing.assert_close(two[key], ref[key], rtol=1e-4, atol=1e-5)
    assert out["final_loss"] == pytest.approx(one.losses[-1], rel=1e-4)  # the logged loss is the mean over ranks
    assert sorted(p.name for p in run.iterdir()) == sorted(p.name for p in (tmp_path / "one").iterdir())

    seen = [(audit / f"rank-{r}.txt").read_text().splitlines() for r in (0, 1)]
    batches = [[x for x in lines if x.startswith("batch ")] for lines in seen]
    assert batches == [["batch 16"] * SETTINGS["steps"]] * 2  # each rank gathers its half of the global batch
    writes = [[x for x in lines if not x.startswith("batch ")] for lines in seen]
    assert {"os.rename model.safetensors", "os.rename config.json", "os.rename metrics.csv",
            f"os.rename {ts.STATE}"} <= set(writes[0])  # the hook sees rank 0's writes (checkpoint at step 3 too)
    assert writes[1] == []  # and none from rank 1


@pytest.mark.parametrize(("args", "message"), [
    (["--nproc", "0"], "--nproc must be >= 1, got 0"),
    (["--nproc", "2", "--set", "train.batch_size=33"], "train.batch_size 33 does not split among 2 processes"),
])
def test_bad_process_count_is_one_line(tiny, tmp_path, args, message):
    proc = subprocess.run([*ILKIT, "train", str(tiny.root), "--out", str(tmp_path / "run"), "--steps", "2", *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"ilkit train: error: {proc.stderr.strip().split(': error: ', 1)[1]}"
    assert "\n" not in proc.stderr.strip() and message in proc.stderr
    assert not (tmp_path / "run").exists()


def test_shards_cover_the_global_batch_in_order():
    idx = torch.randperm(12)
    parts = [distributed.shard(idx, distributed.Ranks(r, 3)) for r in range(3)]
    assert [len(p) for p in parts] == [4, 4, 4]
    assert torch.equal(torch.cat(parts), idx)


def test_rank_seeds_differ_from_each_other_and_from_member_seeds():
    seeds = {distributed.rank_seed(0, r) for r in range(4)}
    assert len(seeds) == 4 and not seeds & {0, 1, 2, 3}


def test_checkpoint_keeps_every_ranks_rng_and_its_process_count(tmp_path):
    policy = torch.nn.Linear(2, 1)
    opt = torch.optim.AdamW(policy.parameters())
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0)
    gen = torch.Generator().manual_seed(0)
    torch.manual_seed(1)
    other = torch.get_rng_state()
    torch.manual_seed(2)
    state = ts.capture(1, policy, opt, sched, None, gen, [0.5], [], 0.0, {}, [torch.get_rng_state(), other])
    ts.save_state(state, tmp_path)
    back = ts.load_state(tmp_path)
    assert back is not None and back.world_size == 2
    ts.restore(back, policy, opt, sched, None, gen, rank=1)
    assert torch.equal(torch.get_rng_state(), other)
    ts.restore(back, policy, opt, sched, None, gen, rank=0)
    torch.manual_seed(2)
    assert torch.equal(back.tensors["rng.torch"], torch.get_rng_state())
