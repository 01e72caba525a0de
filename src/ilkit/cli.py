"""The ``ilkit`` command line: collect, info, train, eval, dagger, demo; ``ilkit bench ...`` lives in ``ilkit.bench.cli``.

Every command turns bad input into one line on stderr and exit code 2 (anything unforeseen into one
line and exit code 1; ``ILKIT_TRACEBACK=1`` shows its traceback); with ``--json`` the last line
printed is one JSON object.
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path
from typing import Optional

import typer

from ilkit.bench.cli import bench_app
from ilkit.cli_common import EnvKwargs, check_plot_path, typed
from ilkit.cli_common import out as _out
from ilkit.errors import IlkitError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="ilkit: collect demonstrations, train behaviour-cloning policies, evaluate them.")
app.add_typer(bench_app, name="bench")


@app.command()
def collect(
    env: str = typer.Argument(..., help="ENV name: fork, fork-discrete, or a registered Gymnasium id."),
    out: Path = typer.Option(..., "--out", help="Dataset directory (created, or appended to if it exists)."),
    episodes: int = typer.Option(50, "--episodes", help="Episodes to keep."),
    expert: str = typer.Option("scripted", "--expert", help="Who demonstrates: scripted."),
    seed: int = typer.Option(0, "--seed", help="First env seed; episode i uses seed+i."),
    keep: str = typer.Option("success", "--keep", help="success: keep successful episodes only; all: keep failures too."),
    num_envs: int = typer.Option(1, "--num-envs", help="Envs run in parallel, one process each (1 = in this process)."),
    action_noise: float = typer.Option(0.0, "--action-noise", help="DART: execute expert + noise (std x half-range), record the clean action."),
    env_kwargs: Optional[list[str]] = EnvKwargs,
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Record expert demonstrations into a crash-safe dataset."""
    from ilkit.collect import collect as run_collect
    from ilkit.envs.registry import parse_env_kwargs

    if num_envs < 1:
        raise IlkitError(f"--num-envs must be >= 1, got {num_envs}")
    rep = run_collect(env, out, episodes, seed=seed, expert=expert, keep=keep, env_kwargs=parse_env_kwargs(env_kwargs),
                      num_envs=num_envs, parallel=num_envs > 1, action_noise=action_noise)
    obj = {"dataset": str(rep.dataset), "kept": rep.kept, "attempts": rep.attempts, "successes": rep.successes}
    _out(obj, json_out, f"collected {rep.kept} episodes into {rep.dataset} ({rep.attempts} attempts, {rep.successes} successful)")


@app.command()
def info(
    dataset: Path = typer.Argument(..., help="Dataset directory."),
    verify: bool = typer.Option(False, "--verify", help="Also read every episode's parquet file and check it "
                                "against the metadata (rows, columns, shapes, dtypes, finite values)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Summarize a dataset: episodes, steps, sources, interfaces, success."""
    from ilkit.data import Dataset

    ds = Dataset(dataset)
    s = ds.summary()
    if verify:
        for _ in ds.iter_episodes():  # each load validates; the first bad episode is a one-line error
            pass
        s["verified_episodes"] = len(ds)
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
    obs_dims: Optional[str] = typer.Option(None, "--obs-dims", help="Observation indices the policy reads, e.g. 3,7:11,39:48 (default: all)."),
    lr: float = typer.Option(1e-3, "--lr"),
    ema: float = typer.Option(0.0, "--ema", help="EMA decay of weights (0 = off)."),
    obs_noise: float = typer.Option(0.0, "--obs-noise", help="Std of Gaussian noise on the normalized observations (augmentation; 0 = off)."),
    hidden: int = typer.Option(256, "--hidden"),
    depth: int = typer.Option(3, "--depth"),
    execute: str = typer.Option("open-loop", "--execute", help="Default executor stored in the checkpoint."),
    head_kwargs: Optional[list[str]] = typer.Option(None, "--head-kwargs", help="Head options key=value (repeatable)."),
    ensemble: int = typer.Option(1, "--ensemble", help="Train N members (seeds seed..seed+N-1) that act as one policy."),
    ensemble_combine: Optional[str] = typer.Option(None, "--ensemble-combine", help="mean (default for mse) or mixture (default for the other heads)."),
    seed: int = typer.Option(0, "--seed"),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Train a behaviour-cloning policy (or an ensemble of them) on a dataset."""
    from ilkit.algos import TrainConfig, train_ensemble, train_on_dataset
    from ilkit.data import Dataset
    from ilkit.envs.registry import parse_env_kwargs
    from ilkit.execute.executors import make_executor
    from ilkit.policies import HEADS
    from ilkit.policies.config import parse_obs_dims
    from ilkit.policies.ensemble import COMBINES

    if policy not in HEADS:
        raise IlkitError(f"unknown policy {policy!r}: use one of {', '.join(HEADS)}")
    make_executor(execute, chunk)  # validate before training
    options = parse_env_kwargs(head_kwargs, "--head-kwargs")
    if ensemble < 1:
        raise IlkitError(f"--ensemble must be >= 1, got {ensemble}")
    if ensemble_combine is not None and (ensemble == 1 or ensemble_combine not in COMBINES):
        raise IlkitError(f"--ensemble-combine {ensemble_combine!r}: use {' or '.join(COMBINES)}, with --ensemble N > 1")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):  # never mix a new run with old files
        raise IlkitError(f"--out {out} already exists{' and is not empty' if out.is_dir() else ''}: choose another --out or remove it")
    cfg = TrainConfig(steps=steps, batch_size=batch_size, lr=lr, ema=ema, obs_noise=obs_noise, seed=seed)
    shape = dict(chunk=chunk, n_obs=n_obs, hidden=hidden, depth=depth, execute=execute, head_kwargs=options,
                 obs_dims=parse_obs_dims(obs_dims))
    if ensemble > 1:
        _, res = train_ensemble(Dataset(dataset), policy, cfg, ensemble, out, combine=ensemble_combine, **shape)
    else:
        _, res = train_on_dataset(Dataset(dataset), policy, cfg, out, **shape)
    obj = {"run": str(out), "policy": policy, "steps": steps, "final_loss": res.losses[-1], "ensemble": ensemble,
           "train_seconds": res.seconds, "samples_per_s": res.samples_per_second}
    _out(obj, json_out, f"trained {policy} for {steps} steps in {res.seconds:.1f}s (final loss {res.losses[-1]:.4f}); saved {out}")


@app.command("eval")
def eval_cmd(
    run: Optional[Path] = typer.Argument(None, help="Run directory of a trained policy (omit with --expert)."),
    env: Optional[str] = typer.Option(None, "--env", help="ENV name (default: the policy's training env)."),
    expert: Optional[str] = typer.Option(None, "--expert", help="Evaluate the env's expert instead of a policy."),
    episodes: int = typer.Option(50, "--episodes"),
    seed: int = typer.Option(1000, "--seed", help="Episode i uses env seed seed+i (same seeds for policy and expert)."),
    execute: Optional[str] = typer.Option(None, "--execute", help="open-loop, receding:M, ensemble:m, blend:M (M may be k or k/2)."),
    num_envs: int = typer.Option(1, "--num-envs", help="Envs run in parallel, one process each (Gymnasium AsyncVectorEnv); 1 = in this process."),
    video: Optional[Path] = typer.Option(None, "--video", help="Save the first episodes as .mp4 or .gif."),
    video_episodes: int = typer.Option(3, "--video-episodes"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Save a trajectory plot (fork envs)."),
    deterministic: bool = typer.Option(False, "--deterministic", help="Use the head's mean/mode instead of sampling (gaussian, mdn, categorical, ar)."),
    inference_steps: Optional[int] = typer.Option(None, "--inference-steps", help="Sampling steps for diffusion/flow (no retraining)."),
    temperature: Optional[float] = typer.Option(None, "--temperature", help="Softmax temperature of categorical/ar draws (no retraining)."),
    env_kwargs: Optional[list[str]] = EnvKwargs,
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Evaluate a policy (or the expert) on seeded episodes."""
    from ilkit.envs.registry import parse_env_kwargs
    from ilkit.eval import evaluate_expert, evaluate_policy
    from ilkit.eval.report import failed_line, table

    kwargs = parse_env_kwargs(env_kwargs)
    check_plot_path(plot)
    if video_episodes < 1:
        raise IlkitError(f"--video-episodes must be >= 1, got {video_episodes}")
    render = video_episodes if video else 0
    if episodes < 1:
        raise IlkitError(f"--episodes must be >= 1, got {episodes}")
    if num_envs < 1:
        raise IlkitError(f"--num-envs must be >= 1, got {num_envs}")
    parallel = num_envs > 1
    if expert is not None:
        if run is not None:
            raise IlkitError("give either a RUN directory or --expert, not both")
        if env is None:
            raise IlkitError("--expert needs --env ENV")
        if execute is not None:
            raise IlkitError("--execute applies to policies; an expert acts one step at a time")
        if deterministic or inference_steps is not None or temperature is not None:
            raise IlkitError("--deterministic, --inference-steps and --temperature apply to policies, not to --expert")
        report, results = evaluate_expert(env, episodes, seed=seed, expert=expert, num_envs=num_envs,
                                          render_episodes=render, env_kwargs=kwargs, parallel=parallel)
    else:
        if run is None:
            raise IlkitError("give a RUN directory (from ilkit train) or --expert scripted --env ENV")
        from ilkit.policies import load_policy
        from ilkit.policies.checkpoint import read_config

        pol = load_policy(run)
        pol.set_inference(deterministic=deterministic or None, steps=inference_steps, temperature=temperature)
        trained_on = read_config(run).get("dataset", {})
        if env is None:  # the training env, under the options its demos were collected with (--env-kwargs adds/overrides)
            env = trained_on.get("env_id")
            kwargs = {**(trained_on.get("env_kwargs") or {}), **kwargs}
        if env is None:
            raise IlkitError(f"run {run}: no training env recorded; pass --env ENV")
        report, results = evaluate_policy(pol, env, episodes, seed=seed, execute=execute, num_envs=num_envs,
                                          render_episodes=render, env_kwargs=kwargs, parallel=parallel)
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
    _out(row, json_out, table([row], cols) + failed_line(report.failed_seeds, report.episodes))


@app.command()
def dagger(
    ctx: typer.Context,
    env: Optional[str] = typer.Argument(None, help="ENV name (omit with --resume: the run's own env)."),
    expert: str = typer.Option("scripted", "--expert", help="Who labels: scripted."),
    policy: str = typer.Option("mse", "--policy", help="Head name (see README)."),
    rounds: int = typer.Option(5, "--rounds", help="DAgger rounds after round 0 (with --resume: the new total)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Run directory (created)."),
    demos: int = typer.Option(20, "--demos", help="Initial expert episodes to collect."),
    data: Optional[Path] = typer.Option(None, "--data", help="Start from this demonstrations dataset instead of collecting."),
    init: Optional[Path] = typer.Option(None, "--init", help="Start from this trained run as the round-0 policy."),
    episodes_per_round: int = typer.Option(10, "--episodes-per-round"),
    beta: str = typer.Option("constant:0", "--beta", help="constant:B, linear:R0 or exponential:p (expert share per step)."),
    query: str = typer.Option("all", "--query", help="DAgger: all (label every visited state), ensemble:Q (only where the last round's --train-seeds policies disagree by > Q) or novelty:R (only states farther than R, in the policy's normalized observation, from all it was trained on or the round asked)."),
    retrain: str = typer.Option("scratch", "--retrain", help="scratch or finetune."),
    finetune_steps: Optional[int] = typer.Option(None, "--finetune-steps", help="With --retrain finetune: training steps of each round after round 0 (default: --steps)."),
    sampler: str = typer.Option("uniform", "--sampler", help="uniform, balanced:P, iwr, weights:SOURCE=W,..."),
    gate: str = typer.Option("none", "--gate", help="none (DAgger), auto (simulated supervisor) or human (teleop)."),
    execute: Optional[str] = typer.Option(None, "--execute", help="Executor for learner rollouts and evaluation."),
    resume: Optional[Path] = typer.Option(None, "--resume", help="Continue this run after its last finished round."),
    tau: float = typer.Option(0.3, "--tau", help="Action deviation that counts as disagreement / makes the auto gate take over."),
    recover_steps: int = typer.Option(5, "--recover-steps", help="Auto gate: safe, agreeing steps before handing back."),
    gate_window: int = typer.Option(1, "--gate-window", help="Auto gate: average the learner's deviation over the last N steps before comparing with --tau."),
    gate_deviation: str = typer.Option("action", "--gate-deviation", help="Auto gate: action (|a_learner - a_expert|) or regret (what the learner's proposal gives up by the expert's own scores or costs: lunarlander, metaworld/reach-v3)."),
    gate_novelty: Optional[float] = typer.Option(None, "--gate-novelty", help="Auto gate: take over where the state is farther than R from all the learner knows (as --query novelty:R), not on deviation; tau then decides only the hand-back."),
    risk: str = typer.Option("env", "--risk", help="Auto gate: env (also take over when the env's risk predicate fires) or none."),
    pre_steps: int = typer.Option(5, "--pre-steps", help="Learner steps before an intervention tagged pre_intervention."),
    label_pre_steps: int = typer.Option(0, "--label-pre-steps", help="Gated runs: the expert also labels the last N learner steps before each take-over (counted as labels)."),
    rollout_steps: Optional[int] = typer.Option(None, "--rollout-steps", help="Truncate each learner rollout after N steps (default: the env's limit; evaluation is never cut)."),
    steps: int = typer.Option(2000, "--steps", help="Training steps per round."),
    train_seeds: int = typer.Option(1, "--train-seeds", help="Policies trained per round from seeds s + r + 1000 j; success and return are their means."),
    batch_size: int = typer.Option(256, "--batch-size"),
    hidden: int = typer.Option(256, "--hidden"),
    depth: int = typer.Option(3, "--depth"),
    chunk: int = typer.Option(1, "--chunk"),
    obs_dims: Optional[str] = typer.Option(None, "--obs-dims", help="Observation indices the policy reads, e.g. 3,7:11,39:48 (default: all)."),
    eval_episodes: int = typer.Option(50, "--eval-episodes"),
    seed: int = typer.Option(0, "--seed"),
    env_kwargs: Optional[list[str]] = EnvKwargs,
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """DAgger / HG-DAgger: roll out, relabel with the expert, aggregate, retrain, evaluate (resumable)."""
    from ilkit.algos.dagger.loop import DaggerConfig, DaggerRun
    from ilkit.envs.registry import parse_env_kwargs
    from ilkit.eval.report import table
    from ilkit.policies.config import parse_obs_dims

    if resume is not None:
        given = [f"--{name.replace('_', '-')}" for name in ctx.params if name not in ("env", "resume", "rounds", "json_out") and typed(ctx, name)]
        if given:
            raise IlkitError(f"--resume {resume} continues with the run's saved settings (RUNDIR/dagger.json); "
                             f"drop {', '.join(given)} (only --rounds may change)")
        run = DaggerRun.resume(resume, rounds=rounds)
        if env is not None and env != run.cfg.env:
            raise IlkitError(f"--resume {resume}: the run is on env {run.cfg.env!r}, not {env!r}")
    else:
        if env is None or out is None:
            raise IlkitError("give ENV and --out RUNDIR (or --resume RUNDIR)")
        if (out / "dagger.json").exists():
            raise IlkitError(f"--out {out} already holds a DAgger run: use --resume {out} or another --out")
        cfg = DaggerConfig(env=env, policy=policy, expert=expert, rounds=rounds, demos=demos,
                           data=str(data) if data else None, init_run=str(init) if init else None,
                           episodes_per_round=episodes_per_round, beta=beta, query=query, retrain=retrain, finetune_steps=finetune_steps,
                           sampler=sampler, gate=gate, execute=execute, tau=tau, recover_steps=recover_steps, gate_window=gate_window, gate_deviation=gate_deviation, gate_novelty=gate_novelty, risk=risk, pre_steps=pre_steps,
                           label_pre_steps=label_pre_steps, rollout_steps=rollout_steps, steps=steps, train_seeds=train_seeds, batch_size=batch_size, hidden=hidden, depth=depth,
                           chunk=chunk, obs_dims=parse_obs_dims(obs_dims),
                           eval_episodes=eval_episodes, seed=seed, env_kwargs=parse_env_kwargs(env_kwargs))
        run = DaggerRun(cfg, out)
    rows = run.run(progress=None if json_out else lambda r: typer.echo(
        f"round {r['round']}: labels {r['expert_labels']}, success {r['success_rate']:.3f}, disagreement {r['disagreement']:.3f}"))
    cols = ["round", "beta", "expert_labels", "success_rate", "mean_return", "disagreement", "rollout_disagreement", "interventions"]
    _out({"run": str(run.root), "rounds": rows}, json_out, table(rows, cols))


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
        if os.environ.get("ILKIT_TRACEBACK"):
            raise
        first = (str(e).splitlines() or [""])[0][:300]
        typer.echo(f"ilkit: internal error: {type(e).__name__}: {first} (rerun with ILKIT_TRACEBACK=1 for the traceback)", err=True)
        sys.exit(1)
    sys.exit(rc if isinstance(rc, int) else 0)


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
