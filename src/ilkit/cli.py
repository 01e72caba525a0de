"""The ``ilkit`` command line: collect, info, train, eval, demo (and bench, as benchmarks land).

Every command turns bad input into one line on stderr and exit code 2; with ``--json`` the last line
printed is one JSON object.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Optional

import typer

from ilkit.errors import IlkitError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="ilkit: collect demonstrations, train behaviour-cloning policies, evaluate them.")
bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks: each prints a table, --json prints one JSON object last.")
app.add_typer(bench_app, name="bench")

EnvKwargs = typer.Option(None, "--env-kwargs", help="Env options as key=value (repeatable), e.g. perturb=0.5.")


def _out(obj: dict, as_json: bool, text: str) -> None:
    from ilkit.eval.report import json_line

    if text and not as_json:
        typer.echo(text)
    if as_json:
        typer.echo(json_line(obj))


@app.command()
def collect(
    env: str = typer.Argument(..., help="ENV name: fork, fork-discrete, or a registered Gymnasium id."),
    out: Path = typer.Option(..., "--out", help="Dataset directory (created, or appended to if it exists)."),
    episodes: int = typer.Option(50, "--episodes", help="Episodes to keep."),
    expert: str = typer.Option("scripted", "--expert", help="Who demonstrates: scripted."),
    seed: int = typer.Option(0, "--seed", help="First env seed; episode i uses seed+i."),
    keep: str = typer.Option("success", "--keep", help="success: keep successful episodes only; all: keep failures too."),
    env_kwargs: Optional[list[str]] = EnvKwargs,
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Record expert demonstrations into a crash-safe dataset."""
    from ilkit.collect import collect as run_collect
    from ilkit.envs.registry import parse_env_kwargs

    rep = run_collect(env, out, episodes, seed=seed, expert=expert, keep=keep, env_kwargs=parse_env_kwargs(env_kwargs))
    obj = {"dataset": str(rep.dataset), "kept": rep.kept, "attempts": rep.attempts, "successes": rep.successes}
    _out(obj, json_out, f"collected {rep.kept} episodes into {rep.dataset} ({rep.attempts} attempts, {rep.successes} successful)")


@app.command()
def info(
    dataset: Path = typer.Argument(..., help="Dataset directory."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Summarize a dataset: episodes, steps, sources, interfaces, success."""
    from ilkit.data import Dataset

    s = Dataset(dataset).summary()
    lines = [f"{k}: {v}" for k, v in s.items() if k != "problems"]
    lines += [f"problem: {p}" for p in s["problems"]]
    _out(s, json_out, "\n".join(lines))


@app.command()
def train(
    dataset: Path = typer.Argument(..., help="Dataset directory."),
    policy: str = typer.Option("mse", "--policy", help="Head name (see README)."),
    out: Path = typer.Option(..., "--out", help="Run directory for the checkpoint and metrics.csv."),
    steps: int = typer.Option(3000, "--steps"),
    batch_size: int = typer.Option(256, "--batch-size"),
    chunk: int = typer.Option(1, "--chunk", help="Actions per prediction (k)."),
    n_obs: int = typer.Option(1, "--n-obs", help="Observation history length."),
    lr: float = typer.Option(1e-3, "--lr"),
    ema: float = typer.Option(0.0, "--ema", help="EMA decay of weights (0 = off)."),
    hidden: int = typer.Option(256, "--hidden"),
    depth: int = typer.Option(3, "--depth"),
    execute: str = typer.Option("open-loop", "--execute", help="Default executor stored in the checkpoint."),
    head_kwargs: Optional[list[str]] = typer.Option(None, "--head-kwargs", help="Head options key=value (repeatable)."),
    seed: int = typer.Option(0, "--seed"),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Train a behaviour-cloning policy on a dataset."""
    from ilkit.algos import TrainConfig, train_on_dataset
    from ilkit.data import Dataset
    from ilkit.envs.registry import parse_env_kwargs
    from ilkit.execute.executors import make_executor
    from ilkit.policies import HEADS

    if policy not in HEADS:
        raise IlkitError(f"unknown policy {policy!r}: use one of {', '.join(HEADS)}")
    make_executor(execute, chunk)  # validate before training
    cfg = TrainConfig(steps=steps, batch_size=batch_size, lr=lr, ema=ema, seed=seed)
    _, res = train_on_dataset(Dataset(dataset), policy, cfg, out, chunk=chunk, n_obs=n_obs, hidden=hidden, depth=depth,
                              execute=execute, head_kwargs=parse_env_kwargs(head_kwargs))
    obj = {"run": str(out), "policy": policy, "steps": steps, "final_loss": res.losses[-1],
           "train_seconds": res.seconds, "samples_per_s": res.samples_per_second}
    _out(obj, json_out, f"trained {policy} for {steps} steps in {res.seconds:.1f}s (final loss {res.losses[-1]:.4f}); saved {out}")


@app.command("eval")
def eval_cmd(
    run: Optional[Path] = typer.Argument(None, help="Run directory of a trained policy (omit with --expert)."),
    env: Optional[str] = typer.Option(None, "--env", help="ENV name (default: the policy's training env)."),
    expert: Optional[str] = typer.Option(None, "--expert", help="Evaluate the env's expert instead of a policy."),
    episodes: int = typer.Option(50, "--episodes"),
    seed: int = typer.Option(1000, "--seed", help="Episode i uses env seed seed+i (same seeds for policy and expert)."),
    execute: Optional[str] = typer.Option(None, "--execute", help="open-loop, receding:M, ensemble:m, blend:M."),
    num_envs: int = typer.Option(16, "--num-envs", help="Envs stepped together (batched policy queries)."),
    video: Optional[Path] = typer.Option(None, "--video", help="Save the first episodes as .mp4 or .gif."),
    video_episodes: int = typer.Option(3, "--video-episodes"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Save a trajectory plot (fork envs)."),
    deterministic: bool = typer.Option(False, "--deterministic", help="Use the head's mean/mode instead of sampling (gaussian, mdn, categorical, ar)."),
    inference_steps: Optional[int] = typer.Option(None, "--inference-steps", help="Sampling steps for diffusion/flow (no retraining)."),
    env_kwargs: Optional[list[str]] = EnvKwargs,
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Evaluate a policy (or the expert) on seeded episodes."""
    from ilkit.envs.registry import parse_env_kwargs
    from ilkit.eval import evaluate_expert, evaluate_policy
    from ilkit.eval.report import table

    kwargs = parse_env_kwargs(env_kwargs)
    render = video_episodes if video else 0
    if episodes < 1:
        raise IlkitError(f"--episodes must be >= 1, got {episodes}")
    if expert is not None:
        if run is not None:
            raise IlkitError("give either a RUN directory or --expert, not both")
        if env is None:
            raise IlkitError("--expert needs --env ENV")
        if execute is not None:
            raise IlkitError("--execute applies to policies; an expert acts one step at a time")
        if deterministic or inference_steps is not None:
            raise IlkitError("--deterministic and --inference-steps apply to policies, not to --expert")
        report, results = evaluate_expert(env, episodes, seed=seed, expert=expert, num_envs=num_envs,
                                          render_episodes=render, env_kwargs=kwargs)
    else:
        if run is None:
            raise IlkitError("give a RUN directory (from ilkit train) or --expert scripted --env ENV")
        from ilkit.policies import load_policy
        from ilkit.policies.checkpoint import read_config

        pol = load_policy(run)
        pol.set_inference(deterministic=deterministic or None, steps=inference_steps)
        env = env or read_config(run).get("dataset", {}).get("env_id")
        if env is None:
            raise IlkitError(f"run {run}: no training env recorded; pass --env ENV")
        report, results = evaluate_policy(pol, env, episodes, seed=seed, execute=execute, num_envs=num_envs,
                                          render_episodes=render, env_kwargs=kwargs)
    if video:
        from ilkit.envs.registry import make_env
        from ilkit.eval.video import save_video

        fps = make_env(env, **kwargs).metadata.get("render_fps", 10)
        save_video([r.frames for r in results[:render]], video, fps=fps)
    if plot:
        from ilkit.eval.plots import save_fork_rollouts

        if not env.startswith("fork"):
            raise IlkitError(f"--plot draws fork scenes; env {env!r} has no trajectory plot yet")
        save_fork_rollouts({report.agent: results}, plot)
    row = report.to_json()
    cols = ["env", "agent", "episodes", "success_rate", "mean_return", "mean_length"]
    cols += [c for c in ("collision_rate", "left_fraction", "right_fraction", "execute", "queries_per_episode", "ms_per_step") if row.get(c) is not None]
    _out(row, json_out, table([row], cols))


@app.command()
def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="Where the dataset, runs and figures go."),
    demos: int = typer.Option(100, "--demos", help="Expert episodes to collect."),
    steps: int = typer.Option(3000, "--steps", help="Training steps per policy."),
    episodes: int = typer.Option(100, "--episodes", help="Evaluation episodes per agent."),
    seed: int = typer.Option(0, "--seed"),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """The main job: Fork demos -> train -> evaluate -> table and figures."""
    from ilkit.demo import run_demo

    rows, text = run_demo(out, demos=demos, steps=steps, episodes=episodes, seed=seed)
    _out({"demo": str(out), "rows": rows}, json_out, text)


@bench_app.command("multimodal")
def bench_multimodal(
    out: Path = typer.Option(Path("runs/bench-multimodal"), "--out", help="Demos, runs, results.json and figures go here."),
    heads: Optional[str] = typer.Option(None, "--heads", help="Comma-separated heads (default: all continuous + categorical)."),
    demos: int = typer.Option(100, "--demos", help="Expert episodes per env."),
    steps: int = typer.Option(3000, "--steps", help="Training steps per head (the same for all)."),
    chunk: int = typer.Option(8, "--chunk", help="Chunk length k for every head."),
    episodes: int = typer.Option(100, "--episodes", help="Evaluation episodes per head."),
    seed: int = typer.Option(0, "--seed"),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Every head on fork / fork-discrete: success, collisions, left/right split, speed, size, targets."""
    from ilkit.bench.multimodal import MultimodalConfig, format_report, run_multimodal

    cfg = MultimodalConfig(demos=demos, steps=steps, chunk=chunk, episodes=episodes, seed=seed,
                           **({"heads": tuple(h.strip() for h in heads.split(",") if h.strip())} if heads else {}))
    result = run_multimodal(out, cfg, log=lambda m: typer.echo(m, err=True))
    _out({"bench": "multimodal", "rows": result["rows"], "targets": result["targets"]}, json_out, format_report(result))


def main() -> None:
    """Console entry point: IlkitError and bad paths become one line on stderr and exit code 2."""
    logging.basicConfig(format="ilkit: warning: %(message)s", level=logging.WARNING, stream=sys.stderr)
    try:
        app()
    except IlkitError as e:
        typer.echo(f"ilkit: error: {e}", err=True)
        sys.exit(2)
    except (FileNotFoundError, NotADirectoryError, PermissionError) as e:
        typer.echo(f"ilkit: error: {e.filename or ''}: {e.strerror}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        typer.echo("ilkit: interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
