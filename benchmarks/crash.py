"""Fault injection: SIGKILL ilkit's long commands at random moments, then check what is on disk.

Each trial picks a command (collect, record with scripted key events, train, dagger, export lerobot /
robomimic / minari), starts it as a child process, kills it (SIGKILL, its whole process group) after a
random delay between 0 and 1.1 times the command's shortest uninterrupted run so far, and checks the disk:

    - a dataset opens; every committed episode loads and equals the reference run's episode of the
      same index (arrays, seed, success, source, tags); the episode in progress is not visible (an
      uncommitted file is reported in ``Dataset.problems`` and ignored);
    - a training run is never presented as finished (config.json) unless it is the finished one, and
      its checkpoint is at a multiple of ``checkpoint_every``;
    - an export is absent or complete, never half of one;
    - the lock the dead process held does not block the next writer (the resume takes it);

then resumes (``--resume``, or the command again for what is missing) and compares the result with the
uninterrupted reference: the same episodes, rounds, files, and bitwise the same final weights.

Children are forked from this process once it has imported ilkit, torch and the envs, so a child's
kill lands in the command's work, not in Python's imports (``--spawn``: a fresh interpreter per child,
as a shell starts it). Everything runs on one thread (OMP_NUM_THREADS=1), which the bitwise checks need.

    OMP_NUM_THREADS=1 python benchmarks/crash.py --trials 300 [--kinds train,dagger] [--seed 0] [--json]

Prints one line per outcome class with its count and exits 1 if any trial failed (its folder is kept).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import sys
import tempfile
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402

KINDS = ("collect", "record", "train", "dagger", "export-lerobot", "export-robomimic", "export-minari")
EPISODES, RECORD_EPISODES, TRAIN_STEPS, EVERY = 6, 3, 300, 40
TRAIN_ARGS = ["--steps", str(TRAIN_STEPS), "--set", f"train.checkpoint_every={EVERY}", "--set", "train.batch_size=32",
              "--set", "policy.hidden=32", "--set", "policy.depth=1", "--set", "train.log_every=25", "--set", "train.progress=false"]
DAGGER_ARGS = ["--rounds", "1", "--demos", "2", "--seed", "0", "--set", "per_round=2", "--set", "eval_episodes=1",
               "--set", "num_envs=1", "--set", "train.steps=30", "--set", "train.batch_size=32", "--set", "policy.hidden=16",
               "--set", "policy.depth=1"]
# Fork, one episode every 12 polls: start (n), steer right for 5 steps, mark success (Return), save (n).
RECORD_SCRIPT = {0: [("down", "n")], 1: [("down", "RIGHT")], 6: [("up", "RIGHT")], 10: [("down", "RETURN")], 11: [("down", "n")]}
VOLATILE_TAGS = ("seconds", "elapsed", "duration", "fps", "time", "wall", "samples_per_s", "latency", "date", "created")


class Failure(Exception):
    """A broken promise: what is on disk after a kill, or a resumed run's result, is wrong."""


# ---- children ------------------------------------------------------------------------------------------------
def run_cli(argv: list[str], scripted: bool) -> int:
    """Runs ``ilkit ARGV`` in this process (a child): its exit code."""
    from ilkit.cli import main

    if scripted:
        _install_scripted_window()
    sys.argv = ["ilkit", *argv]
    try:
        main()
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except BaseException:  # noqa: BLE001 - a child reports, never returns into the harness
        traceback.print_exc()
        return 1
    return 0


def _install_scripted_window() -> None:
    """``ilkit record``'s window, fed key events by poll count (RECORD_SCRIPT) instead of a person."""
    import pygame

    import ilkit.collect.window as window

    class Scripted(window.Window):
        def poll(self):  # type: ignore[no-untyped-def]
            self.n = getattr(self, "n", -2) + 1  # two polls of reset before the first episode
            for kind, key in RECORD_SCRIPT.get(self.n % 12, []) if self.n >= 0 else []:
                code = getattr(pygame, f"K_{key}")
                pygame.event.post(pygame.event.Event(pygame.KEYDOWN if kind == "down" else pygame.KEYUP, key=code, mod=0,
                                                     unicode="", scancode=0))
            return super().poll()

    window.Window = Scripted  # type: ignore[misc]


@dataclass
class Child:
    pid: int
    started: float


def start(argv: list[str], log: Path, *, scripted: bool, spawn: bool) -> Child:
    """Starts ``ilkit ARGV`` in its own process group, its output into ``log``."""
    if spawn:
        import subprocess

        with open(log, "wb") as f:
            p = subprocess.Popen([sys.executable, __file__, "--child", json.dumps([argv, scripted])], stdout=f, stderr=f,
                                 start_new_session=True)
        return Child(p.pid, time.perf_counter())
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        code = 1
        try:
            os.setpgid(0, 0)
            fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            code = run_cli(argv, scripted)
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    return Child(pid, time.perf_counter())


def wait(child: Child, kill_after: float | None = None, timeout: float = 300.0) -> int | None:
    """The child's exit code, or None if it was killed after ``kill_after`` seconds (its whole group)."""
    while True:
        pid, status = os.waitpid(child.pid, os.WNOHANG)
        if pid:
            return os.waitstatus_to_exitcode(status)
        elapsed = time.perf_counter() - child.started
        if (kill_after is not None and elapsed >= kill_after) or elapsed > timeout:
            try:
                os.killpg(child.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            _, status = os.waitpid(child.pid, 0)
            code = os.waitstatus_to_exitcode(status)
            return None if code == -signal.SIGKILL else code
        time.sleep(0.002)


def run(argv: list[str], work: Path, name: str, *, scripted: bool = False, spawn: bool = False) -> None:
    """``ilkit ARGV`` to its end; a Failure with its last output line if it does not exit 0."""
    log = work / f"{name}.log"
    code = wait(start(argv, log, scripted=scripted, spawn=spawn))
    if code != 0:
        tail = (log.read_text(errors="replace").strip().splitlines() or ["(no output)"])[-1]
        raise Failure(f"{name} `ilkit {' '.join(argv)}` exited {code}: {tail[:300]}")


# ---- comparisons ---------------------------------------------------------------------------------------------
def _tags(tags: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in tags.items() if not any(w in k for w in VOLATILE_TAGS)}


def same_episode(a: Any, b: Any, where: str) -> None:
    for name in ("obs", "action", "reward", "terminated", "truncated"):
        if not np.array_equal(getattr(a, name), getattr(b, name)):
            raise Failure(f"{where}: {name} differs from the reference")
    if set(a.extra) != set(b.extra) or any(not np.array_equal(a.extra[k], b.extra[k]) for k in a.extra):
        raise Failure(f"{where}: extra columns differ from the reference")
    ma, mb = a.meta, b.meta
    if (ma.seed, ma.success, ma.source, ma.interface, ma.length, _tags(ma.tags)) != (
            mb.seed, mb.success, mb.source, mb.interface, mb.length, _tags(mb.tags)):
        raise Failure(f"{where}: metadata differs from the reference ({ma} vs {mb})")


def check_dataset(path: Path, ref: Path, *, complete: bool) -> tuple[int, list[str]]:
    """Opens ``path``: every committed episode equals ``ref``'s of the same index (all of them when
    ``complete``); returns how many are committed and the problems the dataset reported."""
    from ilkit.data import Dataset

    ds, want = Dataset(path), Dataset(ref)
    if len(ds) > len(want) or (complete and len(ds) != len(want)):
        raise Failure(f"{path}: {len(ds)} episodes, the reference has {len(want)}")
    for i in range(len(ds)):
        same_episode(ds.load_episode(i), want.load_episode(i), f"{path} episode {i}")
    return len(ds), list(ds.problems)


def same_tree(a: Path, b: Path) -> None:
    """The files under ``a`` and ``b`` hold the same data (JSON, parquet, HDF5 compared by content)."""
    fa = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file() and p.relative_to(a).parts[0] != "tb")
    fb = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file() and p.relative_to(b).parts[0] != "tb")
    if fa != fb:
        raise Failure(f"{a}: files {[str(p) for p in fa]} differ from the reference's {[str(p) for p in fb]}")
    for rel in fa:
        if _content(a / rel) != _content(b / rel):
            raise Failure(f"{a / rel}: content differs from the reference")


def _content(path: Path) -> Any:
    if path.suffix == ".json":
        obj = json.loads(path.read_text())
        return _drop_volatile(obj)
    if path.suffix == ".csv":
        import csv

        with open(path, newline="") as f:
            return [_drop_volatile(row) for row in csv.DictReader(f)]
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pylist()
    if path.suffix in (".hdf5", ".h5"):
        import h5py

        out: dict[str, Any] = {}
        with h5py.File(path, "r") as f:
            f.visititems(lambda name, obj: out.__setitem__(name, (obj[()].tolist() if isinstance(obj, h5py.Dataset) else None,
                                                                  {k: str(v) for k, v in obj.attrs.items()})))
            out["/"] = {k: str(v) for k, v in f.attrs.items()}
        return out
    return path.read_bytes()


def _drop_volatile(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _drop_volatile(v) for k, v in obj.items() if not any(w in k for w in VOLATILE_TAGS)}
    if isinstance(obj, list):
        return [_drop_volatile(v) for v in obj]
    return obj


def same_weights(a: Path, b: Path) -> None:
    from safetensors.torch import load_file

    wa, wb = load_file(str(a)), load_file(str(b))
    if wa.keys() != wb.keys() or any(not (wa[k] == wb[k]).all() for k in wa):
        raise Failure(f"{a}: weights differ from the reference's")


# ---- the commands --------------------------------------------------------------------------------------------
@dataclass
class Kind:
    """One command under test: how to start it, check it after a kill, resume it and compare it."""

    name: str
    argv: Callable[[Path, Path], list[str]]  # (work, source dataset) -> argv
    check: Callable[[Path, Path], tuple[str, list[str]]]  # (work, ref work) -> (state class, notes); raises Failure
    resume: Callable[[Path, Path], list[str] | None]  # (work, source) -> argv of the resume (None: nothing to do)
    compare: Callable[[Path, Path], None]  # (work, ref work) after the resume
    scripted: bool = False


def _collect_check(work: Path, ref: Path) -> tuple[str, list[str]]:
    if not (work / "d" / "meta" / "info.json").is_file():
        return "no dataset yet", []
    n, problems = check_dataset(work / "d", ref / "d", complete=False)
    return ("all committed" if n == EPISODES else f"{'none' if n == 0 else 'some'} committed"), problems


def _collect_resume(work: Path, src: Path) -> list[str] | None:
    return ["collect", "fork", "--out", str(work / "d"), "--episodes", str(EPISODES), "--seed", "0", "--resume"]


def _record_check(work: Path, ref: Path) -> tuple[str, list[str]]:
    if not (work / "d" / "meta" / "info.json").is_file():
        return "no dataset yet", []
    n, problems = check_dataset(work / "d", ref / "d", complete=False)
    return ("all committed" if n == RECORD_EPISODES else f"{'none' if n == 0 else 'some'} committed"), problems


def _record_argv(work: Path, resume_from: int | None = None) -> list[str]:
    base = ["record", "fork", "--out", str(work / "d"), "--fps", "50", "--operator", "crash"]
    if resume_from is None:
        return base + ["--episodes", str(RECORD_EPISODES)]
    return base + ["--resume", "--episodes", str(RECORD_EPISODES - resume_from)]


def _record_resume(work: Path, src: Path) -> list[str] | None:
    from ilkit.data import Dataset

    if not (work / "d" / "meta" / "info.json").is_file():
        shutil.rmtree(work / "d", ignore_errors=True)  # (a kill inside Dataset.create: record refuses no folder, but start clean)
        return _record_argv(work)
    have = len(Dataset(work / "d"))
    return None if have == RECORD_EPISODES else _record_argv(work, have)


def _train_check(work: Path, ref: Path) -> tuple[str, list[str]]:
    from ilkit.algos import train_state as ts

    run = work / "run"
    if (run / "config.json").is_file():
        if ts.state_path(run).is_file():
            return "final files written, checkpoint not yet removed", []
        same_weights(run / "model.safetensors", ref / "run" / "model.safetensors")
        return "finished", []
    if (run / "model.safetensors").is_file():
        notes = ["weights written without config.json: not loadable as a policy"]
    else:
        notes = []
    state = ts.load_state(run) if run.is_dir() else None
    if state is None:
        return "no checkpoint yet", notes
    if state.step % EVERY or not 0 < state.step < TRAIN_STEPS:
        raise Failure(f"{run}: checkpoint at step {state.step}, not a multiple of {EVERY} below {TRAIN_STEPS}")
    return "checkpointed", notes + [f"lost < {EVERY} steps"]


def _train_resume(work: Path, src: Path) -> list[str] | None:
    from ilkit.algos.bc import finished_run

    run = work / "run"
    if finished_run(run):
        return None
    if (run / "train.json").is_file():
        return ["train", "--resume", str(run)]
    return ["train", str(src), "--out", str(run), *TRAIN_ARGS]


def _train_compare(work: Path, ref: Path) -> None:
    same_weights(work / "run" / "model.safetensors", ref / "run" / "model.safetensors")
    same_tree(work / "run", ref / "run")  # config.json (timings aside), metrics.csv rows, train.json


def _dagger_check(work: Path, ref: Path) -> tuple[str, list[str]]:
    run = work / "run"
    notes: list[str] = []
    if not (run / "dagger.json").is_file():
        return "no run yet", notes
    rounds = [json.loads(line) for line in (run / "rounds.jsonl").read_text().splitlines()] if (run / "rounds.jsonl").is_file() else []
    want = [json.loads(line) for line in (ref / "run" / "rounds.jsonl").read_text().splitlines()]
    if rounds != want[:len(rounds)]:
        raise Failure(f"{run}: rounds.jsonl differs from the reference's first {len(rounds)} rows")
    problems: list[str] = []
    for part in ("demos", "rollouts"):
        if (run / part / "meta" / "info.json").is_file():
            problems += check_dataset(run / part, ref / "run" / part, complete=False)[1]
    state = {0: "demos or round 0", 1: "round 1"}.get(len(rounds), "finished")
    return state, notes + problems


def _dagger_resume(work: Path, src: Path) -> list[str] | None:
    run = work / "run"
    if (run / "dagger.json").is_file():
        return ["dagger", "--resume", str(run)]
    return ["dagger", "fork", "--out", str(run), *DAGGER_ARGS]


def _dagger_compare(work: Path, ref: Path) -> None:
    from ilkit.data import Dataset

    run, want = work / "run", ref / "run"
    if (run / "rounds.jsonl").read_text() != (want / "rounds.jsonl").read_text():
        raise Failure(f"{run}: rounds.jsonl differs from the reference's")
    same_weights(run / "model.safetensors", want / "model.safetensors")
    check_dataset(run / "demos", want / "demos", complete=True)
    check_dataset(run / "rollouts", want / "rollouts", complete=True)
    listed = [[i for i in Dataset(d / "rollouts").episodes[j].tags["corrections"]] for d in (run, want)
              for j in range(len(Dataset(d / "rollouts")))]
    half = len(listed) // 2
    corr, corr_ref = Dataset(run / "corrections"), Dataset(want / "corrections")
    for mine, theirs in zip(listed[:half], listed[half:]):  # the labels the rollouts commit (orphans are ignored)
        if len(mine) != len(theirs):
            raise Failure(f"{run}: a rollout lists {len(mine)} corrections, the reference's {len(theirs)}")
        for i, j in zip(mine, theirs):
            same_episode(corr.load_episode(i), corr_ref.load_episode(j), f"{run}/corrections episode {i}")


def _export_kind(fmt: str) -> Kind:
    target = {"lerobot": "x", "robomimic": "x.hdf5", "minari": "m/crash-v0"}[fmt]

    def argv(work: Path, src: Path) -> list[str]:
        return ["export", fmt, str(src), "--out", str(work / target)]

    def check(work: Path, ref: Path) -> tuple[str, list[str]]:
        out = work / target
        hidden = [p.name for p in out.parent.glob(".*")] if out.parent.is_dir() else []
        notes = [f"left a hidden staging {'file' if fmt == 'robomimic' else 'folder'} beside the output"] if hidden else []
        if not out.exists():
            return "no output", notes
        if out.is_dir() and not any(out.iterdir()):
            return "empty output folder", notes
        _same(out, ref / target)
        return "complete", notes

    def resume(work: Path, src: Path) -> list[str] | None:
        out = work / target
        if out.exists() and (out.is_file() or any(out.iterdir())):
            return None
        return argv(work, src)

    def compare(work: Path, ref: Path) -> None:
        _same(work / target, ref / target)

    def _same(a: Path, b: Path) -> None:
        if a.is_file():
            if _content(a) != _content(b):
                raise Failure(f"{a}: content differs from the reference")
        else:
            same_tree(a, b)

    return Kind(f"export-{fmt}", argv, check, resume, compare)


def kinds() -> dict[str, Kind]:
    return {k.name: k for k in [
        Kind("collect", lambda w, s: ["collect", "fork", "--out", str(w / "d"), "--episodes", str(EPISODES), "--seed", "0"],
             _collect_check, _collect_resume, lambda w, r: check_dataset(w / "d", r / "d", complete=True) and None),
        Kind("record", lambda w, s: _record_argv(w), _record_check, _record_resume,
             lambda w, r: check_dataset(w / "d", r / "d", complete=True) and None, scripted=True),
        Kind("train", lambda w, s: ["train", str(s), "--out", str(w / "run"), *TRAIN_ARGS], _train_check, _train_resume,
             _train_compare),
        Kind("dagger", lambda w, s: ["dagger", "fork", "--out", str(w / "run"), *DAGGER_ARGS], _dagger_check, _dagger_resume,
             _dagger_compare),
        *(_export_kind(f) for f in ("lerobot", "robomimic", "minari")),
    ]}


# ---- trials --------------------------------------------------------------------------------------------------
@dataclass
class Trial:
    kind: str
    delay: float
    killed: bool
    state: str = ""
    notes: list[str] = field(default_factory=list)
    failure: str | None = None
    seconds: float = 0.0
    ran: float = 0.0  # how long the first child ran (to its end, when it was not killed)

    @property
    def outcome(self) -> str:
        if self.failure is not None:
            return f"FAIL {self.kind}: {self.failure}"
        how = f"killed, {self.state}" if self.killed else "finished before the kill"
        return f"ok   {self.kind}: {how}" + "".join(f"; {n}" for n in sorted(set(self.notes)))


def references(root: Path, chosen: list[str], spawn: bool) -> tuple[Path, dict[str, float]]:
    """The source dataset and each command's uninterrupted run (and how long it took)."""
    table = kinds()
    src = root / "source"
    run(["collect", "fork", "--out", str(src), "--episodes", "4", "--seed", "100"], root, "source", spawn=spawn)
    seconds = {}
    for name in chosen:
        work = root / "ref" / name
        work.mkdir(parents=True)
        t0 = time.perf_counter()
        run(table[name].argv(work, src), work, "ref", scripted=table[name].scripted, spawn=spawn)
        seconds[name] = time.perf_counter() - t0
    return src, seconds


def trial(root: Path, src: Path, kind: Kind, delay: float, index: int, spawn: bool) -> Trial:
    work = root / "trials" / f"{index:04d}-{kind.name}"
    work.mkdir(parents=True)
    ref = root / "ref" / kind.name
    t0 = time.perf_counter()
    child = start(kind.argv(work, src), work / "killed.log", scripted=kind.scripted, spawn=spawn)
    code = wait(child, kill_after=delay)
    t = Trial(kind.name, delay, killed=code is None, ran=time.perf_counter() - t0)
    try:
        if code not in (None, 0):
            raise Failure(f"exited {code} before the kill: {(work / 'killed.log').read_text(errors='replace').strip()[-300:]}")
        t.state, t.notes = kind.check(work, ref)
        if t.notes and any("ignoring" in n for n in t.notes):
            t.notes = [("an uncommitted file reported and ignored" if "ignoring" in n else n) for n in t.notes]
        argv = kind.resume(work, src)
        if argv is not None:
            run(argv, work, "resume", scripted=kind.scripted, spawn=spawn)
        kind.compare(work, ref)
    except Failure as e:
        t.failure = str(e)
    except Exception as e:  # noqa: BLE001 - a crash of the check itself (e.g. a dataset that does not open) is a failure
        t.failure = f"{type(e).__name__}: {str(e).splitlines()[0][:300] if str(e) else ''}"
    t.seconds = time.perf_counter() - t0
    if t.failure is None:
        shutil.rmtree(work, ignore_errors=True)
    return t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--kinds", default=",".join(KINDS), help=f"comma-separated, of {', '.join(KINDS)}")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workdir", type=Path, default=None, help="Kept afterwards (default: a temporary folder, kept only on failure).")
    ap.add_argument("--spawn", action="store_true", help="A fresh interpreter per child instead of a fork of this one.")
    ap.add_argument("--json", action="store_true", help="Print one JSON object last.")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        cli_argv, scripted = json.loads(args.child)
        return run_cli(cli_argv, scripted)
    chosen = [k.strip() for k in args.kinds.split(",") if k.strip()]
    unknown = [k for k in chosen if k not in KINDS]
    if unknown:
        ap.error(f"unknown kinds {unknown}: use {', '.join(KINDS)}")
    import torch

    import ilkit.cli  # noqa: F401 - the zygote: children start with ilkit, torch and the envs imported
    import ilkit.algos.dagger  # noqa: F401
    import ilkit.collect.record  # noqa: F401
    import ilkit.collect.window  # noqa: F401
    import ilkit.data.interop.lerobot  # noqa: F401
    import ilkit.data.interop.minari  # noqa: F401
    import ilkit.data.interop.robomimic  # noqa: F401

    import h5py  # noqa: F401
    import matplotlib.pyplot  # noqa: F401 - DAgger's plots
    import minari  # noqa: F401
    torch.set_num_threads(1)
    torch.optim.AdamW([torch.zeros(1, requires_grad=True)])  # (its first construction imports torch._dynamo: seconds)
    root = args.workdir or Path(tempfile.mkdtemp(prefix="ilkit-crash-"))
    root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    src, ref_seconds = references(root, chosen, args.spawn)
    rng = random.Random(args.seed)
    table = kinds()
    trials = []
    duration = dict(ref_seconds)  # the shortest a command has taken to its end: where kills are drawn
    for i in range(args.trials):
        name = chosen[i % len(chosen)]  # every kind in turn; the kill moment at random
        t = trial(root, src, table[name], rng.uniform(0.0, 1.1 * duration[name]), i, args.spawn)
        if not t.killed:
            duration[name] = min(duration[name], t.ran)
        trials.append(t)
    counts = Counter(t.outcome for t in trials)
    failed = [t for t in trials if t.failure is not None]
    total = time.perf_counter() - t0
    for outcome, n in sorted(counts.items()):
        print(f"{n:5d}  {outcome}")
    print(f"{len(trials)} trials ({len(failed)} failed) in {total:.0f} s; uninterrupted runs: "
          + ", ".join(f"{k} {v:.2f} s" for k, v in ref_seconds.items()) + f"; workdir {root}")
    if not failed and args.workdir is None:
        shutil.rmtree(root, ignore_errors=True)
    if args.json:
        print(json.dumps({"trials": len(trials), "failed": len(failed), "seconds": total, "reference_seconds": ref_seconds,
                          "outcomes": dict(counts), "workdir": str(root)}))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
