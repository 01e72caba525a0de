"""The ``ilkit`` command line: collect, info, train, eval, demo (and bench, as benchmarks land).

Every command turns bad input into one line on stderr and exit code 2; with ``--json`` the last line
printed is one JSON object.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any, Optional

import typer

from ilkit.errors import IlkitError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="ilkit: collect demonstrations, train behaviour-cloning policies, evaluate them.")
bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks: each prints a table, --json prints one JSON object last.")
app.add_typer(bench_app, name="bench")

DEFAULT_CHUNKING_POLICY = "mdn"  # = ilkit.bench.chunking.DEFAULT_POLICY (kept here so --help needs no torch import)
EnvKwargs = typer.Option(None, "--env-kwargs", help="Env options as key=value (repeatable), e.g. perturb=0.5.")


def parse_list(text: str, kind: type, option: str) -> tuple[Any, ...]:
    """'1,4,8' -> (1, 4, 8); a one-line error naming the option otherwise."""
    try:
        return tuple(kind(v.strip()) for v in text.split(",") if v.strip())
    except ValueError:
        raise IlkitError(f"{option} {text!r}: expected comma-separated {kind.__name__} values") from None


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
    cfg = TrainConfig(steps=steps, batch_size=batch_size, lr=lr, ema=ema, obs_noise=obs_noise, seed=seed)
    shape = dict(chunk=chunk, n_obs=n_obs, hidden=hidden, depth=depth, execute=execute, head_kwargs=options,
                 obs_dims=parse_obs_dims(obs_dims) if obs_dims is not None else None)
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
    from ilkit.eval.report import table

    kwargs = parse_env_kwargs(env_kwargs)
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
    _out(row, json_out, table([row], cols))


@app.command()
def dagger(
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
    retrain: str = typer.Option("scratch", "--retrain", help="scratch or finetune."),
    sampler: str = typer.Option("uniform", "--sampler", help="uniform, balanced:P, iwr, weights:SOURCE=W,..."),
    gate: str = typer.Option("none", "--gate", help="none (DAgger), auto (simulated supervisor) or human (teleop)."),
    execute: Optional[str] = typer.Option(None, "--execute", help="Executor for learner rollouts and evaluation."),
    resume: Optional[Path] = typer.Option(None, "--resume", help="Continue this run after its last finished round."),
    tau: float = typer.Option(0.3, "--tau", help="Action deviation that counts as disagreement / makes the auto gate take over."),
    recover_steps: int = typer.Option(5, "--recover-steps", help="Auto gate: safe, agreeing steps before handing back."),
    pre_steps: int = typer.Option(5, "--pre-steps", help="Learner steps before an intervention tagged pre_intervention."),
    steps: int = typer.Option(2000, "--steps", help="Training steps per round."),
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
    from ilkit.algos.dagger import DaggerConfig, DaggerRun
    from ilkit.envs.registry import parse_env_kwargs
    from ilkit.eval.report import table
    from ilkit.policies.config import parse_obs_dims

    if resume is not None:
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
                           episodes_per_round=episodes_per_round, beta=beta, retrain=retrain, sampler=sampler, gate=gate,
                           execute=execute, tau=tau, recover_steps=recover_steps, pre_steps=pre_steps, steps=steps, batch_size=batch_size, hidden=hidden, depth=depth,
                           chunk=chunk, obs_dims=parse_obs_dims(obs_dims) if obs_dims is not None else None,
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


@bench_app.command("chunking")
def bench_chunking(
    envs: Optional[str] = typer.Option(None, "--envs", help="Comma-separated ENV names (default: fork, plus metaworld/reach-v3 where it resolves)."),
    perturb: str = typer.Option("0,1", "--perturb", help="Comma-separated perturbation probabilities (envs with a perturb option)."),
    chunks: str = typer.Option("1,4,8,16", "--chunks", help="Comma-separated chunk lengths k."),
    executors: str = typer.Option("open-loop,receding:1,receding:k/2,ensemble:0.01,blend:k/2", "--executors",
                                  help="Comma-separated executor specs; k/2 resolves per chunk length."),
    policy: str = typer.Option(DEFAULT_CHUNKING_POLICY, "--policy", help="Head trained for every (env, k)."),
    demos: int = typer.Option(100, "--demos", help="Expert demos per env."),
    steps: int = typer.Option(2000, "--steps", help="Training steps per policy."),
    hidden: int = typer.Option(128, "--hidden", help="Backbone width."),
    depth: int = typer.Option(2, "--depth", help="Backbone residual blocks."),
    episodes: int = typer.Option(100, "--episodes", help="Evaluation episodes per row."),
    num_envs: int = typer.Option(16, "--num-envs", help="Envs stepped together."),
    seed: int = typer.Option(0, "--seed"),
    out: Path = typer.Option(Path("runs/bench-chunking"), "--out", help="Datasets, runs and chunking.png go here."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Chunk length x executor: success, queries, compute and smoothness, with and without perturbation."""
    from ilkit.bench.chunking import ChunkingConfig, render_text, run_chunking

    cfg = ChunkingConfig(
        envs=parse_list(envs, str, "--envs") if envs else (), perturb=parse_list(perturb, float, "--perturb"),
        chunks=parse_list(chunks, int, "--chunks"), executors=parse_list(executors, str, "--executors"),
        policy=policy, demos=demos, steps=steps, hidden=hidden, depth=depth, episodes=episodes, num_envs=num_envs, seed=seed, out=out)
    if cfg.envs:
        from ilkit.envs.registry import env_spec

        for name in cfg.envs:
            env_spec(name)  # unknown names fail now, not after the first env's training
    rows, summary = run_chunking(cfg, log=lambda s: typer.echo(s, err=True))
    _out({"bench": "chunking", "rows": rows, **summary}, json_out, render_text(rows, summary))


@bench_app.command("compounding")
def bench_compounding(
    horizons: str = typer.Option("25,50,100,200,400", "--horizons", help="Comma-separated horizons T."),
    steps: int = typer.Option(1000, "--steps", help="Training steps per fit."),
    noise: float = typer.Option(0.3, "--noise", help="Learners' actuation noise (the controlled per-step error; 0: fit error only)."),
    seeds: int = typer.Option(4, "--seeds", help="Independent repeats, combined by the geometric mean."),
    plot: Path = typer.Option(Path("runs/bench/compounding.png"), "--plot", help="Log-log plot of cost vs T."),
    seed: int = typer.Option(0, "--seed"),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Total cost vs horizon for BC and DAgger at matched expert labels on ``track``, with fitted exponents."""
    from ilkit.bench.compounding import CompoundingConfig, run_compounding, save_plot
    from ilkit.eval.report import table

    if noise < 0 or seeds < 1:
        raise IlkitError(f"bench compounding: --noise must be >= 0 and --seeds >= 1, got {noise}, {seeds}")
    res = run_compounding(CompoundingConfig(horizons=parse_list(horizons, int, "--horizons"), steps=steps, noise=noise, seeds=seeds, seed=seed))
    save_plot(res, plot)
    e, p, ps = res["exponents"], res["pass"], res["exponents_per_seed"]
    text = table(res["rows"], ["method", "horizon", "cost", "expert_labels"]) + (
        f"\nexponent bc {e['bc']:.2f} (target >= 1.6: {'PASS' if p['bc'] else 'FAIL'}), "
        f"dagger {e['dagger']:.2f} (target <= 1.3: {'PASS' if p['dagger'] else 'FAIL'}); plot {plot}"
        f"\nper repeat: bc {', '.join(f'{x:.2f}' for x in ps['bc'])}; dagger {', '.join(f'{x:.2f}' for x in ps['dagger'])}")
    _out({"bench": "compounding", "rows": res["rows"], "exponents": e, "exponents_per_seed": ps, "noise": res["noise"], "pass": p,
          "plot": str(plot)}, json_out, text)


@bench_app.command("dagger")
def bench_dagger(
    envs: str = typer.Option("fork,lunarlander,metaworld/reach-v3", "--envs", help="Comma-separated ENV names (names that do not resolve are skipped)."),
    quick: bool = typer.Option(False, "--quick", help="Tiny sizes (a smoke run, not a measurement)."),
    policy: str = typer.Option("mse", "--policy", help="Head name for every method."),
    bc_demos: str = typer.Option("5,10,20,40,80", "--bc-demos", help="Comma-separated demo counts of the BC curve."),
    init_demos: int = typer.Option(5, "--init-demos", help="Demonstrations DAgger and HG-DAgger start from."),
    rounds: int = typer.Option(4, "--rounds", help="DAgger / HG-DAgger rounds after round 0."),
    per_round: int = typer.Option(5, "--per-round", help="Learner rollouts per round."),
    steps: int = typer.Option(1500, "--steps", help="Training steps of every fit."),
    hidden: int = typer.Option(128, "--hidden"),
    depth: int = typer.Option(2, "--depth"),
    eval_episodes: int = typer.Option(40, "--eval-episodes", help="Evaluation episodes per row (seeds 1000..)."),
    tau: float = typer.Option(0.3, "--tau", help="HG-DAgger auto gate: take over when |a_learner - a_expert| > tau."),
    metaworld_obs: str = typer.Option("full", "--metaworld-obs", help="full or relative (as in bench suite)."),
    seed: int = typer.Option(0, "--seed"),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Success/return vs expert labels: BC with more demos, DAgger, HG-DAgger (auto), uniform and balanced:0.5."""
    from ilkit.bench.dagger import BenchConfig, run_bench
    from ilkit.eval.report import table

    demos = parse_list(bc_demos, int, "--bc-demos")
    cfg = BenchConfig.quick(seed) if quick else BenchConfig(
        seed=seed, policy=policy, bc_demos=demos, init_demos=init_demos, rounds=rounds, per_round=per_round, steps=steps,
        hidden=hidden, depth=depth, eval_episodes=eval_episodes, tau=tau, metaworld_obs=metaworld_obs)
    rows, verdicts, skipped = run_bench(list(parse_list(envs, str, "--envs")), cfg)
    cols = ["env", "method", "sampler", "expert_labels", "success_rate", "mean_return", "expert_success_rate", "expert_mean_return"]
    lines = [table(rows, cols)] + [f"skipped {s}" for s in skipped] + [v["line"] for v in verdicts]
    _out({"bench": "dagger", "rows": rows, "targets": verdicts, "skipped": skipped}, json_out, "\n".join(lines))


@bench_app.command("suite")
def bench_suite(
    tasks: Optional[list[str]] = typer.Option(None, "--tasks", help="ENV names, comma-separated or repeated (default: the 5 Meta-World tasks and lunarlander)."),
    demos: int = typer.Option(10, "--demos", help="Expert demos per task."),
    policy: str = typer.Option("mse", "--policy", help="Head for continuous-action tasks."),
    discrete_policy: str = typer.Option("categorical", "--discrete-policy", help="Head for discrete-action tasks (lunarlander)."),
    steps: int = typer.Option(2000, "--steps", help="Training steps per task."),
    batch_size: int = typer.Option(256, "--batch-size"),
    chunk: int = typer.Option(1, "--chunk", help="Actions per prediction (k)."),
    n_obs: int = typer.Option(1, "--n-obs", help="Observation history length."),
    hidden: int = typer.Option(256, "--hidden"),
    depth: int = typer.Option(3, "--depth"),
    lr: float = typer.Option(1e-3, "--lr"),
    obs_noise: float = typer.Option(0.0, "--obs-noise", help="Std of Gaussian noise on normalized observations in training."),
    metaworld_obs: str = typer.Option("full", "--metaworld-obs", help="full (the 39 numbers) or relative (offsets only; see the Meta-World adapter)."),
    execute: Optional[str] = typer.Option(None, "--execute", help="Executor for evaluation (default open-loop)."),
    episodes: int = typer.Option(50, "--episodes", help="Evaluation episodes per task (policy and expert, same seeds)."),
    num_envs: int = typer.Option(1, "--num-envs", help="Evaluation envs in parallel (one process each when > 1)."),
    seed: int = typer.Option(0, "--seed"),
    ensemble: int = typer.Option(1, "--ensemble", help="Members per task (seeds seed..seed+N-1), acting as one policy; train_seconds adds them up."),
    out: Path = typer.Option(Path("runs/bench-suite"), "--out", help="Demos and checkpoints (demos are reused)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Collect demos, train and evaluate per task against the expert on the same seeds; targets pass/fail."""
    from ilkit.bench.suite import DEFAULT_TASKS, SuiteConfig, run_suite

    names = [t for item in tasks or [] for t in parse_list(item, str, "--tasks")] or list(DEFAULT_TASKS)
    cfg = SuiteConfig(tasks=names, demos=demos, policy=policy, discrete_policy=discrete_policy, steps=steps,
                      batch_size=batch_size, chunk=chunk, n_obs=n_obs, hidden=hidden, depth=depth, lr=lr, obs_noise=obs_noise, execute=execute,
                      metaworld_obs=metaworld_obs, episodes=episodes, num_envs=num_envs, seed=seed, ensemble=ensemble, out=str(out))
    rows, verdicts, text = run_suite(cfg, log=None if json_out else typer.echo)
    _out({"bench": "suite", "rows": rows, "targets": verdicts}, json_out, text)


@bench_app.command("multimodal")
def bench_multimodal(
    out: Path = typer.Option(Path("runs/bench-multimodal"), "--out", help="Demos, runs, results.json and figures go here."),
    heads: Optional[str] = typer.Option(None, "--heads", help="Comma-separated heads (default: all continuous + categorical)."),
    demos: int = typer.Option(100, "--demos", help="Expert episodes per env."),
    steps: int = typer.Option(3000, "--steps", help="Training steps per head (the same for all)."),
    chunk: int = typer.Option(8, "--chunk", help="Chunk length k for every head."),
    episodes: int = typer.Option(100, "--episodes", help="Evaluation episodes per head."),
    head_kwargs: Optional[list[str]] = typer.Option(None, "--head-kwargs", help="HEAD:key=value, options of one head (repeatable)."),
    seed: int = typer.Option(0, "--seed"),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Every head on fork / fork-discrete: success, collisions, left/right split, speed, size, targets."""
    from ilkit.bench.multimodal import MultimodalConfig, format_report, run_multimodal
    from ilkit.envs.registry import parse_env_kwargs

    per_head: dict[str, dict] = {}
    for item in head_kwargs or []:
        head, sep, kv = item.partition(":")
        if not sep or not head or "=" not in kv:
            raise IlkitError(f"--head-kwargs {item!r}: expected HEAD:key=value, e.g. ar:bins=64")
        per_head.setdefault(head, {}).update(parse_env_kwargs([kv], "--head-kwargs"))
    cfg = MultimodalConfig(demos=demos, steps=steps, chunk=chunk, episodes=episodes, seed=seed, head_kwargs=per_head,
                           **({"heads": parse_list(heads, str, "--heads")} if heads else {}))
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
