"""``ilkit bench dagger``: success and return vs expert labels for BC, DAgger and HG-DAgger.

Per env: the expert on the evaluation seeds; BC trained on more and more demonstrations; DAgger
(by default beta = 0 after round 0) and HG-DAgger (auto gate) from a few demonstrations, each with
the ``uniform`` and ``balanced:0.5`` samplers, one row per round. Every row counts the expert labels
the policy was trained on (demonstration steps + correction steps). With ``repeats`` > 1 the whole
run is repeated at independent seeds and every row is the mean of the repeats' rows (``jobs`` > 1
runs the repeats in that many processes, with the same rows). With
``train_seeds`` > 1 every point (BC's too) is the mean of that many policies trained on the same data
from different seeds; in DAgger the first of them drives the next round's rollouts.

Each env's curves are judged against BC's (``ilkit.bench.verdicts``): the target is 95% of the
expert's success with at most half the labels BC needs.

A kept ``workdir`` holds ``bench.json`` (the config), per env (per seed with repeats) ``demos/``,
``init/``, ``bc_rows.jsonl`` (each BC point as it is measured), one DAgger run per curve and ``.lock``
(held by the process working there: ``ilkit.data.lock``). With
``resume`` the bench reuses them: it collects only the demos it lacks, trains only the BC points it
lacks, and extends each run to ``rounds`` (``RESUMABLE`` and ``SEED_SET`` name the settings that may
change: a resume with ``--seed S --repeats 3`` on a nine-seed workdir gives those three seeds' rows).
"""

from __future__ import annotations

import json
import re
import tempfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Iterator, Sequence

from ilkit.algos.bc import TrainConfig, check_settings, train_on_dataset
from ilkit.algos.dagger.loop import DaggerRun, mean_evaluations
from ilkit.algos.dagger.config import TRAIN_SEED_STRIDE, DaggerConfig, GateConfig, QueryConfig
from ilkit.policies.config import PolicySpec
from ilkit.bench.machine import machine
from ilkit.bench.suite import check_metaworld_obs, metaworld_view
from ilkit.bench.verdicts import FRACTION, PER_POINT, mean_rows, refine_bc, verdicts, with_seed_verdicts
from ilkit.bench.workers import in_workers
from ilkit.algos.dagger.gates import DEVIATIONS
from ilkit.collect.recorder import ensure_demos
from ilkit.config import to_dict
from ilkit.data.dataset import Dataset
from ilkit.data.jsonl import append_jsonl, read_json_object, read_jsonl, write_json
from ilkit.data.lock import holding
from ilkit.envs.registry import env_spec, make_env
from ilkit.errors import IlkitError
from ilkit.eval.evaluate import evaluate_expert, evaluate_policy
from ilkit.execute.executors import make_executor
from ilkit.policies.policy import Policy

SAMPLERS = ("uniform", "balanced:0.5")
METHODS = {"dagger": "none", "hg-dagger": "auto"}  # method -> gate
RESUMABLE = ("rounds", "bc_demos", "methods", "samplers", "refine_bc")
"""BenchConfig fields a ``resume`` may change: each adds rows or rounds and leaves the measured ones as they are."""
SEED_SET = ("seed", "repeats")
"""BenchConfig fields a ``resume`` may also change where the workdir holds one folder per seed (``repeats``
> 1 before and now): to a subset of its seeds (e.g. three of nine: their mean and verdicts), or to more
repeats from the same first seed (the new seeds are run, the kept ones reused)."""
ADDED_SETTINGS = {"gate_deviation": "action", "label_pre_steps": 0, "gate_novelty": None}
"""BenchConfig fields added after benches were kept, with the value an older bench.json (which lacks them) ran."""
REPEAT_STRIDE = 1_000_000
"""Seed offset between repeats. Seeds s and s + 1 share most env seeds (demos are collected from s, s + 1,
..., rollouts from s + 100000 + ...), so repeats are spaced apart to be independent."""


@dataclass
class BenchConfig:
    """Budgets of one bench run (the defaults are what docs/BENCHMARKS.md reports)."""

    policy: str = "mse"
    bc_demos: Sequence[int] = (5, 10, 20, 40, 80)
    init_demos: int = 5
    rounds: int = 4
    per_round: int = 5
    steps: int = 1500
    hidden: int = 128
    depth: int = 2
    chunk: int = 1
    """Action chunk length of every policy (BC, DAgger, HG-DAgger alike)."""
    execute: str = "open-loop"
    """Executor of every policy's chunks, in rollouts and evaluation (``ilkit train --execute``)."""
    eval_episodes: int = 40
    tau: float = 0.3
    risk: str = "env"
    """HG-DAgger's auto gate: ``env`` also takes over on the env's risk predicate, ``none`` on action deviation only."""
    gate_window: int = 1
    """HG-DAgger's auto gate: steps its deviation is averaged over before the comparison with ``tau``."""
    recover_steps: int = 5
    """HG-DAgger's auto gate: safe, agreeing expert steps before it hands back (``ilkit dagger --recover-steps``)."""
    gate_deviation: str = "action"
    """HG-DAgger's auto gate: ``action`` (``||a_learner - a_expert||``) or ``regret`` (the expert's score or cost gap,
    ``ilkit dagger --gate-deviation``)."""
    gate_novelty: float | None = None
    """HG-DAgger's auto gate: take over where the state is new to the learner instead of on deviation (``ilkit dagger --gate-novelty``)."""
    label_pre_steps: int = 0
    """HG-DAgger: the expert also labels the last N learner steps before each take-over (``ilkit dagger --label-pre-steps``)."""
    rollout_steps: int | None = None
    """Cap on each DAgger / HG-DAgger learner rollout (None: the env's limit)."""
    beta: str = "constant:0"
    """Plain DAgger's beta schedule (``ilkit dagger --beta``); HG-DAgger's gate decides instead."""
    query: str = "all"
    """Plain DAgger's queries (``ilkit dagger --query``): ``all``, ``ensemble:Q`` (needs ``train_seeds`` >= 2) or ``novelty:R``."""
    retrain: str = "scratch"
    """DAgger / HG-DAgger per round: ``scratch`` (a fresh policy) or ``finetune`` (continue the last round's)."""
    finetune_steps: int | None = None
    """Training steps of each fine-tuned round (None: ``steps``)."""
    methods: Sequence[str] = ("dagger", "hg-dagger")
    """Which interactive methods to run (BC always runs: the verdicts compare against it)."""
    samplers: Sequence[str] = SAMPLERS
    """Samplers of every interactive method, one curve each (``ilkit dagger --sampler``: uniform, balanced:P, iwr, ...)."""
    train_seeds: int = 1
    """Policies trained per point on the same data, from seeds s + 1000 j; the point is their mean
    (``ilkit dagger --train-seeds``). Costs training and evaluation, never expert labels."""
    seed: int = 0
    repeats: int = 1
    """Independent runs per curve, at seeds seed + REPEAT_STRIDE * r (their demos, rollouts and training
    seeds never overlap); rows are their means."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Options passed to every env (e.g. a short ``horizon`` for track in tests)."""
    metaworld_obs: str = "full"
    """What Meta-World policies read: ``full`` or ``relative`` (as in ``ilkit bench suite``)."""
    refine_bc: bool = True
    """Bisect BC's grid (more demo counts between two of ``bc_demos``) while a BC point could decide an UNDECIDED verdict."""

    def dagger_config(self, env: str, method: str, sampler: str, data: str, env_kwargs: dict[str, Any],
                      obs_dims: list[int] | None) -> DaggerConfig:
        """The config of one interactive curve: ``method`` (dagger or hg-dagger) with ``sampler`` from ``data``."""
        gated = METHODS[method] != "none"
        gate = GateConfig(tau=self.tau, recover_steps=self.recover_steps, window=self.gate_window, deviation=self.gate_deviation,
                          novelty=self.gate_novelty, risk=self.risk, label_pre_steps=self.label_pre_steps) if gated else None
        return DaggerConfig(
            env=env, data=data, rounds=self.rounds, per_round=self.per_round, beta=self.beta, sampler=sampler, retrain=self.retrain,
            finetune_steps=self.finetune_steps, rollout_steps=self.rollout_steps, train_seeds=self.train_seeds,
            eval_episodes=self.eval_episodes, seed=self.seed, env_kwargs=env_kwargs,
            policy=PolicySpec(head=self.policy, chunk=self.chunk, obs_dims=obs_dims, hidden=self.hidden, depth=self.depth, execute=self.execute),
            train=TrainConfig(steps=self.steps, progress=False), gate=gate, query=None if gated else QueryConfig.parse(self.query))

    def __post_init__(self) -> None:
        counts = {"--repeats": self.repeats, "--train-seeds": self.train_seeds, "--init-demos": self.init_demos, "--per-round": self.per_round,
                  "--steps": self.steps, "--hidden": self.hidden, "--depth": self.depth, "--eval-episodes": self.eval_episodes}
        bad = [f"{k} {v}" for k, v in counts.items() if v < 1]
        bad += [f"--bc-demos {n}" for n in self.bc_demos if n < 1] + ([f"--rounds {self.rounds}"] if self.rounds < 0 else [])
        bad += [f"--tau {self.tau}"] if not self.tau > 0 else []
        bad += [f"--gate-window {self.gate_window}"] if self.gate_window < 1 else []
        bad += [f"--recover-steps {self.recover_steps}"] if self.recover_steps < 1 else []
        bad += [f"--label-pre-steps {self.label_pre_steps}"] if self.label_pre_steps < 0 else []
        bad += [f"--gate-novelty {self.gate_novelty}"] if self.gate_novelty is not None and not self.gate_novelty >= 0 else []
        if self.gate_deviation not in DEVIATIONS:
            raise IlkitError(f"bench dagger: --gate-deviation {self.gate_deviation!r}: use {' or '.join(DEVIATIONS)}")
        bad += [f"--rollout-steps {self.rollout_steps}"] if self.rollout_steps is not None and self.rollout_steps < 1 else []
        if not self.samplers or len({folder_name(s) for s in self.samplers}) < len(self.samplers):
            raise IlkitError(f"bench dagger: --samplers {','.join(self.samplers)}: name each sampler once")
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown or not self.methods:
            raise IlkitError(f"--methods {','.join(self.methods)}: choose from {', '.join(METHODS)}")
        for method in self.methods:  # the runs' own configs check every shared setting, once
            for sampler in self.samplers:
                self.dagger_config("fork", method, sampler, "data", {}, None)
        if bad or not self.bc_demos:
            raise IlkitError(f"bench dagger: {', '.join(bad) or '--bc-demos (empty)'}: counts must be >= 1 "
                             "(--rounds >= 0, --tau > 0)")
        check_metaworld_obs(self.metaworld_obs)
        if self.chunk < 1:
            raise IlkitError(f"bench dagger: --chunk {self.chunk}: use a chunk length >= 1")
        try:
            check_settings(self.policy, chunk=self.chunk, hidden=self.hidden, depth=self.depth)
        except IlkitError as e:
            raise IlkitError(f"bench dagger: {e}") from None
        try:
            make_executor(self.execute, self.chunk)
        except IlkitError as e:
            raise IlkitError(f"bench dagger: --execute {self.execute}: {e}") from None

    @classmethod
    def quick(cls, seed: int = 0) -> "BenchConfig":
        """A smoke-sized run (seconds), for tests; its numbers mean nothing."""
        return cls(bc_demos=(2, 4), init_demos=2, rounds=1, per_round=1, steps=20, hidden=16, depth=1, eval_episodes=2, seed=seed)


def folder_name(sampler: str) -> str:
    """A sampler spec as a run folder's suffix: ``balanced:0.5`` -> ``balanced0.5`` (punctuation dropped)."""
    return re.sub(r"[^A-Za-z0-9._-]", "", sampler)


def resolvable(name: str) -> bool:
    """True when ``name`` resolves to an env with a scripted expert that can be built here."""
    try:
        spec = env_spec(name)
        make_env(name).close()
    except Exception:  # noqa: BLE001 - an adapter missing its package is "not available", whatever it raises
        return False
    return spec.expert is not None


def env_view(env: str, cfg: BenchConfig) -> tuple[dict[str, Any], list[int] | None]:
    """(env kwargs, policy obs_dims) of every run on ``env``: ``cfg.env_kwargs`` plus the Meta-World view."""
    view, obs_dims = metaworld_view(env, cfg.metaworld_obs)
    return {**cfg.env_kwargs, **view}, obs_dims


def run_env(env: str, cfg: BenchConfig, root: Path) -> list[dict[str, Any]]:
    """All rows for one env (of one seed), with ``root``'s writer lock held: a second bench (or a worker
    a killed bench left running) on the same folder stops with a one-line error instead of interleaving."""
    with holding(root, "bench dagger folder"):
        return env_rows(env, cfg, root)


def env_rows(env: str, cfg: BenchConfig, root: Path) -> list[dict[str, Any]]:
    """``run_env``'s rows: the expert, BC's grid, then each interactive method and sampler."""
    kw, obs_dims = env_view(env, cfg)
    common = expert_and_demos(env, cfg, root)
    rows = [bc_row(env, cfg, root, n, common) for n in cfg.bc_demos]
    init = root / "init"
    ensure_demos(env, init, cfg.init_demos, seed=cfg.seed, env_kwargs=kw)
    for method in cfg.methods:
        gate = METHODS[method]
        for sampler in cfg.samplers:
            dcfg = cfg.dagger_config(env, method, sampler, str(init), kw, obs_dims)
            for r in interactive_rows(dcfg, root / f"{method}-{folder_name(sampler)}"):
                rows.append({**common, "method": method, "sampler": sampler, "round": r["round"], "demos": cfg.init_demos,
                             **{k: r[k] for k in PER_POINT if k in r}})
    return rows


def expert_and_demos(env: str, cfg: BenchConfig, root: Path) -> dict[str, Any]:
    """Evaluates the expert and collects BC's ``max(cfg.bc_demos)`` demos into ``root/demos`` (seeds
    ``cfg.seed``, ``cfg.seed + 1``, ...); returns the fields every row of ``env`` shares."""
    kw, _ = env_view(env, cfg)
    ex, _ = evaluate_expert(env, cfg.eval_episodes, seed=1000, env_kwargs=kw)
    ensure_demos(env, root / "demos", max(cfg.bc_demos), seed=cfg.seed, env_kwargs=kw)
    return {"env": env, "expert_success_rate": ex.success_rate, "expert_mean_return": ex.mean_return}


def bc_row(env: str, cfg: BenchConfig, root: Path, n: int, common: dict[str, Any]) -> dict[str, Any]:
    """BC trained on the first ``n`` demos of ``root/demos`` (``cfg.train_seeds`` policies), evaluated; the
    row is appended to ``root/bc_rows.jsonl``, and a row for ``n`` already there is returned as it is."""
    with holding(root, "bench dagger folder"):
        return measured_bc_row(env, cfg, root, n, common)


def measured_bc_row(env: str, cfg: BenchConfig, root: Path, n: int, common: dict[str, Any]) -> dict[str, Any]:
    """``bc_row``'s work, under the folder's lock."""
    cache = root / "bc_rows.jsonl"
    measured = read_jsonl(cache)
    for row in measured:
        if row.get("demos") == n:
            return row
    kw, _ = env_view(env, cfg)
    ds = Dataset(root / "demos")
    evs = []
    for pol in bc_policies(env, cfg, ds, n):
        rep, _ = evaluate_policy(pol, env, cfg.eval_episodes, seed=1000, env_kwargs=kw)
        evs.append({"success_rate": rep.success_rate, "mean_return": rep.mean_return})
    ev = mean_evaluations(evs) if cfg.train_seeds > 1 else evs[0]
    row = {**common, "method": "bc", "sampler": "uniform", "round": None, "demos": n,
           "expert_labels": sum(m.length for m in ds.episodes[:n]), **ev}
    append_jsonl(cache, row, measured)
    return row


def bc_policies(env: str, cfg: BenchConfig, demos: Dataset, n: int) -> Iterator[Policy]:
    """BC's ``cfg.train_seeds`` policies on the first ``n`` episodes of ``demos`` (policy j from seed ``cfg.seed + 1000 j``),
    one at a time as each is trained."""
    _, obs_dims = env_view(env, cfg)
    for j in range(cfg.train_seeds):
        tcfg = TrainConfig(steps=cfg.steps, batch_size=256, seed=cfg.seed + TRAIN_SEED_STRIDE * j, progress=False)
        yield train_on_dataset(demos, cfg.policy, tcfg, None, episodes=list(range(n)), hidden=cfg.hidden, depth=cfg.depth,
                               chunk=cfg.chunk, execute=cfg.execute, obs_dims=obs_dims)[0]


def interactive_rows(dcfg: DaggerConfig, out: Path) -> list[dict[str, Any]]:
    """Round rows 0..``dcfg.rounds`` of the DAgger run in ``out``: a new run, or a kept one (a resumed
    bench's) continued, or cut at ``dcfg.rounds`` if it went further; a kept run must have ``dcfg``'s settings."""
    if not (out / "dagger.json").is_file():
        return DaggerRun(dcfg, out).run()
    run = DaggerRun.resume(out)
    kept = to_dict(run.cfg)
    for k, want in to_dict(dcfg).items():
        have = kept[k]
        same = Path(have).resolve() == Path(want).resolve() if k == "data" and have and want else have == want
        if k != "rounds" and not same:
            raise IlkitError(f"bench dagger --resume: the kept run {out} has {k} = {have!r}, this bench asks {want!r}")
    done = run.finished_rounds()
    if len(done) > dcfg.rounds:
        return done[: dcfg.rounds + 1]
    run.cfg.rounds = dcfg.rounds
    return run.run()


def repeat_seeds(seed: int, repeats: int) -> list[int]:
    """The seeds of a bench's repeats (their folders are WORKDIR/ENV/seedS when repeats > 1)."""
    return [seed + REPEAT_STRIDE * r for r in range(repeats)]


def run_repeats(env: str, cfg: BenchConfig, root: Path, jobs: int = 1) -> tuple[list[dict[str, Any]], list[list[dict[str, Any]]]]:
    """One env's rows averaged over ``cfg.repeats`` seeds, and each seed's own rows (BC's grid refined
    where the verdicts need it, with ``cfg.refine_bc``); the repeats run in ``jobs`` processes."""
    seeds = repeat_seeds(cfg.seed, cfg.repeats)
    roots = [root] if cfg.repeats == 1 else [root / f"seed{s}" for s in seeds]
    cfgs = [replace(cfg, seed=s, repeats=1) for s in seeds]
    runs = in_workers(run_env, [(env, c, r) for c, r in zip(cfgs, roots)], jobs)
    if cfg.refine_bc:
        commons = [{k: run[0][k] for k in ("env", "expert_success_rate", "expert_mean_return")} for run in runs]
        refine_bc(runs, lambda n: in_workers(bc_row, [(env, c, r, n, m) for c, r, m in zip(cfgs, roots, commons)], jobs))
    if cfg.repeats == 1:
        return runs[0], runs
    return mean_rows(runs, seeds), runs


def run_bench(envs: Sequence[str], cfg: BenchConfig, workdir: str | Path | None = None,
              resume: bool = False, jobs: int = 1) -> tuple[list[dict], list[dict], list[str]]:
    """Rows, verdicts, and the env names skipped because they do not resolve here. In ``workdir`` (a new or
    empty folder) the demos and runs are kept, and ``ilkit dagger --resume DIR --rounds N`` continues a run,
    e.g. DIR = WORKDIR/metaworld_reach-v3/hg-dagger-balanced0.5 (with repeats, WORKDIR/ENV/seedS/...).
    With ``resume`` the workdir is an earlier bench's, and what it holds is reused (see the module doc).
    ``jobs`` > 1 runs the repeats side by side, one process each (the rows are the same)."""
    if jobs < 1:
        raise IlkitError(f"bench dagger: --jobs {jobs}: use 1 or more processes")
    saved = cfg
    if resume:
        saved = check_resumable(cfg, workdir)
    elif workdir is not None and Path(workdir).exists() and (not Path(workdir).is_dir() or any(Path(workdir).iterdir())):
        raise IlkitError(f"bench dagger: --workdir {workdir} is not a new or empty folder (its demos would be appended to; "
                         "--resume reuses an earlier bench's)")
    if workdir is not None:
        Path(workdir).mkdir(parents=True, exist_ok=True)
        write_json(Path(workdir) / "bench.json", config_json(saved))
    use = [e for e in envs if resolvable(e)]
    skipped = [e for e in envs if e not in use]
    if not use:
        raise IlkitError(f"bench dagger: none of the envs {', '.join(envs)} is available here")
    tmp = tempfile.TemporaryDirectory() if workdir is None else None
    root = Path(tmp.name if tmp else workdir).absolute()  # the runs' saved configs name their demos by this path
    rows: list[dict[str, Any]] = []
    targets: list[dict[str, Any]] = []
    for env in use:
        mean, runs = run_repeats(env, cfg, root / env.replace("/", "_"), jobs)
        rows += mean
        targets += with_seed_verdicts(verdicts(mean), [verdicts(r) for r in runs])
    if tmp is not None:
        tmp.cleanup()
    return rows, targets, skipped


def bench_output(cfg: BenchConfig, rows: list[dict], targets: list[dict], skipped: list[str]) -> dict[str, Any]:
    """What ``--json`` prints: the rows and verdicts with the settings and seeds that made them (what
    ``ilkit bench pool`` needs to pool benches run at other seeds), and the machine they ran on."""
    return {"bench": "dagger", "config": config_json(cfg), "seeds": repeat_seeds(cfg.seed, cfg.repeats), "rows": rows,
            "targets": targets, "skipped": skipped, "machine": machine()}


def config_json(cfg: BenchConfig) -> dict[str, Any]:
    """``cfg`` as the JSON object saved in WORKDIR/bench.json (sequences as lists)."""
    return json.loads(json.dumps(asdict(cfg)))


def check_resumable(cfg: BenchConfig, workdir: str | Path | None) -> BenchConfig:
    """One-line errors unless ``workdir`` holds an earlier bench whose settings differ from ``cfg`` only in
    ``RESUMABLE`` (and ``SEED_SET``, as it says); returns the config the workdir's bench.json is to record:
    ``cfg``, with the saved seeds where ``cfg`` reads a subset of them."""
    if workdir is None:
        raise IlkitError("bench dagger: --resume needs --workdir DIR, the earlier bench's")
    path = Path(workdir) / "bench.json"
    if not path.is_file():
        raise IlkitError(f"bench dagger --resume: {workdir} holds no bench.json (not a bench dagger workdir)")
    saved = read_json_object(path, f"bench dagger --resume: {path}")
    for k, want in config_json(cfg).items():
        have = saved.get(k, ADDED_SETTINGS.get(k))
        if k not in RESUMABLE + SEED_SET and have != want:
            flag = "--" + k.replace("_", "-")
            raise IlkitError(f"bench dagger --resume: {path} has {k} = {have!r}, this run {flag} {want!r} "
                             f"(only {', '.join('--' + r.replace('_', '-') for r in RESUMABLE)} may change, and "
                             "--seed / --repeats within a workdir of repeats)")
    return check_seed_set(cfg, saved.get("seed"), saved.get("repeats"), path)


def check_seed_set(cfg: BenchConfig, seed: Any, repeats: Any, path: Path) -> BenchConfig:
    """``check_resumable``'s rule for ``SEED_SET`` against the saved ``seed`` and ``repeats``."""
    if (seed, repeats) == (cfg.seed, cfg.repeats):
        return cfg
    held = f"{path} has seed = {seed!r}, repeats = {repeats!r}, this run --seed {cfg.seed} --repeats {cfg.repeats}"
    if not (isinstance(seed, int) and isinstance(repeats, int)) or repeats < 2 or cfg.repeats < 2:
        raise IlkitError(f"bench dagger --resume: {held} (the seeds may change only between benches of "
                         "--repeats 2 or more, which keep a folder per seed)")
    if set(repeat_seeds(cfg.seed, cfg.repeats)) <= set(repeat_seeds(seed, repeats)):
        return replace(cfg, seed=seed, repeats=repeats)
    if cfg.seed == seed and cfg.repeats > repeats:
        return cfg
    raise IlkitError(f"bench dagger --resume: {held}: neither a subset of its seeds nor more repeats "
                     f"from its --seed {seed}")


def each_figure(row: dict[str, Any], key: str) -> list[tuple[int, float]]:
    """A point's underlying (expert labels, ``success_rate`` or ``mean_return``) pairs: per repeat (each
    at its own labels), else per training seed."""
    if "runs" in row:
        return [(run["expert_labels"], run[key]) for run in row["runs"]]
    return [(row["expert_labels"], y) for y in row.get(key + "s", [row[key]])]


def save_plot(rows: list[dict[str, Any]], targets: list[dict[str, Any]], path: str | Path) -> Path:
    """Per env: success (return where the env has none) vs expert labels, one line per method and
    sampler, each point's repeats / training seeds as faint dots, the 95% level and BC's half-need line."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    from ilkit.eval.plots import save_figure  # selects the Agg backend

    envs = list(dict.fromkeys(r["env"] for r in rows))
    fig, axes = plt.subplots(1, len(envs), figsize=(4.8 * len(envs), 3.6), squeeze=False)
    for ax, env in zip(axes[0], envs):
        er = [r for r in rows if r["env"] == env]
        use_success = er[0]["expert_success_rate"] > 0
        key = "success_rate" if use_success else "mean_return"
        lo = min(r["mean_return"] for r in er)
        level = FRACTION * er[0]["expert_success_rate"] if use_success else lo + FRACTION * (er[0]["expert_mean_return"] - lo)
        samplers = dict.fromkeys(r["sampler"] for r in er if r["method"] != "bc")
        curves = [("bc", "uniform")] + [(m, s) for m in dict.fromkeys(r["method"] for r in er if r["method"] != "bc") for s in samplers]
        for i, (method, sampler) in enumerate(curves):
            pts = sorted((r for r in er if r["method"] == method and r["sampler"] == sampler), key=lambda r: r["expert_labels"])
            if not pts:
                continue
            colour = "k" if method == "bc" else f"C{i}"
            for r in pts:
                xs, ys = zip(*each_figure(r, key))
                ax.scatter(xs, ys, s=7, color=colour, alpha=0.3, lw=0)
            ax.plot([r["expert_labels"] for r in pts], [r[key] for r in pts], "o-" if method == "bc" else ".-",
                    color=colour, ms=4, lw=1.2, label="bc" if method == "bc" else f"{method} {sampler}")
        ax.axhline(level, color="0.4", ls="--", lw=0.8, label=f"{FRACTION:.0%} of expert")
        bracket = next(((t["bc_labels_lower"], t["bc_labels"]) for t in targets if t["env"] == env), None)
        if bracket is not None:
            lower, upper = bracket
            if upper is not None and lower < upper:  # BC's grid brackets its need: shade what it cannot tell
                ax.axvspan(max(lower, 1) / 2, upper / 2, color="0.85", lw=0, label="half of BC's labels (bracket)")
            else:
                ax.axvline((upper or lower) / 2, color="0.4", ls=":", lw=0.8,
                           label="half of BC's labels" if upper is not None else "half of BC's largest budget")
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
        ax.xaxis.set_minor_formatter(FuncFormatter(lambda x, _: f"{x:g}" if f"{x:.0e}"[0] in "25" else ""))
        if use_success:
            ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("expert labels")
        ax.set_ylabel("success rate" if use_success else "mean return")
        ax.set_title(env, fontsize=9)
        ax.legend(fontsize=7)
    return save_figure(fig, path, dpi=110)

