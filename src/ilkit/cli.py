"""The ``ilkit`` command line: train, distill, eval, diagnose, dagger, report, demo; the dataset commands
(collect, record, info, replay, edit) live in ``ilkit.cli_data``, ``ilkit bench ...`` in ``ilkit.cli_bench``,
``ilkit export|import ...`` in ``ilkit.cli_interop``.

Every command turns bad input into one line on stderr and exit code 2 (anything unforeseen into one
line and exit code 1; ``ILKIT_TRACEBACK=1`` shows its traceback); with ``--json`` the last line
printed is one JSON object.
"""

from __future__ import annotations

import errno
import logging
from dataclasses import dataclass
import os
import sys
from pathlib import Path
from typing import Optional

import typer

from ilkit import cli_data
from ilkit.cli_bench import bench_app
from ilkit.cli_interop import export_app, import_app
from ilkit.cli_common import ARGS_KEY, ConfigFile, EnvKwargs, JsonOut, LegacyCommand, SetItems, check_plot_path, resolve
from ilkit.cli_common import out as _out
from ilkit.errors import IlkitError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="ilkit: collect demonstrations, train behaviour-cloning policies, evaluate them.")
app.add_typer(bench_app, name="bench")
app.add_typer(export_app, name="export")
app.add_typer(import_app, name="import")


for _command in (cli_data.collect, cli_data.record, cli_data.info, cli_data.replay, cli_data.edit):
    app.command(cls=LegacyCommand)(_command)


@app.command(cls=LegacyCommand)
def train(
    ctx: typer.Context,
    dataset: Optional[Path] = typer.Argument(None, help="Dataset directory (omit with --resume: the run's own)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Run directory for the checkpoint, metrics.csv and train.json."),
    policy: Optional[str] = typer.Option(None, "--policy", help="Head: mse, gaussian, mdn, categorical, ar, diffusion, flow (policy.head)."),
    chunk: Optional[int] = typer.Option(None, "--chunk", help="Actions per prediction k (policy.chunk)."),
    steps: Optional[int] = typer.Option(None, "--steps", help="Gradient steps (train.steps)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Training seed (train.seed)."),
    execute: Optional[str] = typer.Option(None, "--execute", help="Default executor stored in the checkpoint (policy.execute)."),
    device: Optional[str] = typer.Option(None, "--device", help="cpu (default), cuda, cuda:N or auto: CUDA with bf16 autocast where present (train.device)."),
    resume: Optional[Path] = typer.Option(None, "--resume", help="Continue this killed run from its latest checkpoint "
                                          "(train.checkpoint_every steps apart), with its saved settings."),
    nproc: Optional[int] = typer.Option(None, "--nproc", help="Data-parallel training in N processes on this machine (DDP under "
                                        "torchrun; gloo on the CPU, NCCL with --device cuda); train.batch_size is the global batch."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Train a behaviour-cloning policy (or an ensemble) on a dataset (settings: ilkit.algos.bc.BCConfig; resumable)."""
    from ilkit.algos import distributed
    from ilkit.algos.bc import BCConfig
    from ilkit.api import resume_train, train as run_train

    if nproc is not None:
        _launch_train(ctx.meta[ARGS_KEY], nproc, resume, config, sets, {"train.batch_size": None, "train.device": device})
        return

    if resume is not None:
        given = [name for name, v in (("DATASET", dataset), ("--out", out), ("--policy", policy), ("--chunk", chunk), ("--steps", steps),
                                      ("--seed", seed), ("--execute", execute), ("--device", device), ("--config", config),
                                      ("--set", sets)) if v]
        if given:
            raise IlkitError(f"--resume {resume} continues with the run's saved settings (RUN/train.json) and dataset; "
                             f"drop {', '.join(given)}")
        from ilkit.config import load

        _, res = resume_train(resume)
        cfg, out = load(BCConfig, resume / "train.json"), resume
    else:
        if dataset is None or out is None:
            raise IlkitError("give DATASET and --out RUN (or --resume RUN)")
        cfg = resolve(BCConfig, config, sets, {"policy.head": policy, "policy.chunk": chunk, "train.steps": steps, "train.seed": seed,
                                               "policy.execute": execute, "train.device": device})
        _, res = run_train(dataset, out, config=cfg)
    p, ranks = cfg.policy, distributed.from_env()
    distributed.shutdown()
    if not ranks.main:  # rank 0 reports for all
        return
    obj = {"run": str(out), "policy": p.head, "steps": cfg.train.steps, "final_loss": res.losses[-1], "ensemble": cfg.ensemble.members,
           "train_seconds": res.seconds, "samples_per_s": res.samples_per_second, "processes": ranks.world}
    on = f" in {ranks.world} processes" if ranks.active else ""
    _out(obj, json_out, f"trained {p.head} for {cfg.train.steps} steps{on} in {res.seconds:.1f}s (final loss {res.losses[-1]:.4f}); saved {out}")


def _launch_train(args: list[str], nproc: int, resume: Optional[Path], config: Optional[Path], sets: Optional[list[str]],
                  flags: dict) -> None:
    """``ilkit train ... --nproc N``: the same command (without --nproc) in N ranks under torchrun on this
    machine; prints rank 0's output, or the ranks' first error line (its exit code: 2 for bad input)."""
    from ilkit.algos import distributed
    from ilkit.algos.bc import BCConfig
    from ilkit.api import check_processes

    if distributed.from_env().active or "TORCHELASTIC_RUN_ID" in os.environ:
        raise IlkitError("--nproc starts torchrun itself: under torchrun, drop --nproc")
    if nproc < 1:
        raise IlkitError(f"--nproc must be >= 1, got {nproc}")
    if resume is not None:
        from ilkit.config import load

        cfg = load(BCConfig, resume / "train.json") if (resume / "train.json").is_file() else None
    else:
        cfg = resolve(BCConfig, config, sets, flags)
    if cfg is not None:
        check_processes(cfg, nproc)  # before starting any process
    launched = distributed.launch(["train", *_without_option(args, "--nproc")], nproc)
    if launched.stdout:
        typer.echo(launched.stdout, nl=False)
    for line in launched.stderr.splitlines():  # rank 0's warnings; an error line is printed once, below
        if line != launched.error:
            typer.echo(line, err=True)
    if launched.error is not None:
        typer.echo(launched.error, err=True)
        raise typer.Exit(2 if ": error: " in launched.error else 1)


def _without_option(args: list[str], name: str) -> list[str]:
    """``args`` without ``name VALUE`` / ``name=VALUE``."""
    out, skip = [], False
    for arg in args:
        if skip:
            skip = False
        elif arg == name:
            skip = True
        elif not arg.startswith(f"{name}="):
            out.append(arg)
    return out


@app.command(cls=LegacyCommand)
def distill(
    run: Path = typer.Argument(..., help="Run directory of a trained flow policy (the teacher)."),
    out: Path = typer.Option(..., "--out", help="Run directory for the student (new or empty): a normal policy run."),
    data: Optional[Path] = typer.Option(None, "--data", help="Dataset whose windows the pairs are drawn for (default: the teacher's own)."),
    student_steps: Optional[int] = typer.Option(None, "--student-steps", help="The student's default sampling steps (default 1)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Reflow-distil a flow policy into a student that samples in 1-2 steps (settings: ilkit.algos.distill.DistillConfig)."""
    from ilkit.algos.distill import DistillConfig, distill as run_distill, load_teacher
    from ilkit.config import save
    from ilkit.data import Dataset
    from ilkit.policies.checkpoint import read_config

    cfg = resolve(DistillConfig, config, sets, {"student_steps": student_steps})
    load_teacher(run)  # a missing run or a non-flow one fails before anything is written
    if data is None:
        data = (read_config(run).get("dataset") or {}).get("path")
        if not data:
            raise IlkitError(f"run {run}: no training dataset recorded; give --data DIR")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise IlkitError(f"--out {out} already exists{' and is not empty' if out.is_dir() else ''}: choose another --out or remove it")
    ds = Dataset(data)
    out.mkdir(parents=True, exist_ok=True)
    save(cfg, out / "distill.json")
    student, res = run_distill(run, ds, out, cfg)
    obj = {"run": str(out), "teacher": str(run), "dataset": str(ds.root), "student_steps": cfg.student_steps,
           "teacher_steps": cfg.teacher_steps, "pairs": cfg.pairs, "steps": cfg.train.steps, "final_loss": res.losses[-1],
           "train_seconds": res.seconds}
    _out(obj, json_out, f"distilled {run} into {out}: {cfg.train.steps} steps on {cfg.pairs} pairs a window "
                        f"(teacher {cfg.teacher_steps} steps), final loss {res.losses[-1]:.4f}; it samples in "
                        f"{cfg.student_steps} step{'s' if cfg.student_steps > 1 else ''} (ilkit eval {out})")


@app.command("eval", cls=LegacyCommand)
def eval_cmd(
    run: Optional[Path] = typer.Argument(None, help="Run directory of a trained policy (omit with --expert)."),
    env: Optional[str] = typer.Option(None, "--env", help="ENV name (default: the policy's training env)."),
    expert: Optional[str] = typer.Option(None, "--expert", help="Evaluate the env's expert instead of a policy."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Episodes (default 50)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Episode i uses env seed seed+i (default 1000; same seeds for policy and expert)."),
    execute: Optional[str] = typer.Option(None, "--execute", help="open-loop, receding:M, temporal:m, blend:M; with --inference-delay wait:M, skip:M, async:M, rtc:M (M may be k or k/2)."),
    inference_delay: Optional[int] = typer.Option(None, "--inference-delay", help="Env steps a policy query takes; the env acts on the old chunk meanwhile (default 0)."),
    num_envs: Optional[int] = typer.Option(None, "--num-envs", help="Envs run in parallel, one process each (default 1: in this process)."),
    video: Optional[Path] = typer.Option(None, "--video", help="Save the first episodes (video_episodes, default 3) as .mp4 or .gif."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Save a trajectory plot (fork envs)."),
    shift: bool = typer.Option(False, "--shift", help="Distance of visited states to the demonstrations: out-of-support fraction, first exit step (--set shift_plot=FILE.png draws it)."),
    env_kwargs: Optional[list[str]] = EnvKwargs,
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Evaluate a policy (or the expert) on seeded episodes (settings: ilkit.eval.evaluate.EvalConfig)."""
    from ilkit.api import evaluate
    from ilkit.envs.registry import parse_env_kwargs
    from ilkit.eval.evaluate import EvalConfig
    from ilkit.eval.report import failed_line, table

    cfg = resolve(EvalConfig, config, sets, {"env": env, "expert": expert, "episodes": episodes, "seed": seed, "execute": execute,
                                             "inference_delay": inference_delay, "num_envs": num_envs,
                                             "env_kwargs": parse_env_kwargs(env_kwargs) or None, "shift": shift or None})
    check_plot_path(plot)
    check_plot_path(Path(cfg.shift_plot) if cfg.shift_plot else None, "shift_plot")
    render = cfg.video_episodes if video else 0
    if cfg.shift and (cfg.expert is not None or run is None):
        raise IlkitError("--shift measures a policy against its demonstrations: give a RUN directory, not --expert")
    report, results = evaluate(run, config=cfg, render_episodes=render)
    env = report.env
    if cfg.shift:
        from ilkit.policies.checkpoint import read_config

        _shift(report, results, read_config(run).get("dataset", {}), cfg.shift_plot)
    if video:
        from ilkit.envs.registry import make_env
        from ilkit.eval.video import save_video
        from ilkit.policies.checkpoint import read_config

        kwargs = cfg.env_kwargs  # a policy on its training env: under the options its demos were collected with
        if run is not None and cfg.env is None:
            kwargs = {**(read_config(run).get("dataset", {}).get("env_kwargs") or {}), **kwargs}
        fps = make_env(env, **kwargs).metadata.get("render_fps", 10)
        save_video([r.frames for r in results[:render]], video, fps=fps)
    if plot:
        from ilkit.eval.plots import save_fork_rollouts

        if not env.startswith("fork"):
            raise IlkitError(f"--plot draws fork scenes; env {env!r} has no trajectory plot yet")
        save_fork_rollouts({report.agent: results}, plot)
    row = report.to_json()
    cols = ["env", "agent", "episodes", "success_rate", "mean_return", "mean_length"]
    cols += [c for c in ("collision_rate", "final_coverage", "left_fraction", "right_fraction", "execute", "inference_delay",
                         "queries_per_episode", "ms_per_step", "out_of_support_fraction", "first_exit_step_median")
             if row.get(c) is not None]
    _out(row, json_out, table([row], cols) + failed_line(report.failed_seeds, report.episodes))


def _shift(report, results, trained_on: dict, plot: str | None) -> None:
    """Adds ``--shift``'s figures (``ilkit.eval.shift``) to ``report.extra``, against the run's own dataset."""
    from dataclasses import asdict

    from ilkit.data import Dataset
    from ilkit.data.support import Support
    from ilkit.eval.shift import save_shift_plot, shift_report

    if not trained_on.get("path") or not Path(trained_on["path"]).is_dir():
        raise IlkitError(f"--shift needs the run's training dataset, which is not at {trained_on.get('path')!r}")
    support = Support.from_dataset(Dataset(trained_on["path"]))
    shift_rep, dists = shift_report(support, results)
    report.extra.update({k: v for k, v in asdict(shift_rep).items() if k != "per_episode"})
    if plot:
        report.extra["shift_plot"] = save_shift_plot(dists, results, support.threshold, plot)


@app.command(cls=LegacyCommand)
def diagnose(
    dataset: Path = typer.Argument(..., help="Dataset directory."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Save the most multimodal states' action clouds (.png)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Does this data need an expressive head? How multimodal the actions are given the state
    (settings: ilkit.eval.diagnose.DiagnoseConfig)."""
    from dataclasses import asdict

    from ilkit.data import Dataset
    from ilkit.eval.diagnose import DiagnoseConfig, diagnose_dataset

    cfg = resolve(DiagnoseConfig, config, sets, {})
    check_plot_path(plot)
    d = diagnose_dataset(Dataset(dataset), cfg, log=None if json_out else lambda m: typer.echo(m, err=True),
                         plot=str(plot) if plot else None)
    where = "".join(f"\n  episode {t['episode']} step {t['step']}: {t['modes']:.2f} modes, weights {t['weights']}" for t in d.top[:5])
    text = (f"{dataset}: {d.episodes} episodes, {d.states} states read; multimodal fraction {d.multimodal_fraction:.3f}, "
            f"modes q50/q90/q99 {d.modes_quantiles['q50']:.2f}/{d.modes_quantiles['q90']:.2f}/{d.modes_quantiles['q99']:.2f}"
            + (f"\nmost multimodal:{where}" if where else "") + f"\n{d.recommendation}" + (f"\nfigure: {plot}" if plot else ""))
    _out({**asdict(d), "plot": str(plot) if plot else None}, json_out, text)


@app.command(cls=LegacyCommand)
def dagger(
    env: Optional[str] = typer.Argument(None, help="ENV name (omit with --resume: the run's own env)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Run directory (created); dagger.json there holds the resolved config."),
    policy: Optional[str] = typer.Option(None, "--policy", help="Head name (policy.head; default mse)."),
    rounds: Optional[int] = typer.Option(None, "--rounds", help="Rounds after round 0 (default 5; with --resume: the new total)."),
    demos: Optional[int] = typer.Option(None, "--demos", help="Initial expert episodes to collect (default 20)."),
    gate: Optional[str] = typer.Option(None, "--gate", help="none (DAgger), auto (HG-DAgger, simulated supervisor) or human (gate.kind)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Seed of demos, rollouts and training (default 0)."),
    device: Optional[str] = typer.Option(None, "--device", help="--gate human: keyboard (Space takes over), gamepad (RB) or mouse (button 1)."),
    fps: Optional[float] = typer.Option(None, "--fps", help="--gate human: control steps a second (default: the env's rate, at most 30)."),
    gate_mode: Optional[str] = typer.Option(None, "--gate-mode", help="--gate human: hold (drive while held) or toggle (press on, press off)."),
    resume: Optional[Path] = typer.Option(None, "--resume", help="Continue this run after its last finished round (only --rounds may change)."),
    env_kwargs: Optional[list[str]] = EnvKwargs,
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """DAgger / HG-DAgger: roll out, relabel with the expert, aggregate, retrain, evaluate (resumable;
    settings: ilkit.algos.dagger.DaggerConfig)."""
    from ilkit.algos.dagger import DaggerConfig, DaggerRun
    from ilkit.algos.dagger.report import round_line
    from ilkit.cli_common import resolve_data
    from ilkit.config import from_dict
    from ilkit.envs.registry import parse_env_kwargs
    from ilkit.eval.report import table

    person = [name for name, v in (("--device", device), ("--fps", fps), ("--gate-mode", gate_mode)) if v is not None]
    if resume is not None:
        given = [name for name, v in (("--out", out), ("--policy", policy), ("--demos", demos), ("--gate", gate), ("--seed", seed),
                                      ("--device", device), ("--fps", fps), ("--gate-mode", gate_mode),
                                      ("--env-kwargs", env_kwargs), ("--config", config), ("--set", sets)) if v]
        if given:
            raise IlkitError(f"--resume {resume} continues with the run's saved settings (RUNDIR/dagger.json); "
                             f"drop {', '.join(given)} (only --rounds may change)")
        run = DaggerRun.resume(resume, rounds=rounds)
        if env is not None and env != run.cfg.env:
            raise IlkitError(f"--resume {resume}: the run is on env {run.cfg.env!r}, not {env!r}")
    else:
        if out is None:
            raise IlkitError("give ENV and --out RUNDIR (or --resume RUNDIR)")
        if (out / "dagger.json").exists():
            raise IlkitError(f"--out {out} already holds a DAgger run: use --resume {out} or another --out")
        if gate not in (None, "none", "auto", "human"):
            raise IlkitError(f"--gate {gate!r}: use none, auto or human")
        flags = {"env": env, "policy.head": policy, "rounds": rounds, "demos": demos, "seed": seed,
                 "device": device, "fps": fps, "gate.mode": gate_mode,
                 "env_kwargs": parse_env_kwargs(env_kwargs) or None, "gate.kind": gate if gate not in (None, "none") else None}
        sets = list(sets or []) + (["gate=null"] if gate == "none" else [])
        data = resolve_data(config, sets, flags)
        if data.get("env") is None:
            raise IlkitError("give ENV (or env: in --config) and --out RUNDIR (or --resume RUNDIR)")
        human = isinstance(data.get("gate"), dict) and data["gate"].get("kind") == "human"
        if person and not human:
            raise IlkitError(f"{', '.join(person)} set how a person takes over: they need --gate human")
        if human:
            data.setdefault("num_envs", 1)  # one person, one window (``--set num_envs=N`` > 1 is refused)
        cfg = from_dict(DaggerConfig, data, str(config) if config is not None else "settings")
        run = DaggerRun(cfg, out)
    rows = run.run(progress=None if json_out else lambda r: typer.echo(round_line(r)))
    cols = ["round", "beta", "expert_labels", "success_rate", "mean_return", "disagreement", "rollout_disagreement",
            "out_of_support_fraction", "interventions"]
    root = str(run.root)
    stopped = "" if run.stopped is None else f"\nthe operator stopped the run: {run.stopped}; ilkit dagger --resume {root} continues"
    _out({"run": root, "rounds": rows, "stopped": run.stopped}, json_out, (table(rows, cols) if rows else "") + stopped)



@app.command(cls=LegacyCommand)
def report(
    path: Path = typer.Argument(..., help="A run directory (from ilkit train) or a bench results .json file."),
    out: Optional[Path] = typer.Option(None, "--out", help="The .html page to write (default RUN/report.html, or the JSON's name with .html)."),
    episodes: int = typer.Option(10, "--episodes", help="A run: evaluation episodes made for the page (0: no evaluation)."),
    seed: int = typer.Option(1000, "--seed", help="A run: episode i uses env seed seed+i (the expert too)."),
    videos: int = typer.Option(2, "--videos", help="A run: GIFs of the first episodes."),
    failed_videos: int = typer.Option(3, "--failed-videos", help="A run: GIFs of the first failed episodes."),
    env_kwargs: Optional[list[str]] = EnvKwargs,
    json_out: bool = JsonOut,
) -> None:
    """Write one self-contained HTML page for a run (config, curves, evaluation, GIFs, actions) or a bench's results."""
    from ilkit.envs.registry import parse_env_kwargs
    from ilkit.eval.report_html import write_report

    target = write_report(path, out, episodes=episodes, seed=seed, videos=videos, failed_videos=failed_videos,
                          env_kwargs=parse_env_kwargs(env_kwargs))
    size = target.stat().st_size
    _out({"report": str(target), "bytes": size}, json_out, f"wrote {target} ({size / 1024:.0f} KiB)")

@dataclass
class DemoConfig:
    """``ilkit demo``'s settings: Fork demos -> MSE and MDN -> both evaluated against the expert."""

    demos: int = 100
    """Expert episodes to collect (seeds 0..demos-1)."""
    steps: int = 3000
    """Training steps per policy."""
    episodes: int = 100
    """Evaluation episodes per agent."""
    seed: int = 0
    """Training seed."""


@app.command(cls=LegacyCommand)
def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="Where the dataset, runs and figures go."),
    demos: Optional[int] = typer.Option(None, "--demos", help="Expert episodes to collect (default 100)."),
    steps: Optional[int] = typer.Option(None, "--steps", help="Training steps per policy (default 3000)."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Evaluation episodes per agent (default 100)."),
    seed: Optional[int] = typer.Option(None, "--seed"),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """The main job: Fork demos -> train -> evaluate -> table and figures."""
    from dataclasses import asdict

    from ilkit.demo import run_demo

    cfg = resolve(DemoConfig, config, sets, {"demos": demos, "steps": steps, "episodes": episodes, "seed": seed})
    rows, text = run_demo(out, **asdict(cfg))
    _out({"demo": str(out), "rows": rows}, json_out, text)


def main() -> None:
    """Console entry point: IlkitError and bad paths become one line on stderr naming the command, exit code 2."""
    logging.basicConfig(format="ilkit: warning: %(message)s", level=logging.WARNING, stream=sys.stderr)
    try:
        rc = app(prog_name="ilkit", standalone_mode=False)  # usage errors come back as exceptions, not typer's boxed message
    except IlkitError as e:
        typer.echo(_error_line(_command_path(sys.argv[1:]), str(e)), err=True)
        sys.exit(2)
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError, FileExistsError, PermissionError) as e:
        typer.echo(_error_line(_command_path(sys.argv[1:]), f"{e.filename or ''}: {e.strerror}"), err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        typer.echo("ilkit: interrupted", err=True)
        sys.exit(130)
    except Exception as e:  # noqa: BLE001 - anything else is a bug or an unforeseen input: still one line
        if _is_click_error(e):
            _click_error(e)
        if isinstance(e, OSError) and e.errno in _DISK_ERRORS:
            typer.echo(_error_line(_command_path(sys.argv[1:]), f"{str(e.filename) + ': ' if e.filename else ''}{e.strerror or e}"), err=True)
            sys.exit(2)
        if os.environ.get("ILKIT_TRACEBACK"):
            raise
        first = (str(e).splitlines() or [""])[0][:300]
        typer.echo(f"ilkit: internal error: {type(e).__name__}: {first} (rerun with ILKIT_TRACEBACK=1 for the traceback)", err=True)
        sys.exit(1)
    sys.exit(rc if isinstance(rc, int) else 0)


_DISK_ERRORS = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM}
"""A disk full, a file-size limit, a read-only or forbidden place: the machine's state, not a bug, so one line and exit 2."""


def _command_path(args: list[str]) -> str:
    """``ilkit`` and the (sub)command names ARGS start with, e.g. ``ilkit bench dagger``: what an error line names."""
    command, path = typer.main.get_command(app), ["ilkit"]
    for arg in args:
        command = getattr(command, "commands", {}).get(arg)
        if command is None:
            break
        path.append(arg)
    return " ".join(path)


def _error_line(command: str, message: str) -> str:
    """``COMMAND: error: MESSAGE``, without the command's name a second time where MESSAGE starts with it."""
    for prefix in (f"{command}: ", f"{command.removeprefix('ilkit ')}: "):
        message = message.removeprefix(prefix)
    return f"{command}: error: {message}"


def _is_click_error(e: Exception) -> bool:
    """A click (or typer's vendored click) usage or parameter error: it knows its exit code and message."""
    return isinstance(getattr(e, "exit_code", None), int) and callable(getattr(e, "format_message", None))


def _click_error(e: Exception) -> None:
    """Prints a usage error as one line naming the command (a bare group's help as its help), and exits."""
    ctx = getattr(e, "ctx", None)
    where = ctx.command_path if ctx is not None else "ilkit"
    if type(e).__name__ == "NoArgsIsHelpError":  # ``ilkit`` or ``ilkit bench`` alone: their help, as before
        typer.echo(e.format_message().rstrip("\n"))  # type: ignore[attr-defined]
    else:
        hint = f" (see '{where} --help')" if ctx is not None else ""
        message = " ".join(e.format_message().split())  # type: ignore[attr-defined]
        typer.echo(f"{where}: error: {message}{hint}", err=True)
    sys.exit(e.exit_code)  # type: ignore[attr-defined]


if __name__ == "__main__":
    main()
