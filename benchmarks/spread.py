"""What spreading ilkit's work over processes costs on this machine (docs/architecture.md, "Spreading the work").

``python benchmarks/spread.py [--steps 100] [--episodes 20] [--json]`` (without OMP_NUM_THREADS: each run
picks its own threads) collects 20 fork demos into a temporary folder and prints:

- train: samples/s of ``ilkit train`` (mse, the default 256x3 MLP, batch 256) in 1 process on every core,
  in 1 process on 1 thread, and with ``--nproc 2`` (the cores split between the ranks);
- episode: the seconds of one fork evaluation episode of that policy in this process on 1 thread, and its
  length;
- broadcast: the policy's weights (bytes) sent from rank 0 to rank 1 with gloo between 2 processes on
  this machine (median of 20), and their safetensors round trip (what shipping them as bytes costs);
- worker: the seconds a fresh worker process takes to import ilkit, load the policy and build the env.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch
import torch.multiprocessing as mp

ILKIT = [sys.executable, "-m", "ilkit.cli"]


def train_rate(data: Path, out: Path, steps: int, nproc: int, threads: int | None) -> float:
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    if threads is not None:
        env["OMP_NUM_THREADS"] = str(threads)
    cmd = [*ILKIT, "train", str(data), "--out", str(out), "--steps", str(steps), "--set", "train.batch_size=256",
           "--nproc", str(nproc), "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return float(json.loads(proc.stdout.strip().splitlines()[-1])["samples_per_s"])


def _broadcast(rank: int, run: str, port: int, repeats: int, seconds: "mp.Queue") -> None:
    from ilkit.policies import load_policy

    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    torch.set_num_threads(1)
    torch.distributed.init_process_group("gloo", rank=rank, world_size=2)
    flat = torch.nn.utils.parameters_to_vector(load_policy(run).parameters()).detach()  # type: ignore[union-attr]
    times = []
    for _ in range(repeats + 1):
        torch.distributed.barrier()
        start = time.perf_counter()
        torch.distributed.broadcast(flat, src=0)
        times.append(time.perf_counter() - start)
    if rank == 1:
        seconds.put(statistics.median(times[1:]))
    torch.distributed.destroy_process_group()


def broadcast_seconds(run: Path, repeats: int = 20) -> float:
    ctx = mp.get_context("spawn")
    seconds = ctx.Queue()
    port = 29000 + os.getpid() % 1000
    procs = [ctx.Process(target=_broadcast, args=(r, str(run), port, repeats, seconds)) for r in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    return float(seconds.get(timeout=10))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    from safetensors.torch import load, save

    from ilkit.api import evaluate
    from ilkit.collect import collect
    from ilkit.policies import load_policy

    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "fork"
        collect("fork", data, 20, seed=0)
        rows = {
            "train_1proc_all_threads": train_rate(data, Path(tmp) / "a", args.steps, 1, None),
            "train_1proc_1thread": train_rate(data, Path(tmp) / "b", args.steps, 1, 1),
            "train_2proc": train_rate(data, Path(tmp) / "c", args.steps, 2, None),
        }
        run = Path(tmp) / "a"
        torch.set_num_threads(1)  # a rollout worker's policy runs batch 1: threads only contend
        report, _ = evaluate(run, episodes=args.episodes, seed=1000)
        rows["episode_seconds"] = report.wall_seconds / args.episodes
        rows["episode_steps"] = report.mean_length
        state = {k: v.contiguous() for k, v in load_policy(run).state_dict().items()}  # type: ignore[union-attr]
        rows["weights_bytes"] = sum(v.numel() * v.element_size() for v in state.values())
        start = time.perf_counter()
        for _ in range(20):
            load(save(state))
        rows["safetensors_round_trip_seconds"] = (time.perf_counter() - start) / 20
        rows["broadcast_seconds"] = broadcast_seconds(run)
        start = time.perf_counter()
        code = (f"from ilkit.policies import load_policy; from ilkit.envs.registry import make_env; "
                f"load_policy({str(run)!r}); make_env('fork').reset(seed=0)")
        subprocess.run([sys.executable, "-c", code], check=True)
        rows["worker_start_seconds"] = time.perf_counter() - start
    if args.json:
        print(json.dumps(rows))
    else:
        for key, value in rows.items():
            print(f"{key:32s} {value:.6g}")


if __name__ == "__main__":
    main()
