"""``ilkit bench ...``: one command per benchmark; each prints a table, ``--json`` one JSON object last.

Every bench reads its config dataclass (``--config FILE``, then its few flags, then ``--set key=value``);
imports of the benchmarks themselves happen inside each command, so ``--help`` needs no torch import.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ilkit.cli_common import ConfigFile, JsonOut, LegacyCommand, SetItems, check_plot_path, parse_list, resolve, resolve_data
from ilkit.cli_common import out as _out
from ilkit.errors import IlkitError

bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks: each prints a table, --json prints one JSON object last.")

DAGGER_COLUMNS = ["env", "method", "sampler", "expert_labels", "success_rate", "mean_return", "expert_success_rate", "expert_mean_return"]


def _names(text: Optional[str], option: str) -> Optional[list[str]]:
    return list(parse_list(text, str, option)) if text else None


def _check_envs(names: Optional[list[str]]) -> None:
    """Unknown env names fail now, before bench.json is written or the first env's work starts."""
    from ilkit.envs.registry import env_spec

    for name in names or []:
        env_spec(name)


@bench_app.command("chunking", cls=LegacyCommand)
def bench_chunking(
    envs: Optional[str] = typer.Option(None, "--envs", help="Comma-separated ENV names (default: fork, plus metaworld/reach-v3 where it resolves)."),
    policy: Optional[str] = typer.Option(None, "--policy", help="Head trained for every (env, k) (default mdn)."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Evaluation episodes per row (default 100)."),
    seed: Optional[int] = typer.Option(None, "--seed"),
    out: Optional[Path] = typer.Option(None, "--out", help="Datasets, runs and chunking.png go here (default runs/bench-chunking)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Chunk length x executor: success, queries, compute and smoothness, with and without perturbation
    (settings: ilkit.bench.chunking.ChunkingConfig)."""
    from ilkit.bench.chunking import ChunkingConfig, render_text, run_chunking
    from ilkit.config import save

    cfg = resolve(ChunkingConfig, config, sets, {"envs": _names(envs, "--envs"), "policy": policy, "episodes": episodes, "seed": seed,
                                                 "out": str(out) if out else None})
    _check_envs(cfg.envs)
    save(cfg, Path(cfg.out) / "bench.json")
    rows, summary = run_chunking(cfg, log=lambda s: typer.echo(s, err=True))
    _out({"bench": "chunking", "rows": rows, **summary}, json_out, render_text(rows, summary))


@bench_app.command("compounding", cls=LegacyCommand)
def bench_compounding(
    plot: Path = typer.Option(Path("runs/bench/compounding.png"), "--plot", help="Log-log plot of cost vs T."),
    seed: Optional[int] = typer.Option(None, "--seed"),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Total cost vs horizon for BC and DAgger at matched expert labels on ``track``, with fitted exponents
    (settings: ilkit.bench.compounding.CompoundingConfig)."""
    from ilkit.bench.compounding import CompoundingConfig, run_compounding, save_plot
    from ilkit.eval.report import table

    cfg = resolve(CompoundingConfig, config, sets, {"seed": seed})
    if not cfg.noise >= 0 or cfg.seeds < 1 or cfg.steps < 1:
        raise IlkitError(f"bench compounding: noise must be >= 0, seeds and steps >= 1, got {cfg.noise}, {cfg.seeds}, {cfg.steps}")
    if min(cfg.horizons) < 1 or len(set(cfg.horizons)) < 2:
        raise IlkitError(f"bench compounding: horizons {list(cfg.horizons)}: need at least two different horizons >= 1 (the fit is log-log)")
    check_plot_path(plot)
    res = run_compounding(cfg)
    save_plot(res, plot)
    e, p, ps = res["exponents"], res["pass"], res["exponents_per_seed"]
    text = table(res["rows"], ["method", "horizon", "cost", "expert_labels"]) + (
        f"\nexponent bc {e['bc']:.2f} (target >= 1.6: {'PASS' if p['bc'] else 'FAIL'}), "
        f"dagger {e['dagger']:.2f} (target <= 1.3: {'PASS' if p['dagger'] else 'FAIL'}); plot {plot}"
        f"\nper repeat: bc {', '.join(f'{x:.2f}' for x in ps['bc'])}; dagger {', '.join(f'{x:.2f}' for x in ps['dagger'])}")
    _out({"bench": "compounding", "rows": res["rows"], "exponents": e, "exponents_per_seed": ps, "noise": res["noise"], "pass": p,
          "plot": str(plot)}, json_out, text)


@bench_app.command("dagger", cls=LegacyCommand)
def bench_dagger(
    envs: Optional[str] = typer.Option(None, "--envs", help="Comma-separated ENV names (default fork,lunarlander,metaworld/reach-v3; names that do not resolve are skipped)."),
    repeats: Optional[int] = typer.Option(None, "--repeats", help="Independent runs per curve at seeds SEED + 1000000 r; rows use their means."),
    jobs: int = typer.Option(1, "--jobs", help="Run the repeats side by side, one process each (the rows are those of a serial run; set OMP_NUM_THREADS=1)."),
    seed: Optional[int] = typer.Option(None, "--seed"),
    quick: bool = typer.Option(False, "--quick", help="Tiny sizes under the file and --set (a smoke run, not a measurement)."),
    plot: Path = typer.Option(Path("runs/bench/dagger.png"), "--plot", help="Success (or return) vs expert labels, one panel per env."),
    workdir: Optional[Path] = typer.Option(None, "--workdir", help="Keep the demos and every run here, a new or empty folder (default: a temporary one)."),
    resume: bool = typer.Option(False, "--resume", help="With --workdir: reuse an earlier bench's demos, BC points and runs there (only dagger.rounds, bc_demos, methods, samplers, and for repeats seed/repeats may differ)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Success/return vs expert labels: BC with more demos, DAgger, HG-DAgger (settings: ilkit.bench.dagger.BenchConfig;
    the runs' own under dagger.*, e.g. --set dagger.gate.tau=0.2)."""
    from ilkit.bench.dagger import BenchConfig, bench_output, run_bench, save_plot
    from ilkit.config import from_dict, to_dict
    from ilkit.eval.report import table

    check_plot_path(plot)
    data = resolve_data(config, sets, {"seed": seed, "repeats": repeats}, base=to_dict(BenchConfig.quick(seed or 0)) if quick else None)
    env_list = data.pop("envs", None)  # a config file may name the envs too
    cfg = from_dict(BenchConfig, data, str(config) if config else "settings")
    names = _names(envs, "--envs") or env_list or ["fork", "lunarlander", "metaworld/reach-v3"]
    rows, skipped = run_bench(list(names), cfg, workdir, resume=resume, jobs=jobs)
    save_plot(rows, plot)
    lines = [table(rows, DAGGER_COLUMNS)] + [f"skipped {s}" for s in skipped] + [f"plot {plot}"]
    _out({**bench_output(cfg, rows, skipped), "plot": str(plot)}, json_out, "\n".join(lines))


@bench_app.command("suite", cls=LegacyCommand)
def bench_suite(
    tasks: Optional[list[str]] = typer.Option(None, "--tasks", help="ENV names, comma-separated or repeated; 'all': Meta-World's 50 tasks (default: the 5 Meta-World tasks and lunarlander)."),
    groups: Optional[list[str]] = typer.Option(None, "--group", help="Meta-World difficulty groups, comma-separated or repeated: easy, medium, hard, very-hard (replaces the config's task list; with --tasks, both)."),
    demos: Optional[int] = typer.Option(None, "--demos", help="Expert demos per task (default 10)."),
    policy: Optional[str] = typer.Option(None, "--policy", help="Head for continuous-action tasks (default mse)."),
    seed: Optional[int] = typer.Option(None, "--seed"),
    out: Optional[Path] = typer.Option(None, "--out", help="Demos, checkpoints, rows.jsonl and suite.png; demos are reused, and rows of the same settings (default runs/bench-suite)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="The figure: success per task against the expert's, sorted, coloured by group (default OUT/suite.png)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Collect demos, train and evaluate per task against the expert on the same seeds; the table by Meta-World
    group; targets pass/fail. Resumable: a rerun with the same settings skips the tasks OUT/rows.jsonl has
    (settings: ilkit.bench.suite.SuiteConfig)."""
    from ilkit.bench.suite import SuiteConfig, run_suite
    from ilkit.config import save

    check_plot_path(plot)
    names = [t for item in tasks or [] for t in parse_list(item, str, "--tasks")] or None
    group_names = [g for item in groups or [] for g in parse_list(item, str, "--group")] or None
    cfg = resolve(SuiteConfig, config, sets, {"tasks": names, "groups": group_names, "demos": demos, "policy.head": policy,
                                              "seed": seed, "out": str(out) if out else None})
    if group_names and names is None:
        cfg.tasks = None  # --group without --tasks runs the groups' tasks only, whatever the config file lists
    _check_envs([t for t in (cfg.tasks or []) if t != "all"])
    save(cfg, Path(cfg.out) / "bench.json")
    result, text = run_suite(cfg, log=None if json_out else typer.echo, plot=plot)
    _out(result, json_out, text)


@bench_app.command("interfaces", cls=LegacyCommand)
def bench_interfaces(
    envs: Optional[str] = typer.Option(None, "--envs", help="Comma-separated ENV names (default fork,metaworld/push-v3)."),
    interfaces: Optional[str] = typer.Option(None, "--interfaces", help="Comma-separated: scripted, keyboard, gamepad, mouse, kinesthetic, puppet (default all)."),
    demos: Optional[str] = typer.Option(None, "--demos", help="Comma-separated demo counts (default 10,50)."),
    policy: Optional[str] = typer.Option(None, "--policy", help="The head trained on every row (default mdn)."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Evaluation episodes per row (default 50)."),
    seed: Optional[int] = typer.Option(None, "--seed"),
    out: Optional[Path] = typer.Option(None, "--out", help="Demos and runs; demos are reused (default runs/bench-interfaces)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Demos from each interface (synthetic operators) -> one head -> success against the expert
    (settings: ilkit.bench.interfaces.InterfacesConfig)."""
    from ilkit.bench.interfaces import InterfacesConfig, render_text, run_interfaces
    from ilkit.config import save

    cfg = resolve(InterfacesConfig, config, sets, {"envs": _names(envs, "--envs"), "interfaces": _names(interfaces, "--interfaces"),
                                                   "demos": list(parse_list(demos, int, "--demos")) if demos else None,
                                                   "policy.head": policy, "episodes": episodes, "seed": seed,
                                                   "out": str(out) if out else None})
    _check_envs(list(cfg.envs))
    save(cfg, Path(cfg.out) / "bench.json")
    rows = run_interfaces(cfg, log=None if json_out else typer.echo)
    _out({"bench": "interfaces", "rows": rows}, json_out, render_text(rows, cfg))


@bench_app.command("recorder", cls=LegacyCommand)
def bench_recorder(
    envs: Optional[str] = typer.Option(None, "--envs", help="Comma-separated ENV names (default fork,metaworld/push-v3)."),
    seconds: Optional[float] = typer.Option(None, "--seconds", help="Wall time per row (default 10)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """The recorder window's control and display rates per env and render size, under keyboard teleop
    (settings: ilkit.bench.recorder.RecorderConfig)."""
    from ilkit.bench.recorder import RecorderConfig, render_text, run_recorder

    cfg = resolve(RecorderConfig, config, sets, {"envs": _names(envs, "--envs"), "seconds": seconds})
    rows = run_recorder(cfg)
    _out({"bench": "recorder", "rows": rows}, json_out, render_text(rows))


@bench_app.command("multimodal", cls=LegacyCommand)
def bench_multimodal(
    out: Path = typer.Option(Path("runs/bench-multimodal"), "--out", help="Demos, runs, results.json and figures go here."),
    heads: Optional[str] = typer.Option(None, "--heads", help="Comma-separated heads (default: all continuous + categorical)."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Evaluation episodes per head (default 100)."),
    seed: Optional[int] = typer.Option(None, "--seed"),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Every head on fork / fork-discrete: success, collisions, left/right split, speed, size, targets
    (settings: ilkit.bench.multimodal.MultimodalConfig; head options as head_kwargs.HEAD.key=value)."""
    from ilkit.bench.multimodal import MultimodalConfig, format_report, run_multimodal
    from ilkit.config import save

    cfg = resolve(MultimodalConfig, config, sets, {"heads": _names(heads, "--heads"), "episodes": episodes, "seed": seed})
    save(cfg, out / "bench.json")
    result = run_multimodal(out, cfg, log=lambda m: typer.echo(m, err=True))
    _out({"bench": "multimodal", "rows": result["rows"], "targets": result["targets"]}, json_out, format_report(result))


@bench_app.command("storage", cls=LegacyCommand)
def bench_storage(
    codecs: Optional[str] = typer.Option(None, "--codecs", help="Comma-separated codecs (default list,list-zstd3,bytes-snappy,bytes-zstd1,zstd,png,jpeg95,mp4-crf18)."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Episodes written per codec (default 20)."),
    seed: Optional[int] = typer.Option(None, "--seed"),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Image columns per codec: bytes on disk, write time, frames/s loaded for training, lossy error
    (settings: ilkit.bench.storage.StorageConfig)."""
    from ilkit.bench.storage import StorageConfig, render_text, run_storage

    cfg = resolve(StorageConfig, config, sets, {"codecs": _names(codecs, "--codecs"), "episodes": episodes, "seed": seed})
    rows, summary = run_storage(cfg, log=lambda s: typer.echo(s, err=True))
    _out({"bench": "storage", "rows": rows, **summary}, json_out, render_text(rows, summary))


@bench_app.command("visuomotor", cls=LegacyCommand)
def bench_visuomotor(
    heads: Optional[str] = typer.Option(None, "--heads", help="Comma-separated heads trained in every condition (default mse,flow)."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Evaluation episodes per row (default 50)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Demos, runs and results.json; a rerun keeps finished rows (default runs/bench-visuomotor)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Heads x observation conditions (state, pixels, a person in view) on one env, from the same demos
    (settings: ilkit.bench.visuomotor.VisuomotorConfig; configs/bench/pusht.yaml, fork-pixels.yaml, person-in-view.yaml)."""
    from ilkit.bench.visuomotor import VisuomotorConfig, render_text, run_visuomotor
    from ilkit.config import save

    cfg = resolve(VisuomotorConfig, config, sets, {"heads": _names(heads, "--heads"), "episodes": episodes,
                                                   "out": str(out) if out else None})
    save(cfg, Path(cfg.out) / "bench.json")
    rows = run_visuomotor(cfg, log=lambda s: typer.echo(s, err=True))
    _out({"bench": "visuomotor", "rows": rows}, json_out, render_text(rows, cfg))


@bench_app.command("speed", cls=LegacyCommand)
def bench_speed(
    heads: Optional[str] = typer.Option(None, "--heads", help="Comma-separated heads (default: every head)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Milliseconds per decision and per env step, parameters, FLOPs and the ratio to this machine's FLOP
    bound for every head (and LeRobot's diffusion and ACT where its environment exists), with the speed
    targets' PASS/FAIL lines (settings: ilkit.bench.speed.SpeedConfig)."""
    from ilkit.bench.speed import SpeedConfig, render_text, run_speed

    cfg = resolve(SpeedConfig, config, sets, {"heads": _names(heads, "--heads")})
    rows, summary = run_speed(cfg, log=lambda s: typer.echo(s, err=True))
    _out({"bench": "speed", "rows": rows, **summary}, json_out, render_text(rows, summary))


@bench_app.command("training", cls=LegacyCommand)
def bench_training(
    heads: Optional[str] = typer.Option(None, "--heads", help="Comma-separated heads (default: every head)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Training samples/s per head, the loader's windows/s alone, and the wall time to reach a success
    target on fork and Meta-World (settings: ilkit.bench.training.TrainingBenchConfig)."""
    from ilkit.bench.training import TrainingBenchConfig, render_text, run_training

    cfg = resolve(TrainingBenchConfig, config, sets, {"heads": _names(heads, "--heads")})
    rows, summary = run_training(cfg, log=lambda s: typer.echo(s, err=True))
    _out({"bench": "training", "rows": rows, **summary}, json_out, render_text(rows, summary))


@bench_app.command("delay", cls=LegacyCommand)
def bench_delay(
    policies: Optional[str] = typer.Option(None, "--policies", help="Comma-separated heads, one policy each (default flow,mse)."),
    delays: Optional[str] = typer.Option(None, "--delays", help="Comma-separated inference delays in env steps (default 0,2,4,8)."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Evaluation episodes per cell (default 100)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Demos and runs go here (default runs/bench-delay)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Inference delay x executor (wait, skip, async, rtc): success and smoothness (settings: ilkit.bench.delay.DelayConfig)."""
    from ilkit.bench.delay import DelayConfig, render_text, run_delay
    from ilkit.config import save

    cfg = resolve(DelayConfig, config, sets, {"policies": _names(policies, "--policies"),
                                              "delays": list(parse_list(delays, int, "--delays")) if delays else None,
                                              "episodes": episodes, "out": str(out) if out else None})
    save(cfg, Path(cfg.out) / "bench.json")
    rows, summary = run_delay(cfg, log=lambda s: typer.echo(s, err=True))
    _out({"bench": "delay", "rows": rows, **summary}, json_out, render_text(rows, summary))


@bench_app.command("steps", cls=LegacyCommand)
def bench_steps(
    heads: Optional[str] = typer.Option(None, "--heads", help="Comma-separated heads with sampling steps (default flow,diffusion)."),
    steps: Optional[str] = typer.Option(None, "--steps", help="Comma-separated sampler steps of the trained heads (default 1,2,4,10)."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Evaluation episodes per row (default 100; a case may set its own)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Demos, runs and results.json; a rerun keeps finished rows (default runs/bench-steps)."),
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Success and ms per decision against sampling steps for flow and diffusion, and a reflowed flow student
    at 1-2 steps (settings: ilkit.bench.steps.StepsConfig)."""
    from ilkit.bench.steps import StepsConfig, render_text, run_steps
    from ilkit.config import save

    cfg = resolve(StepsConfig, config, sets, {"heads": _names(heads, "--heads"),
                                              "steps": list(parse_list(steps, int, "--steps")) if steps else None,
                                              "episodes": episodes, "out": str(out) if out else None})
    save(cfg, Path(cfg.out) / "bench.json")
    rows, summary = run_steps(cfg, log=lambda s: typer.echo(s, err=True))
    _out({"bench": "steps", "rows": rows, **summary}, json_out, render_text(rows, summary, cfg))
