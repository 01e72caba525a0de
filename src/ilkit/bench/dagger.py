"""``ilkit bench dagger``: success and return vs expert labels for BC, DAgger and HG-DAgger.

Per env: the expert on the evaluation seeds; BC trained on more and more demonstrations; DAgger
(by default beta = 0 after round 0) and HG-DAgger (auto gate) from a few demonstrations, each with
the ``uniform`` and ``balanced:0.5`` samplers, one row per round. Every row counts the expert labels
the policy was trained on (demonstration steps + correction steps). With ``repeats`` > 1 the whole
run is repeated at independent seeds and every row is the mean of the repeats' rows, each seed's own
figures kept in its ``runs`` (``jobs`` > 1 runs the repeats in that many processes, with the same rows).
With ``dagger.train_seeds`` > 1 every point (BC's too) is the mean of that many policies trained on
the same data from different seeds; in DAgger the first of them drives the next round's rollouts.

The config nests the runs' own: ``BenchConfig.dagger`` holds every setting ``ilkit dagger`` reads
(rounds, per_round, beta, policy.*, train.*, gate.*, query.*, ...), and the bench fills in the env,
the demos, the sampler and the seed of each curve. BC trains with ``dagger.policy`` and ``dagger.train``.

A kept ``workdir`` holds ``bench.json`` (the config), per env (per seed with repeats) ``demos/``,
``init/``, ``bc_rows.jsonl`` (each BC point as it is measured), one DAgger run per curve and ``.lock``
(held by the process working there: ``ilkit.data.lock``). With ``resume`` the bench reuses them: it
collects only the demos it lacks, trains only the BC points it lacks, and extends each run to
``dagger.rounds`` (``RESUMABLE`` and ``SEED_SET`` name the settings that may change: a resume with
``--seed S --repeats 3`` on a nine-seed workdir gives those three seeds' rows).

Judging the curves against a target (and pooling seed sets run apart) is not the bench's job: the
scripts in the repository's ``benchmarks/`` folder read its ``--json`` output.
"""

from __future__ import annotations

import copy
import re
import tempfile
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from ilkit.algos.bc import TrainConfig, check_spec, train_on_dataset
from ilkit.algos.dagger.config import TRAIN_SEED_STRIDE, DaggerConfig, GateConfig, QueryConfig
from ilkit.algos.dagger.loop import DaggerRun, mean_evaluations
from ilkit.bench.suite import check_metaworld_obs, metaworld_view
from ilkit.bench.workers import in_workers
from ilkit.collect.recorder import ensure_demos
from ilkit.config import from_dict, save, set_path, to_dict
from ilkit.data.dataset import Dataset
from ilkit.data.jsonl import append_jsonl, read_json_object, read_jsonl
from ilkit.data.lock import holding
from ilkit.envs.registry import env_spec, make_env
from ilkit.errors import IlkitError
from ilkit.eval.evaluate import evaluate_expert, evaluate_policy
from ilkit.policies.config import PolicySpec
from ilkit.policies.policy import Policy

SAMPLERS = ("uniform", "balanced:0.5")
METHODS = {"dagger": "none", "hg-dagger": "auto"}  # method -> gate
RESUMABLE = ("dagger.rounds", "bc_demos", "methods", "samplers")
"""Settings (dotted keys) a ``resume`` may change: each adds rows or rounds and leaves the measured ones as they are."""
SEED_SET = ("seed", "repeats")
"""Settings a ``resume`` may also change where the workdir holds one folder per seed (``repeats`` > 1
before and now): to a subset of its seeds (e.g. three of nine: their mean), or to more repeats from the
same first seed (the new seeds are run, the kept ones reused)."""
PER_CURVE = {"env": "--envs", "data": "init_demos", "init_run": "init_demos", "demos": "init_demos", "sampler": "samplers",
             "seed": "seed"}
"""``DaggerConfig`` fields the bench sets for each curve, with the bench setting that decides them."""
REPEAT_STRIDE = 1_000_000
"""Seed offset between repeats. Seeds s and s + 1 share most env seeds (demos are collected from s, s + 1,
..., rollouts from s + 100000 + ...), so repeats are spaced apart to be independent."""
PER_POINT = ("expert_labels", "success_rate", "mean_return", "success_rates", "mean_returns")
"""What a bench row takes from a DAgger round's row (the per-training-seed lists only with train_seeds > 1)."""
EXPERT = ("expert_success_rate", "expert_mean_return")
"""The expert's figures in every row of an env (one per seed in a mean row's ``runs``)."""


@dataclass
class DaggerSettings(DaggerConfig):
    """``ilkit dagger``'s settings shared by every curve of a bench (``BenchConfig.dagger``).

    A ``DaggerConfig`` whose ``gate`` (HG-DAgger's curves; None: ``GateConfig()``) and ``query`` (plain
    DAgger's curves) may both be set, as each goes to its own method. The fields in ``PER_CURVE`` are the
    bench's to set and stay at their defaults here; the DaggerConfig of each curve (``curve``) checks the rest."""

    def __post_init__(self) -> None:
        default = DaggerConfig()
        for k, where in PER_CURVE.items():
            if getattr(self, k) != getattr(default, k):
                raise IlkitError(f"dagger.{k} = {getattr(self, k)!r}: the bench sets it for each curve (set {where} instead)")
        if self.gate is None:
            self.gate = GateConfig()

    def curve(self, method: str, env: str, sampler: str, data: str, seed: int, env_kwargs: dict[str, Any],
              obs_dims: list[int] | None) -> DaggerConfig:
        """The config of one interactive curve: ``method`` (dagger or hg-dagger) with ``sampler`` from ``data``."""
        gated = METHODS[method] != "none"
        shared = {f.name: copy.deepcopy(getattr(self, f.name)) for f in fields(DaggerConfig)}
        return DaggerConfig(**{**shared, "env": env, "data": data, "sampler": sampler, "seed": seed, "env_kwargs": env_kwargs,
                               "policy": self.policy_for(obs_dims), "gate": shared["gate"] if gated else None,
                               "query": None if gated else shared["query"]})

    def policy_for(self, obs_dims: list[int] | None) -> PolicySpec:
        """``policy`` with the env view's ``obs_dims`` (None: the policy's own)."""
        return replace(self.policy, obs_dims=obs_dims if obs_dims is not None else self.policy.obs_dims)


def bench_dagger() -> DaggerSettings:
    """The bench's default run settings (smaller than ``ilkit dagger``'s: a bench trains many runs)."""
    return DaggerSettings(rounds=4, per_round=5, eval_episodes=40, policy=PolicySpec(hidden=128, depth=2),
                          train=TrainConfig(steps=1500, progress=False), gate=GateConfig())


@dataclass
class BenchConfig:
    """Budgets of one bench run: BC's grid, the curves, the seeds, and the runs' own settings (``dagger``)."""

    bc_demos: Sequence[int] = (5, 10, 20, 40, 80)
    """BC's grid: the demo counts it is trained on, one point each."""
    init_demos: int = 5
    """Demonstrations every DAgger and HG-DAgger curve starts from (its round 0 is BC on them)."""
    methods: Sequence[str] = ("dagger", "hg-dagger")
    """Which interactive methods to run (BC always runs)."""
    samplers: Sequence[str] = SAMPLERS
    """Samplers of every interactive method, one curve each (``ilkit dagger``'s ``sampler``: uniform, balanced:P, iwr, ...)."""
    seed: int = 0
    """Seed of the demos, the rollouts and the training (repeat r runs at seed + REPEAT_STRIDE * r)."""
    repeats: int = 1
    """Independent runs per curve, at seeds seed + REPEAT_STRIDE * r (their demos, rollouts and training
    seeds never overlap); rows are their means."""
    metaworld_obs: str = "full"
    """What Meta-World policies read: ``full`` or ``relative`` (as in ``ilkit bench suite``)."""
    dagger: DaggerSettings = field(default_factory=bench_dagger)
    """Every setting shared with ``ilkit dagger`` (rounds, per_round, beta, retrain, train_seeds, eval_episodes,
    env_kwargs, policy.*, train.*, gate.* for HG-DAgger, query.* for plain DAgger); BC reads policy and train."""

    def __post_init__(self) -> None:
        bad = [f"{k} {v}" for k, v in (("repeats", self.repeats), ("init_demos", self.init_demos)) if v < 1]
        bad += [f"bc_demos {n}" for n in self.bc_demos if n < 1]
        if bad or not self.bc_demos:
            raise IlkitError(f"bench dagger: {', '.join(bad) or 'bc_demos (empty)'}: counts must be >= 1")
        if not self.samplers or len({folder_name(s) for s in self.samplers}) < len(self.samplers):
            raise IlkitError(f"bench dagger: samplers {','.join(self.samplers)}: name each sampler once")
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown or not self.methods:
            raise IlkitError(f"--methods {','.join(self.methods)}: choose from {', '.join(METHODS)}")
        check_metaworld_obs(self.metaworld_obs)
        p = self.dagger.policy  # BC trains it too, before any run would check it
        check_spec(p)
        for method in self.methods:  # the runs' own configs check every shared setting, once
            for sampler in self.samplers:
                self.dagger.curve(method, "fork", sampler, "data", self.seed, {}, None)

    @classmethod
    def quick(cls, seed: int = 0) -> "BenchConfig":
        """A smoke-sized run (seconds), for tests; its numbers mean nothing."""
        return cls(bc_demos=(2, 4), init_demos=2, seed=seed,
                   dagger=DaggerSettings(rounds=1, per_round=1, eval_episodes=2, policy=PolicySpec(hidden=16, depth=1),
                                         train=TrainConfig(steps=20, progress=False), gate=GateConfig()))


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
    """(env kwargs, policy obs_dims) of every run on ``env``: ``cfg.dagger.env_kwargs`` plus the Meta-World view."""
    view, obs_dims = metaworld_view(env, cfg.metaworld_obs)
    return {**cfg.dagger.env_kwargs, **view}, obs_dims


def run_env(env: str, cfg: BenchConfig, root: Path) -> list[dict[str, Any]]:
    """All rows for one env (of one seed), with ``root``'s writer lock held: a second bench (or a worker
    a killed bench left running) on the same folder stops with a one-line error instead of interleaving."""
    with holding(root, "bench dagger folder"):
        return env_rows(env, cfg, root)


def env_rows(env: str, cfg: BenchConfig, root: Path) -> list[dict[str, Any]]:
    """``run_env``'s rows: the expert, BC's grid, then each interactive method and sampler."""
    kw, obs_dims = env_view(env, cfg)
    common = expert_and_demos(env, cfg, root)
    rows = [measured_bc_row(env, cfg, root, n, common) for n in cfg.bc_demos]
    init = root / "init"
    ensure_demos(env, init, cfg.init_demos, seed=cfg.seed, env_kwargs=kw)
    for method in cfg.methods:
        for sampler in cfg.samplers:
            dcfg = cfg.dagger.curve(method, env, sampler, str(init), cfg.seed, kw, obs_dims)
            for r in interactive_rows(dcfg, root / f"{method}-{folder_name(sampler)}"):
                rows.append({**common, "method": method, "sampler": sampler, "round": r["round"], "demos": cfg.init_demos,
                             **{k: r[k] for k in PER_POINT if k in r}})
    return rows


def expert_and_demos(env: str, cfg: BenchConfig, root: Path) -> dict[str, Any]:
    """Evaluates the expert and collects BC's ``max(cfg.bc_demos)`` demos into ``root/demos`` (seeds
    ``cfg.seed``, ``cfg.seed + 1``, ...); returns the fields every row of ``env`` shares."""
    kw, _ = env_view(env, cfg)
    d = cfg.dagger
    ex, _ = evaluate_expert(env, d.eval_episodes, seed=d.eval_seed, expert=d.expert, num_envs=d.num_envs, env_kwargs=kw)
    ensure_demos(env, root / "demos", max(cfg.bc_demos), seed=cfg.seed, env_kwargs=kw)
    return {"env": env, "expert_success_rate": ex.success_rate, "expert_mean_return": ex.mean_return}


def measured_bc_row(env: str, cfg: BenchConfig, root: Path, n: int, common: dict[str, Any]) -> dict[str, Any]:
    """BC trained on the first ``n`` demos of ``root/demos`` (``dagger.train_seeds`` policies), evaluated; the
    row is appended to ``root/bc_rows.jsonl``, and a row for ``n`` already there is returned as it is."""
    cache = root / "bc_rows.jsonl"
    measured = read_jsonl(cache)
    for row in measured:
        if row.get("demos") == n:
            return row
    kw, _ = env_view(env, cfg)
    ds = Dataset(root / "demos")
    evs = []
    for pol in bc_policies(env, cfg, ds, n):
        rep, _ = evaluate_policy(pol, env, cfg.dagger.eval_episodes, seed=cfg.dagger.eval_seed, num_envs=cfg.dagger.num_envs, env_kwargs=kw)
        evs.append({"success_rate": rep.success_rate, "mean_return": rep.mean_return})
    ev = mean_evaluations(evs) if cfg.dagger.train_seeds > 1 else evs[0]
    row = {**common, "method": "bc", "sampler": "uniform", "round": None, "demos": n,
           "expert_labels": sum(m.length for m in ds.episodes[:n]), **ev}
    append_jsonl(cache, row, measured)
    return row


def bc_policies(env: str, cfg: BenchConfig, demos: Dataset, n: int) -> Iterator[Policy]:
    """BC's ``dagger.train_seeds`` policies on the first ``n`` episodes of ``demos`` (policy j from seed
    ``cfg.seed + 1000 j``), with ``dagger.policy`` and ``dagger.train``, one at a time as each is trained."""
    _, obs_dims = env_view(env, cfg)
    spec = asdict(cfg.dagger.policy_for(obs_dims))
    head = spec.pop("head")
    for j in range(cfg.dagger.train_seeds):
        tcfg = replace(cfg.dagger.train, seed=cfg.seed + TRAIN_SEED_STRIDE * j, progress=False)
        yield train_on_dataset(demos, head, tcfg, None, episodes=list(range(n)), **spec)[0]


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


def run_repeats(env: str, cfg: BenchConfig, root: Path, jobs: int = 1) -> list[dict[str, Any]]:
    """One env's rows averaged over ``cfg.repeats`` seeds (each seed's own figures in a row's ``runs``);
    the repeats run in ``jobs`` processes."""
    seeds = repeat_seeds(cfg.seed, cfg.repeats)
    roots = [root] if cfg.repeats == 1 else [root / f"seed{s}" for s in seeds]
    runs = in_workers(run_env, [(env, replace(cfg, seed=s, repeats=1), r) for s, r in zip(seeds, roots)], jobs)
    return runs[0] if cfg.repeats == 1 else mean_rows(runs, seeds)


def mean_rows(runs: list[list[dict[str, Any]]], seeds: list[int]) -> list[dict[str, Any]]:
    """Row i of the result is the mean of row i of every run (the runs share one grid); its ``runs``
    list keeps each seed's own figures (and, with train_seeds > 1, each of its policies'), the expert's too."""
    averaged = ("success_rate", "mean_return", "expert_success_rate", "expert_mean_return")
    out = []
    for same in zip(*runs, strict=True):
        mean = {k: sum(r[k] for r in same) / len(same) for k in averaged}
        each = [{"seed": s, **{k: r[k] for k in PER_POINT + EXPERT if k in r}} for s, r in zip(seeds, same)]
        first = {k: v for k, v in same[0].items() if k not in ("success_rates", "mean_returns")}
        out.append({**first, **mean, "expert_labels": round(sum(r["expert_labels"] for r in same) / len(same)), "runs": each})
    return out


def run_bench(envs: Sequence[str], cfg: BenchConfig, workdir: str | Path | None = None,
              resume: bool = False, jobs: int = 1) -> tuple[list[dict], list[str]]:
    """Rows, and the env names skipped because they do not resolve here. In ``workdir`` (a new or empty
    folder) the demos and runs are kept, and ``ilkit dagger --resume DIR --rounds N`` continues a run,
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
        save(saved, Path(workdir) / "bench.json")
    use = [e for e in envs if resolvable(e)]
    skipped = [e for e in envs if e not in use]
    if not use:
        raise IlkitError(f"bench dagger: none of the envs {', '.join(envs)} is available here")
    tmp = tempfile.TemporaryDirectory() if workdir is None else None
    root = Path(tmp.name if tmp else workdir).absolute()  # the runs' saved configs name their demos by this path
    rows: list[dict[str, Any]] = []
    for env in use:
        rows += run_repeats(env, cfg, root / env.replace("/", "_"), jobs)
    if tmp is not None:
        tmp.cleanup()
    return rows, skipped


def bench_output(cfg: BenchConfig, rows: list[dict], skipped: list[str]) -> dict[str, Any]:
    """What ``--json`` prints: the rows with the settings and seeds that made them (what a script needs
    to pool benches run at other seeds)."""
    return {"bench": "dagger", "config": to_dict(cfg), "seeds": repeat_seeds(cfg.seed, cfg.repeats), "rows": rows,
            "skipped": skipped}


FLAT_KEYS = {"policy": "dagger.policy.head", "hidden": "dagger.policy.hidden", "depth": "dagger.policy.depth",
             "chunk": "dagger.policy.chunk", "execute": "dagger.policy.execute", "steps": "dagger.train.steps",
             "tau": "dagger.gate.tau", "risk": "dagger.gate.risk", "gate_window": "dagger.gate.window",
             "recover_steps": "dagger.gate.recover_steps", "gate_deviation": "dagger.gate.deviation",
             "gate_novelty": "dagger.gate.novelty", "label_pre_steps": "dagger.gate.label_pre_steps",
             **{k: f"dagger.{k}" for k in ("rounds", "per_round", "eval_episodes", "rollout_steps", "beta", "retrain",
                                            "finetune_steps", "train_seeds", "env_kwargs")}}
"""A flat bench.json's field (a workdir kept before ``BenchConfig.dagger``) -> its nested key; ``query``
becomes ``dagger.query`` and ``refine_bc`` (the lab scripts' business now) is dropped."""


def from_flat(saved: dict[str, Any]) -> dict[str, Any]:
    """A bench.json of either layout as the nested mapping ``BenchConfig`` reads."""
    if "dagger" in saved:
        return saved
    out: dict[str, Any] = {}
    for k, v in saved.items():
        if k == "query":
            q = QueryConfig.parse(v)
            out.setdefault("dagger", {})["query"] = None if q is None else {"kind": q.kind, "threshold": q.threshold}
        elif k != "refine_bc":
            set_path(out, FLAT_KEYS.get(k, k), v)
    return out


def flat_items(data: Any, prefix: str = "") -> dict[str, Any]:
    """Nested plain data as ``{"dagger.gate.tau": 0.3, ...}`` (a null part is one item)."""
    if not isinstance(data, dict) or not data and prefix:
        return {prefix.rstrip("."): data}
    return {k: v for key, value in data.items() for k, v in flat_items(value, f"{prefix}{key}.").items()}


def check_resumable(cfg: BenchConfig, workdir: str | Path | None) -> BenchConfig:
    """One-line errors unless ``workdir`` holds an earlier bench whose settings differ from ``cfg`` only in
    ``RESUMABLE`` (and ``SEED_SET``, as it says); returns the config the workdir's bench.json is to record:
    ``cfg``, with the saved seeds where ``cfg`` reads a subset of them. A setting the saved bench.json lacks
    (it was kept before the setting existed) reads as its default, which is what that bench ran."""
    if workdir is None:
        raise IlkitError("bench dagger: --resume needs --workdir DIR, the earlier bench's")
    path = Path(workdir) / "bench.json"
    if not path.is_file():
        raise IlkitError(f"bench dagger --resume: {workdir} holds no bench.json (not a bench dagger workdir)")
    raw = from_flat(read_json_object(path, f"bench dagger --resume: {path}"))
    seed, repeats = raw.get("seed"), raw.get("repeats")
    saved = flat_items(to_dict(from_dict(BenchConfig, {**raw, "seed": 0, "repeats": 1}, str(path))))
    want = flat_items(to_dict(cfg))
    for k in sorted(set(saved) | set(want)):
        if k not in RESUMABLE + SEED_SET and saved.get(k, "(none)") != want.get(k, "(none)"):
            raise IlkitError(f"bench dagger --resume: {path} has {k} = {saved.get(k, '(none)')!r}, this run "
                             f"{want.get(k, '(none)')!r} (only {', '.join(RESUMABLE)} may change, and seed / repeats "
                             "within a workdir of repeats)")
    return check_seed_set(cfg, seed, repeats, path)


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


def save_plot(rows: list[dict[str, Any]], path: str | Path,
              decorate: Callable[[Any, str, list[dict[str, Any]]], None] | None = None) -> Path:
    """Per env: success (return where the env has none) vs expert labels, one line per method and
    sampler, each point's repeats / training seeds as faint dots, and the expert's level. ``decorate(ax,
    env, env_rows)``, if given, draws more on each panel before its legend (e.g. a target's lines)."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    from ilkit.eval.plots import save_figure  # selects the Agg backend

    envs = list(dict.fromkeys(r["env"] for r in rows))
    fig, axes = plt.subplots(1, len(envs), figsize=(4.8 * len(envs), 3.6), squeeze=False)
    for ax, env in zip(axes[0], envs):
        er = [r for r in rows if r["env"] == env]
        use_success = er[0]["expert_success_rate"] > 0
        key = "success_rate" if use_success else "mean_return"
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
        ax.axhline(er[0]["expert_" + key], color="0.6", ls="-", lw=0.8, label="expert")
        if decorate is not None:
            decorate(ax, env, er)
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
