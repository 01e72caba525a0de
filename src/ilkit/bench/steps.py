"""``ilkit bench steps``: success against sampling steps for flow and diffusion, and a reflowed flow student.

Per case (an env with its demos and recipe; default: fork, 100 demos, and metaworld/push-v3, 10 demos,
relative observation), one policy per head trains once; each is evaluated at every sampler step count
(``steps``, set at eval time without retraining, method ``sampler``). The flow policy is then
reflow-distilled (``ilkit.algos.distill``) and the student is evaluated at ``reflow_steps`` (method
``reflow``). Rows:

    env, head, method, steps    what ran
    success_rate                over ``episodes`` seeded episodes (seeds 10,000 + seed ..), the same for every row
    collision_rate              fork-style envs only
    ms_per_decision             median wall time of one chunk for one env (batch 1, one observation of the demos)
    train_seconds               the policy's own training (the student's distillation, pairs included)

Resumable: ``OUT/results.json`` is rewritten after every row; each row carries the key of what produced
it (its run's recipe, the evaluation settings), and a rerun keeps the rows whose key it would produce
again, so a killed run continues and a changed setting redoes only the rows it touches. Finished runs
(``OUT/<env>/<head>-<key>``) are loaded, not retrained.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import torch

from ilkit.algos.bc import TrainConfig, check_spec, finished_run, train_on_dataset
from ilkit.algos.distill import DistillConfig, distill
from ilkit.bench.speed import decision_seconds
from ilkit.bench.suite import check_metaworld_obs, metaworld_view
from ilkit.collect.recorder import ensure_demos
from ilkit.config import from_dict, to_dict
from ilkit.envs.registry import env_spec
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_policy
from ilkit.eval.report import table
from ilkit.policies.checkpoint import load_policy, read_config
from ilkit.policies.config import PolicySpec

EVAL_SEED = 10_000
COLUMNS = ["env", "head", "method", "steps", "success_rate", "collision_rate", "ms_per_decision", "train_seconds"]
SAMPLING = ("flow", "diffusion")


@dataclass
class Case:
    """One env of the bench and what differs there from the bench's shared recipe."""

    env: str
    """ENV name (needs a scripted expert for the demos)."""
    demos: int = 100
    """Expert demos (seeds ``seed``..)."""
    metaworld_obs: str = "full"
    """Meta-World only: ``full`` or ``relative`` (``ilkit bench suite``'s option of the same name)."""
    policy: dict[str, Any] = field(default_factory=dict)
    """``PolicySpec`` fields over the bench's ``policy`` (e.g. ``{chunk: 1, hidden: 256}``)."""
    train: dict[str, Any] = field(default_factory=dict)
    """``TrainConfig`` fields over the bench's ``train``."""
    reflow: dict[str, Any] = field(default_factory=dict)
    """``DistillConfig`` fields over the bench's ``reflow`` (e.g. ``{pairs: 16}``)."""
    episodes: int | None = None
    """Evaluation episodes of every row (None: the bench's ``episodes``)."""


def _default_cases() -> list[Case]:
    return [Case("fork"),
            Case("metaworld/push-v3", demos=10, metaworld_obs="relative", policy={"chunk": 1, "execute": "open-loop"},
                 train={"steps": 2000}, reflow={"pairs": 16}, episodes=50)]


@dataclass
class StepsConfig:
    """What one ``ilkit bench steps`` run does (``--set heads=[flow]``, ``--set steps=[1,10]``)."""

    cases: list[Case] = field(default_factory=_default_cases)
    heads: list[str] = field(default_factory=lambda: list(SAMPLING))
    """Heads trained per case, each evaluated at every ``steps``: flow and/or diffusion."""
    steps: list[int] = field(default_factory=lambda: [1, 2, 4, 10])
    """Sampler steps of the trained heads (``ilkit eval --set inference_steps=N``)."""
    reflow_steps: list[int] = field(default_factory=lambda: [1, 2, 4])
    """Steps of the reflowed flow student (empty: no distillation)."""
    policy: PolicySpec = field(default_factory=lambda: PolicySpec(chunk=16, hidden=128, depth=2, execute="receding:8"))
    """Every policy's shape and executor (``head`` is set per row)."""
    train: TrainConfig = field(default_factory=lambda: TrainConfig(steps=3000, progress=False))
    reflow: DistillConfig = field(default_factory=DistillConfig)
    """The distillation of each case's flow policy (``ilkit distill``'s settings)."""
    episodes: int = 100
    """Evaluation episodes per row (a case's ``episodes`` overrides it)."""
    num_envs: int = 16
    """Evaluation envs stepped together in this process (batched policy queries)."""
    timing_repeats: int = 30
    """Timed decisions per row for ms_per_decision (fewer past 2 s, never under 3)."""
    seed: int = 0
    """Seeds demos, training, the reflow pairs and (offset by 10,000) the evaluation episodes."""
    out: str = "runs/bench-steps"
    """Demos, runs and results.json."""

    def __post_init__(self) -> None:
        if not self.cases:
            raise IlkitError("bench steps: cases is empty: nothing to run")
        envs = [c.env for c in self.cases]
        if len(set(envs)) < len(envs):
            raise IlkitError(f"bench steps: each env once in cases, got {envs}")
        bad = [h for h in self.heads if h not in SAMPLING]
        if not self.heads or bad or len(set(self.heads)) < len(self.heads):
            raise IlkitError(f"bench steps: heads must be distinct names of {', '.join(SAMPLING)} (the heads with sampling steps), "
                             f"got {self.heads}")
        for name in ("steps", "reflow_steps"):
            values = getattr(self, name)
            if not all(isinstance(v, int) and v >= 1 for v in values) or (name == "steps" and not values):
                raise IlkitError(f"bench steps: {name} must be a{' non-empty' if name == 'steps' else ''} list of integers >= 1, "
                                 f"got {values}")
        if self.reflow_steps and "flow" not in self.heads:
            raise IlkitError("bench steps: reflow_steps distil the flow policy: add flow to heads, or set reflow_steps: []")
        if self.episodes < 1 or self.num_envs < 1 or self.timing_repeats < 1:
            raise IlkitError(f"bench steps: episodes, num_envs and timing_repeats must be >= 1, got {self.episodes}, "
                             f"{self.num_envs}, {self.timing_repeats}")
        for c in self.cases:
            env_spec(c.env)
            check_metaworld_obs(c.metaworld_obs)
            if c.demos < 1 or (c.episodes is not None and c.episodes < 1):
                raise IlkitError(f"bench steps: case {c.env!r}: demos and episodes must be >= 1, got {c.demos}, {c.episodes}")
            self.train_config(c)
            self.reflow_config(c)
            for head in self.heads:
                try:
                    check_spec(self.spec(c, head))
                except IlkitError as e:
                    raise IlkitError(f"bench steps: case {c.env!r}: {e}") from None

    def spec(self, case: Case, head: str) -> PolicySpec:
        """``head``'s policy in ``case``: the bench's ``policy`` with the case's fields on top."""
        return from_dict(PolicySpec, {**to_dict(self.policy), **case.policy, "head": head}, f"bench steps: case {case.env!r} policy")

    def train_config(self, case: Case) -> TrainConfig:
        """The training of ``case``'s policies; its seed is the bench's ``seed``."""
        return from_dict(TrainConfig, {**to_dict(self.train), **case.train, "seed": self.seed, "progress": False},
                         f"bench steps: case {case.env!r} train")

    def reflow_config(self, case: Case) -> DistillConfig:
        """The distillation of ``case``'s flow policy; its training seed is the bench's ``seed``."""
        data = {**to_dict(self.reflow), **case.reflow}
        data["train"] = {**data.get("train", {}), "seed": self.seed, "progress": False}
        return from_dict(DistillConfig, data, f"bench steps: case {case.env!r} reflow")

    def case_episodes(self, case: Case) -> int:
        return self.episodes if case.episodes is None else case.episodes


def key(*parts: Any) -> str:
    """10 hex digits naming the settings ``parts`` (JSON-ready data)."""
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:10]


def _slug(env: str) -> str:
    return env.replace("/", "-")


class _Case:
    """One case's demos, runs and rows, built lazily so a resumed run touches only what it lacks."""

    def __init__(self, cfg: StepsConfig, case: Case, log: Callable[[str], None]) -> None:
        self.cfg, self.case, self.log = cfg, case, log
        self.env_kwargs, self.obs_dims = metaworld_view(case.env, case.metaworld_obs)
        self.root = Path(cfg.out) / _slug(case.env)
        self.episodes = cfg.case_episodes(case)
        self._ds: Any = None

    def dataset(self) -> Any:
        if self._ds is None:
            tag = "".join(f"-{k}-{v}" for k, v in sorted(self.env_kwargs.items()))
            self._ds = ensure_demos(self.case.env, self.root / f"demos{tag}", self.case.demos, seed=self.cfg.seed,
                                    env_kwargs=self.env_kwargs, num_envs=1)
        return self._ds

    def recipe(self, head: str) -> dict[str, Any]:
        spec = {**to_dict(self.cfg.spec(self.case, head)), "obs_dims": self.obs_dims}
        return {"env": self.case.env, "env_kwargs": self.env_kwargs, "demos": self.case.demos, "seed": self.cfg.seed,
                "policy": spec, "train": to_dict(self.cfg.train_config(self.case))}

    def row_key(self, head: str, method: str, steps: int) -> str:
        run = self.recipe(head)
        if method == "reflow":
            run = {**run, "reflow": to_dict(self.cfg.reflow_config(self.case))}
        return key(run, method, steps, self.episodes, self.cfg.num_envs)

    def teacher(self, head: str) -> tuple[Any, Path, float]:
        """The trained policy of ``head`` (loaded when its run has finished), its run and training seconds."""
        run = self.root / f"{head}-{key(self.recipe(head))}"
        if finished_run(run):
            return load_policy(run), run, float(read_config(run).get("train_seconds") or 0.0)
        spec = self.cfg.spec(self.case, head)
        tcfg = self.cfg.train_config(self.case)
        self.log(f"[steps] {self.case.env} / {head}: training {tcfg.steps} steps on {self.case.demos} demos ...")
        shape = {**{k: v for k, v in to_dict(spec).items() if k != "head"}, "obs_dims": self.obs_dims}
        policy, res = train_on_dataset(self.dataset(), head, tcfg, run, episodes=list(range(self.case.demos)), **shape)
        return policy, run, res.seconds

    def student(self, teacher_run: Path) -> tuple[Any, float]:
        """The reflowed student of the flow run (loaded when its run has finished) and its distillation seconds."""
        rcfg = self.cfg.reflow_config(self.case)
        run = self.root / f"flow-reflow-{key(self.recipe('flow'), to_dict(rcfg))}"
        if finished_run(run):
            cfg = read_config(run)
            return load_policy(run), float(cfg.get("train_seconds") or 0.0) + float(cfg["distill"]["pair_seconds"])
        self.log(f"[steps] {self.case.env} / flow: reflow, {rcfg.pairs} pairs a window from {rcfg.teacher_steps} teacher "
                 f"steps, {rcfg.train.steps} steps ...")
        policy, res = distill(teacher_run, self.dataset(), run, rcfg, episodes=list(range(self.case.demos)))
        return policy, res.seconds + float(read_config(run)["distill"]["pair_seconds"])

    def row(self, policy: Any, head: str, method: str, steps: int, train_seconds: float) -> dict[str, Any]:
        """Evaluates ``policy`` at ``steps`` sampling steps and times one decision."""
        policy.set_inference(steps=steps)
        report, _ = evaluate_policy(policy, self.case.env, self.episodes, seed=EVAL_SEED + self.cfg.seed,
                                    num_envs=self.cfg.num_envs, env_kwargs=self.env_kwargs)
        first = torch.from_numpy(self.dataset().load_steps([0]).obs[0]).float()
        obs = first.expand(1, policy.config.n_obs, *first.shape)  # (1, n_obs, *obs_shape): the first demo observation as history
        ms = 1e3 * decision_seconds(policy, obs, self.cfg.timing_repeats, budget_s=2.0)
        return {"env": self.case.env, "head": head, "method": method, "steps": steps, "success_rate": report.success_rate,
                "collision_rate": report.collision_rate, "mean_length": report.mean_length,
                "ms_per_decision": float(f"{ms:.4g}"), "train_seconds": round(train_seconds, 1), "episodes": report.episodes,
                "key": self.row_key(head, method, steps)}


def run_steps(cfg: StepsConfig, log: Callable[[str], None] | None = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Runs every row ``OUT/results.json`` does not already hold (by key); returns the rows in case, head,
    method, steps order and a summary (wall seconds of this call, rows reused)."""
    log = log or (lambda _: None)
    start = time.perf_counter()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.json"
    old = {r.get("key"): r for r in (json.loads(path.read_text()).get("rows", []) if path.is_file() else [])}
    rows: list[dict[str, Any]] = []
    reused = 0

    def save() -> None:
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"bench": "steps", "config": to_dict(cfg), "rows": rows}, indent=2) + "\n")
        tmp.replace(path)

    for case in cfg.cases:
        c = _Case(cfg, case, log)
        plan = [(h, "sampler", s) for h in cfg.heads for s in cfg.steps] + [("flow", "reflow", s) for s in cfg.reflow_steps]
        loaded: dict[str, tuple[Any, Path, float]] = {}
        for head, method, steps in plan:
            k = c.row_key(head, method, steps)
            if k in old:
                rows.append(old[k])
                reused += 1
                continue
            if head not in loaded:
                loaded[head] = c.teacher(head)
            if method == "reflow":
                if "reflow" not in loaded:
                    student, seconds = c.student(loaded["flow"][1])
                    loaded["reflow"] = (student, loaded["flow"][1], seconds)
                policy, _, seconds = loaded["reflow"]
            else:
                policy, _, seconds = loaded[head]
            rows.append(c.row(policy, head, method, steps, seconds))
            save()
            r = rows[-1]
            log(f"[steps] {case.env} / {head} {method} {steps} steps: success {r['success_rate']:.2f}, "
                f"{r['ms_per_decision']:.2f} ms a decision")
    save()
    return rows, {"wall_seconds": time.perf_counter() - start, "reused": reused}


def render_text(rows: list[dict[str, Any]], summary: dict[str, Any], cfg: StepsConfig) -> str:
    """The table (collision_rate only where some env reports it) and the settings behind it."""
    cols = [c for c in COLUMNS if c != "collision_rate" or any(r.get(c) is not None for r in rows)]
    p, t, r = cfg.policy, cfg.train, cfg.reflow
    overrides = [f"{c.env}: " + ", ".join(f"{part} {getattr(c, part)}" for part in ("policy", "train", "reflow") if getattr(c, part))
                 for c in cfg.cases if c.policy or c.train or c.reflow]
    lines = [f"bench steps: {p.hidden}x{p.depth} backbone, chunk {p.chunk} ({p.execute}), {t.steps} training steps; reflow: "
             f"{r.pairs} pairs a window from {r.teacher_steps} teacher steps, {r.train.steps} student steps"
             + (f" (per case: {'; '.join(overrides)})" if overrides else ""),
             table(rows, cols),
             f"{summary['wall_seconds']:.0f} s in all; {summary['reused']} rows reused from {Path(cfg.out) / 'results.json'}"]
    return "\n".join(lines)
