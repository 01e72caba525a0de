"""``ilkit bench ...``: one command per benchmark; each prints a table, ``--json`` one JSON object last.

Imports of the benchmarks themselves happen inside each command, so ``--help`` needs no torch import.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Optional

import typer

from ilkit.cli_common import out as _out
from ilkit.cli_common import check_plot_path, parse_list, typed
from ilkit.errors import IlkitError

bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks: each prints a table, --json prints one JSON object last.")

DAGGER_COLUMNS = ["env", "method", "sampler", "expert_labels", "success_rate", "mean_return", "expert_success_rate", "expert_mean_return"]
DEFAULT_CHUNKING_POLICY = "mdn"  # = ilkit.bench.chunking.DEFAULT_POLICY (kept here so --help needs no torch import)


@bench_app.command("chunking")
def bench_chunking(
    envs: Optional[str] = typer.Option(None, "--envs", help="Comma-separated ENV names (default: fork, plus metaworld/reach-v3 where it resolves)."),
    perturb: str = typer.Option("0,1", "--perturb", help="Comma-separated perturbation probabilities (envs with a perturb option)."),
    chunks: str = typer.Option("1,4,8,16", "--chunks", help="Comma-separated chunk lengths k."),
    executors: str = typer.Option("open-loop,receding:1,receding:k/2,temporal:0.01,blend:k/2", "--executors",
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

    if not noise >= 0 or seeds < 1 or steps < 1:
        raise IlkitError(f"bench compounding: --noise must be >= 0, --seeds and --steps >= 1, got {noise}, {seeds}, {steps}")
    hs = parse_list(horizons, int, "--horizons")
    if min(hs) < 1 or len(set(hs)) < 2:
        raise IlkitError(f"bench compounding: --horizons {horizons}: need at least two different horizons >= 1 (the fit is log-log)")
    check_plot_path(plot)
    res = run_compounding(CompoundingConfig(horizons=hs, steps=steps, noise=noise, seeds=seeds, seed=seed))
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
    ctx: typer.Context,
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
    chunk: int = typer.Option(1, "--chunk", help="Action chunk length of every policy."),
    execute: str = typer.Option("open-loop", "--execute", help="Executor of every policy: open-loop, receding:M, ensemble:m, blend:M."),
    eval_episodes: int = typer.Option(40, "--eval-episodes", help="Evaluation episodes per row (seeds 1000..)."),
    tau: float = typer.Option(0.3, "--tau", help="HG-DAgger auto gate: take over when |a_learner - a_expert| > tau."),
    risk: str = typer.Option("env", "--risk", help="HG-DAgger auto gate: env (also take over when the env's risk predicate fires) or none."),
    gate_window: int = typer.Option(1, "--gate-window", help="HG-DAgger auto gate: average the learner's deviation over the last N steps before comparing with --tau."),
    recover_steps: int = typer.Option(5, "--recover-steps", help="HG-DAgger auto gate: safe, agreeing steps before handing back."),
    gate_deviation: str = typer.Option("action", "--gate-deviation", help="HG-DAgger auto gate: action (|a_learner - a_expert|) or regret (the expert's score or cost gap; lunarlander, metaworld/reach-v3)."),
    gate_novelty: Optional[float] = typer.Option(None, "--gate-novelty", help="HG-DAgger auto gate: take over where the state is new to the learner (as ilkit dagger --gate-novelty R), not on deviation."),
    label_pre_steps: int = typer.Option(0, "--label-pre-steps", help="HG-DAgger: the expert also labels the last N learner steps before each take-over (counted as labels)."),
    metaworld_obs: str = typer.Option("full", "--metaworld-obs", help="full or relative (as in bench suite)."),
    rollout_steps: Optional[int] = typer.Option(None, "--rollout-steps", help="Truncate each DAgger / HG-DAgger learner rollout after N steps."),
    methods: str = typer.Option("dagger,hg-dagger", "--methods", help="Interactive methods to run beside BC: dagger, hg-dagger."),
    samplers: str = typer.Option("uniform,balanced:0.5", "--samplers", help="Comma-separated samplers of every interactive method, one curve each (as ilkit dagger --sampler)."),
    beta: str = typer.Option("constant:0", "--beta", help="Plain DAgger's beta schedule (as in ilkit dagger)."),
    query: str = typer.Option("all", "--query", help="Plain DAgger's queries (as in ilkit dagger): all, ensemble:Q (needs --train-seeds >= 2) or novelty:R."),
    retrain: str = typer.Option("scratch", "--retrain", help="DAgger / HG-DAgger per round: scratch or finetune (as in ilkit dagger)."),
    finetune_steps: Optional[int] = typer.Option(None, "--finetune-steps", help="With --retrain finetune: steps of each fine-tuned round (default: --steps)."),
    train_seeds: int = typer.Option(1, "--train-seeds", help="Policies trained per point from seeds s + 1000 j on the same data; the point is their mean."),
    seed: int = typer.Option(0, "--seed"),
    repeats: int = typer.Option(1, "--repeats", help="Independent runs per curve at seeds SEED + 1000000 r; rows and verdicts use their means."),
    jobs: int = typer.Option(1, "--jobs", help="Run the repeats side by side, one process each (the rows are those of a serial run; set OMP_NUM_THREADS=1)."),
    refine_bc: bool = typer.Option(True, "--refine-bc/--no-refine-bc", help="Bisect BC's demo counts while a BC point could decide an UNDECIDED verdict."),
    plot: Path = typer.Option(Path("runs/bench/dagger.png"), "--plot", help="Success (or return) vs expert labels, one panel per env."),
    workdir: Optional[Path] = typer.Option(None, "--workdir", help="Keep the demos and every run here, a new or empty folder (default: a temporary one, removed at the end)."),
    resume: bool = typer.Option(False, "--resume", help="With --workdir: reuse an earlier bench's demos, BC points and runs there, extending each run to --rounds (only --rounds, --bc-demos, --methods, --samplers, --refine-bc may differ, and on a workdir of repeats --seed / --repeats: a subset of its seeds, or more repeats)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last."),
) -> None:
    """Success/return vs expert labels: BC with more demos, DAgger, HG-DAgger (auto), uniform and balanced:0.5 by default."""
    from ilkit.bench.dagger import BenchConfig, bench_output, run_bench, save_plot
    from ilkit.data.samplers import split_specs
    from ilkit.eval.report import table

    check_plot_path(plot)
    settings = dict(
        seed=seed, policy=policy, bc_demos=parse_list(bc_demos, int, "--bc-demos"), init_demos=init_demos, rounds=rounds, per_round=per_round,
        steps=steps, hidden=hidden, depth=depth, chunk=chunk, execute=execute, eval_episodes=eval_episodes, tau=tau, risk=risk,
        gate_window=gate_window, recover_steps=recover_steps, gate_deviation=gate_deviation, gate_novelty=gate_novelty, label_pre_steps=label_pre_steps, metaworld_obs=metaworld_obs, rollout_steps=rollout_steps,
        methods=parse_list(methods, str, "--methods"), samplers=split_specs(samplers), beta=beta, query=query, retrain=retrain, finetune_steps=finetune_steps, train_seeds=train_seeds,
        repeats=repeats, refine_bc=refine_bc)
    if quick:  # the smoke sizes, with every option given on the command line on top
        cfg = replace(BenchConfig.quick(seed), **{k: v for k, v in settings.items() if typed(ctx, k)})
    else:
        cfg = BenchConfig(**settings)
    rows, verdicts, skipped = run_bench(list(parse_list(envs, str, "--envs")), cfg, workdir, resume=resume, jobs=jobs)
    save_plot(rows, verdicts, plot)
    lines = [table(rows, DAGGER_COLUMNS)] + [f"skipped {s}" for s in skipped] + [v["line"] for v in verdicts] + [f"plot {plot}"]
    _out({**bench_output(cfg, rows, verdicts, skipped), "plot": str(plot)}, json_out, "\n".join(lines))


@bench_app.command("pool")
def bench_pool(
    files: list[Path] = typer.Argument(..., metavar="FILE.json...", help="--json outputs of ilkit bench dagger at disjoint seeds, or at shared seeds with other parts of the grid (a pooled output too)."),
    plot: Path = typer.Option(Path("runs/bench/dagger_pool.png"), "--plot", help="The pooled curves, as bench dagger plots them."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object last (itself a bench dagger output that can be pooled)."),
    seeds: Optional[str] = typer.Option(None, "--seeds", help="Comma-separated seeds: pool only these of the files' seeds (e.g. one seed set of a nine-seed output)."),
) -> None:
    """Pools bench dagger runs at disjoint seeds (or at the same seeds, each with other samplers or methods) into the rows and verdicts of one --repeats bench over all of them."""
    from ilkit.bench.dagger import save_plot
    from ilkit.bench.pool import pool
    from ilkit.eval.report import table

    check_plot_path(plot)
    res = pool(files, None if seeds is None else list(parse_list(seeds, int, "--seeds")))
    save_plot(res["rows"], res["targets"], plot)
    lines = [table(res["rows"], DAGGER_COLUMNS), f"seeds {', '.join(map(str, res['seeds']))}"] + [v["line"] for v in res["targets"]]
    _out({**res, "plot": str(plot)}, json_out, "\n".join(lines + [f"plot {plot}"]))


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
