"""``ilkit bench visuomotor``: heads x observation conditions on one env, from the same demos per condition.

A condition names the env options its demonstrations are collected under (``demo_env_kwargs``, e.g.
``obs: pixels``) and those its policies are evaluated under (``eval_env_kwargs``; default the same). The
three studies of the results page are configs of this one bench:

- ``configs/bench/pusht.yaml``: PushT from state and from pixels, mse vs diffusion vs flow;
- ``configs/bench/fork-pixels.yaml``: the fork's multimodal lesson when the policy sees images;
- ``configs/bench/person-in-view.yaml``: demos with the demonstrator's hand in the image
  (``person: hand``), evaluated with no hand in view, against clean demos and a mitigation.

Per condition the scripted expert records ``demos`` episodes (seeds ``seed``..; conditions with the same
``demo_env_kwargs`` share them); per head a policy trains on them and runs ``episodes`` seeded episodes
(seeds 10,000..), the expert on the same seeds. ``results.json`` in ``out`` is rewritten after every row,
and a rerun with the same settings (the list of heads aside) keeps the rows it already holds: a killed
run continues, and a head added later trains alone.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.algos.bc import check_spec
from ilkit.collect.recorder import ensure_demos
from ilkit.config import to_dict
from ilkit.envs.registry import env_spec, make_env
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_expert, evaluate_policy
from ilkit.eval.report import table
from ilkit.policies.config import PolicySpec

EVAL_SEED = 10_000
METRICS = ("success_rate", "final_coverage", "collision_rate", "left_fraction", "right_fraction")


@dataclass
class Condition:
    """What the demonstrations and the evaluation see."""

    name: str
    """Row label."""
    demo_env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Env options the demonstrations are collected under."""
    eval_env_kwargs: dict[str, Any] | None = None
    """Env options of the evaluation (None: ``demo_env_kwargs``)."""
    policy: dict[str, Any] = field(default_factory=dict)
    """``PolicySpec`` fields that differ from the bench's ``policy`` in this condition (e.g. ``crop``)."""
    train: dict[str, Any] = field(default_factory=dict)
    """``TrainConfig`` fields that differ from the bench's ``train`` in this condition (e.g. ``batch_size``)."""

    @property
    def eval_kwargs(self) -> dict[str, Any]:
        return dict(self.demo_env_kwargs if self.eval_env_kwargs is None else self.eval_env_kwargs)


@dataclass
class VisuomotorConfig:
    """What one ``ilkit bench visuomotor`` run does."""

    env: str = "fork"
    """ENV name (needs a scripted expert)."""
    conditions: list[Condition] = field(default_factory=lambda: [Condition("state"), Condition("pixels", {"obs": "pixels"})])
    heads: list[str] = field(default_factory=lambda: ["mse", "flow"])
    """Heads trained in every condition."""
    demos: int = 100
    """Expert episodes per condition."""
    policy: PolicySpec = field(default_factory=lambda: PolicySpec(chunk=8))
    """Every head's shape and executor (``head`` is set per row)."""
    train: TrainConfig = field(default_factory=lambda: TrainConfig(steps=3000, progress=False))
    episodes: int = 50
    """Evaluation episodes per row (seeds 10,000..)."""
    num_envs: int = 10
    """Evaluation envs stepped together (one process, batched policy queries)."""
    seed: int = 0
    """First demonstration seed; the training seed is ``train.seed``."""
    out: str = "runs/bench-visuomotor"

    def __post_init__(self) -> None:
        if not self.conditions or not self.heads:
            raise IlkitError("bench visuomotor: conditions and heads must be non-empty")
        names = [c.name for c in self.conditions]
        if len(set(names)) < len(names):
            raise IlkitError(f"bench visuomotor: condition names must differ, got {names}")
        if self.demos < 1 or self.episodes < 1 or self.num_envs < 1:
            raise IlkitError(f"bench visuomotor: demos, episodes and num_envs must be >= 1, got {self.demos}, "
                             f"{self.episodes}, {self.num_envs}")
        env_spec(self.env)
        for c in self.conditions:
            self.train_config(c)
            for h in self.heads:
                try:
                    check_spec(self.spec(c, h))
                except IlkitError as e:
                    raise IlkitError(f"bench visuomotor: condition {c.name!r}: {e}") from None

    def train_config(self, condition: Condition) -> TrainConfig:
        """The training budget of ``condition``: the bench's ``train`` with the condition's fields on top."""
        from ilkit.config import from_dict

        return from_dict(TrainConfig, {**to_dict(self.train), **condition.train},
                         f"bench visuomotor: condition {condition.name!r} train")

    def spec(self, condition: Condition, head: str) -> PolicySpec:
        """The policy of ``head`` in ``condition``: the bench's ``policy`` with the condition's fields on top."""
        from ilkit.config import from_dict

        return from_dict(PolicySpec, {**to_dict(self.policy), **condition.policy, "head": head},
                         f"bench visuomotor: condition {condition.name!r} policy")


def demo_dir(out: Path, kwargs: dict[str, Any]) -> Path:
    """One demo folder per distinct set of demo env options."""
    label = ",".join(f"{k}={kwargs[k]}" for k in sorted(kwargs)) or "default"
    return out / f"demos-{label}"


def _row(condition: str, agent: str, report: Any, **more: Any) -> dict[str, Any]:
    return {"condition": condition, "policy": agent, **{m: getattr(report, m) for m in METRICS}, **more}


def run_visuomotor(cfg: VisuomotorConfig, log: Callable[[str], None] | None = print) -> list[dict[str, Any]]:
    """Runs every (condition, head) row (plus the expert once, on the seeds of every row); returns the rows."""
    log = log or (lambda _: None)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.json"
    config = to_dict(cfg)
    rows: list[dict[str, Any]] = []
    if path.is_file():  # rows of a run with the same settings (the list of heads aside) are kept
        old = json.loads(path.read_text())
        same = {**old.get("config", {}), "heads": cfg.heads} == config
        rows = [r for r in old["rows"] if r["policy"] in (*cfg.heads, "expert")] if same else []

    def save() -> None:
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"bench": "visuomotor", "config": config, "rows": rows}, indent=2) + "\n")
        tmp.replace(path)

    done = {(r["condition"], r["policy"]) for r in rows}
    if ("-", "expert") not in done:
        report, _ = evaluate_expert(cfg.env, cfg.episodes, seed=EVAL_SEED, num_envs=cfg.num_envs)
        rows.append(_row("-", "expert", report, demos=None, train_seconds=None, ms_per_step=None, params=None))
        save()
        log(f"[visuomotor] expert: success {report.success_rate:.2f}")
    for c in cfg.conditions:
        for head in cfg.heads:
            if (c.name, head) in done:
                continue
            ds = ensure_demos(cfg.env, demo_dir(out, c.demo_env_kwargs), cfg.demos, seed=cfg.seed,
                              env_kwargs=c.demo_env_kwargs)
            spec = cfg.spec(c, head)
            tcfg = cfg.train_config(c)
            log(f"[visuomotor] {c.name} / {head}: training {tcfg.steps} steps on {cfg.demos} demos ...")
            overrides = {k: v for k, v in to_dict(spec).items() if k != "head"}
            policy, res = train_on_dataset(ds, head, tcfg, out / f"run-{c.name}-{head}", **overrides)
            probe = make_env(cfg.env, **c.eval_kwargs)  # an eval option the policy cannot read fails here, in one line
            probe.close()
            report, _ = evaluate_policy(policy, cfg.env, cfg.episodes, seed=EVAL_SEED, num_envs=cfg.num_envs,
                                        env_kwargs=c.eval_kwargs)
            rows.append(_row(c.name, head, report, demos=len(ds), train_seconds=round(res.seconds, 1),
                             ms_per_step=report.ms_per_step, params=policy.num_params()))
            save()
            log(f"[visuomotor] {c.name} / {head}: success {report.success_rate:.2f} ({res.seconds:.0f} s training)")
    return rows


def render_text(rows: list[dict[str, Any]], cfg: VisuomotorConfig) -> str:
    """The table (columns without a value in any row left out) and the shared budget."""
    p, t = cfg.policy, cfg.train
    cols = ["condition", "policy", "demos"] + [m for m in METRICS if any(r.get(m) is not None for r in rows)]
    cols += ["train_seconds", "ms_per_step", "params"]
    head = (f"visuomotor on {cfg.env}: {cfg.demos} demos per condition, {t.steps} steps x batch {t.batch_size}, "
            f"backbone {p.hidden}x{p.depth}, chunk {p.chunk} ({p.execute}), n_obs {p.n_obs}, {cfg.episodes} eval episodes per row")
    conds = [f"  {c.name}: demos {c.demo_env_kwargs or '{}'}, eval {c.eval_kwargs or '{}'}"
             + (f", policy {c.policy}" if c.policy else "") + (f", train {c.train}" if c.train else "") for c in cfg.conditions]
    return "\n".join([head, table(rows, cols), "conditions:", *conds])
