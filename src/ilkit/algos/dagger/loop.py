"""DAgger and human-gated DAgger: roll out, ask the expert, aggregate, retrain, evaluate; resumable.

A run directory holds everything a round needs, written crash-safely::

    RUNDIR/dagger.json       the run's config (``--resume`` reads it)
    RUNDIR/demos/            initial demonstrations (source expert), unless --data names a dataset
    RUNDIR/corrections/      the correction buffer: expert labels at learner-visited states
                             (source policy, DAgger) or expert-driven segments (source intervention)
    RUNDIR/rollouts/         every executed rollout (source policy) with per-step flags; a rollout's
                             line here is the commit point of its corrections (it lists them)
                             (both written by ``ilkit.algos.dagger.buffers``)
    RUNDIR/round_NNN/        the policy trained in round N (RUNDIR itself holds the latest)
    RUNDIR/rounds.jsonl      one line per finished round (the commit point of a round); rounds.csv
    RUNDIR/success_vs_labels.png
    RUNDIR/takeovers.png     a human-gated fork run: where each take-over started, per round
    RUNDIR/.lock             held by the process writing the run (``ilkit.data.lock``)

Round 0 trains on the demonstrations. Round i >= 1 rolls out the previous round's policy mixed with
the expert (beta_i) or gated by a supervisor, adds the labels (DAgger: at every visited state, or with
``query`` only at the states its rule picks: ``ilkit.algos.dagger.queries``), retrains and evaluates. A kill loses at
most the rollout being written: on resume, committed rollouts of the unfinished round are kept and
skipped, and corrections that no committed rollout lists are ignored, so no episode counts twice.

With a human gate (``gate.kind human``) a person watches each rollout in a window and takes over with
``device`` (``ilkit.collect.human``): one env, rendered, paced to ``fps``; the take-overs are the
corrections (source ``intervention``, interface the device). Evaluation never asks the person: the
env's scripted expert gives the disagreement figure where the env has one, else there is none. The
stop key ends the run at once: the rollout in progress is not committed, ``stopped`` says so, and
``--resume`` continues with it.
"""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from ilkit.algos.bc import check_spec, fit_policy
from ilkit.algos.dagger.buffers import buffers, concat_steps, record_rollout
from ilkit.algos.dagger.config import TRAIN_SEED_STRIDE, DaggerConfig, beta_schedule, from_legacy  # noqa: F401 (re-exported)
from ilkit.algos.dagger.queries import Asker, EnsembleAsker, NoveltyAsker, NoveltyCover
from ilkit.algos.dagger.gates import Gate, action_deviations, expert_risk, make_gate, regret_deviation
from ilkit.algos.dagger.report import plot_rounds, plot_takeovers
from ilkit.collect.human import HumanExpert, HumanSupervisor, OperatorStopped, Screen
from ilkit.collect.recorder import dataset_info_for, ensure_demos
from ilkit.data.dataset import Dataset, StepArrays
from ilkit.config import from_dict, save
from ilkit.data.jsonl import append_jsonl, read_json_object, read_jsonl
from ilkit.data.lock import holding
from ilkit.data.schema import ACTION, OBS
from ilkit.data.samplers import make_sampler
from ilkit.data.support import Support, shift_report
from ilkit.envs.registry import env_spec, make_env, make_expert
from ilkit.errors import IlkitError
from ilkit.algos.dagger.agents import GatedAgent, MixtureAgent
from ilkit.rollout.runner import EpisodeResult, ExpertAgent, PolicyAgent, run_episodes
from ilkit.policies.checkpoint import load_policy, save_policy
from ilkit.policies.ensemble import Ensemble
from ilkit.policies.config import PolicyConfig
from ilkit.policies.policy import Policy

SHIFT_KEYS = ("out_of_support_fraction", "first_exit_step_median", "distance_q50", "distance_q90", "distance_q99")
"""What each round's evaluation reports on covariate shift (``ilkit.data.support.shift_report``): the
share of visited steps outside the round's training data, the median first exit of failed episodes, and
quantiles of the distance to the nearest training state."""


# ---- the run -------------------------------------------------------------------------------------------
class DaggerRun:
    """One run directory: config, buffers, round log; ``run()`` continues after the last finished round."""

    def __init__(self, config: DaggerConfig, root: str | Path, *, on_rollout: Callable[[dict], None] | None = None,
                 window: Screen | None = None) -> None:
        """``window``: a human gate's screen (a test's fake); None opens a pygame window at the first rollout.
        Bad settings (a device the env refuses, a missing expert or demos) fail here, in one line."""
        self.cfg, self.root = config, Path(root)
        self.on_rollout = on_rollout  # test hook: called after each committed rollout
        gate = config.gate
        self.human = gate is not None and gate.kind == "human"
        self.stopped: str | None = None
        """Set when the person stopped the run: why, and what was not committed."""
        probe = make_env(config.env, **config.env_kwargs)
        self.discrete = isinstance(probe.action_space, gym.spaces.Discrete)
        # the scripted expert labels (DAgger, auto gate) or, next to a person, collects the demos and scores evaluations
        self.has_expert = not (self.human and config.expert == "scripted" and env_spec(config.env).expert is None)
        expert = make_expert(config.env, probe, config.expert) if self.has_expert else None  # fail early: unknown expert
        self.interface = config.device if self.human else getattr(expert, "interface", "scripted")
        auto = gate is not None and gate.kind == "auto"
        self.risk = expert_risk(expert) if auto and gate.risk == "env" else None
        self.deviation = regret_deviation(expert, self.discrete) if auto and gate.deviation == "regret" else None
        self.cover: NoveltyCover | None = None  # with gate_novelty: the round's known states, shared by its gates
        self.supervisor: HumanSupervisor | None = None
        if self.human:
            assert gate is not None
            if window is None and config.device == "gamepad" and gate.ui == "window":  # web: the gamepad is the browser's
                from ilkit.collect.devices import require_gamepad

                require_gamepad()
            self.supervisor = HumanSupervisor(config.env, probe, config.device, fps=config.fps, mode=gate.mode, window=window,
                                              ui=gate.ui, host=gate.host, port=gate.port)
        if gate is not None:  # a bad gate setting fails here, before any work, in one line
            self.new_gate()
        self.info = dataset_info_for(config.env, probe, config.env_kwargs)
        probe.close()
        self._check_inputs()

    def _check_inputs(self) -> None:
        """One-line errors, before anything is written, for settings that would otherwise fail mid-run."""
        cfg = self.cfg
        p = cfg.policy
        if not self.has_expert and cfg.data is None and cfg.init_run is None:
            raise IlkitError(f"--gate human on {cfg.env}: it has no scripted expert to collect demos with; "
                             f"record some (ilkit record {cfg.env} --out DIR) and pass --data DIR")
        check_spec(p, discrete=self.discrete)
        PolicyConfig.for_data(p, self.info.obs.shape, self.info.action.size, self.info.action.choices)  # obs_dims vs the env
        if cfg.data is not None:  # the demos must be of this env, with its observations and actions
            ds = Dataset(cfg.data)
            if ds.info.env_id != cfg.env or ds.info.features[OBS] != self.info.obs or ds.info.features[ACTION] != self.info.action:
                raise IlkitError(f"--data {cfg.data}: a dataset of env {ds.info.env_id!r} (observation {ds.info.obs.shape}, action "
                                 f"{ds.info.action.to_json()}), not of {cfg.env!r} (observation {self.info.obs.shape}, action "
                                 f"{self.info.action.to_json()})")
        if cfg.init_run is not None:
            from ilkit.policies.checkpoint import read_config

            if cfg.query is not None and cfg.query.kind == "disagreement":
                raise IlkitError("query disagreement: round 1 asks round 0's trained policies, and --init gives one untrained-here policy")

            if "ensemble" in read_config(cfg.init_run):
                raise IlkitError(f"--init {cfg.init_run}: an ensemble; DAgger starts from a single policy (one member directory)")
            from ilkit.policies import load_policy

            pc = load_policy(cfg.init_run).config  # a damaged checkpoint fails now, before anything is written
            have = (tuple(pc.obs_shape), pc.action_dim, pc.action_choices)
            if have != (self.info.obs.shape, self.info.action.size, self.info.action.choices):
                raise IlkitError(f"--init {cfg.init_run}: policy expects observations of shape {have[0]} and action_dim {have[1]}"
                                 f"{' (discrete)' if have[2] else ''}, but env {cfg.env!r} gives {self.info.obs.shape} and "
                                 f"{self.info.action.size}{' (discrete)' if self.info.action.choices else ''}: use a policy "
                                 f"trained on {cfg.env!r}")

    @classmethod
    def resume(cls, root: str | Path, rounds: int | None = None, **kw: Any) -> "DaggerRun":
        """Reopens RUNDIR with its saved config (``rounds`` may extend it)."""
        path = Path(root) / "dagger.json"
        if not path.is_file():
            raise IlkitError(f"--resume {root}: no dagger.json there (not a DAgger run directory)")
        cfg = from_dict(DaggerConfig, from_legacy(read_json_object(path, f"--resume {root}: dagger.json")),
                        f"--resume {root}: dagger.json")
        if rounds is not None:
            cfg = replace(cfg, rounds=rounds)
        return cls(cfg, root, **kw)

    # ---- bookkeeping ----
    def finished_rounds(self) -> list[dict[str, Any]]:
        """Rows of rounds.jsonl; a truncated last line (a kill while appending) is ignored."""
        rows = read_jsonl(self.root / "rounds.jsonl")
        return [r for i, r in enumerate(rows) if r.get("round") == i]

    def _commit_round(self, row: dict[str, Any]) -> None:
        append_jsonl(self.root / "rounds.jsonl", row, self.finished_rounds())
        rows = self.finished_rounds()
        keys = list(rows[0])
        with open(self.root / "rounds.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        plot_rounds(rows, self.root / "success_vs_labels.png")

    # ---- pieces ----
    def demos(self) -> Dataset:
        if self.cfg.data is not None:
            return Dataset(self.cfg.data)
        if self.cfg.init_run is not None:
            from ilkit.policies.checkpoint import read_config

            path = read_config(self.cfg.init_run).get("dataset", {}).get("path")
            if path is None:
                raise IlkitError(f"--init {self.cfg.init_run}: no training dataset recorded; pass --data DIR")
            return Dataset(path)
        cfg = self.cfg  # a kill during collection: only what is missing is collected, on new seeds
        return ensure_demos(cfg.env, self.root / "demos", cfg.demos, seed=cfg.seed, env_kwargs=cfg.env_kwargs,
                            expert=cfg.expert, num_envs=cfg.num_envs)

    def committed(self, roll: Dataset, upto_round: int) -> list[dict[str, Any]]:
        """Tags of committed rollouts with round <= ``upto_round`` (the last one per (round, seed))."""
        seen: dict[tuple[int, int], dict[str, Any]] = {}
        for m in roll.episodes:
            if m.tags.get("round", 1 << 30) <= upto_round:
                seen[(m.tags["round"], m.tags["rollout_seed"])] = m.tags
        return list(seen.values())

    def training_steps(self, demos: Dataset, corr: Dataset, roll: Dataset, upto_round: int) -> StepArrays:
        parts = [demos.load_steps()]
        idx = sorted(i for t in self.committed(roll, upto_round) for i in t["corrections"])
        if idx:
            parts.append(corr.load_steps(idx))
        return concat_steps(parts)

    def fit(self, steps: StepArrays, prev: Policy | None, round_index: int, member: int = 0) -> Policy:
        """Trains round ``round_index``'s policy ``member`` (0: the one that drives rollouts; see ``train_seeds``)."""
        cfg = self.cfg
        finetune = prev is not None and cfg.retrain == "finetune"
        n_steps = cfg.finetune_steps if finetune and cfg.finetune_steps is not None else cfg.train.steps
        seed = cfg.seed + round_index + TRAIN_SEED_STRIDE * member
        init = None
        if finetune:  # member 0 owns ``prev``; the others start from a fresh copy of it
            init = prev if member == 0 else load_policy(self.root / f"round_{round_index - 1:03d}")
        sources = np.array([m.source for m in steps.metas])[steps.episode]
        out = self.root / f"round_{round_index:03d}"
        if member:
            out = out / f"train_seed_{member}"
        extra = {"dataset": {"path": str(self.root), "env_id": cfg.env, "env_kwargs": cfg.env_kwargs, "episodes": len(steps.metas),
                             "steps": int(len(steps.action))},
                 "dagger": {"round": round_index, "sampler": cfg.sampler, "train_seed": seed}}
        policy, _ = fit_policy(steps, self.info, cfg.policy, replace(cfg.train, steps=n_steps, seed=seed, progress=False), out,
                               init=init, sampler=make_sampler(cfg.sampler, sources), extra=extra)
        if member == 0:
            save_policy(policy, self.root, extra=extra)
        return policy

    def rollout_plan(self, r: int) -> tuple[float | None, list[int]]:
        """Round ``r``'s (r >= 1) beta (None: gated, the learner drives and the gate decides) and rollout env seeds."""
        cfg = self.cfg
        beta = None if cfg.gate is not None else beta_schedule(cfg.beta)(r)
        return beta, [cfg.seed + 100_000 + r * 10_000 + j for j in range(cfg.per_round)]

    def new_gate(self) -> Gate:
        """A fresh gate of this run's settings (one per rollout env; a human gate reads the run's supervisor)."""
        cfg = self.cfg
        gate = cfg.gate
        assert gate is not None
        return make_gate(gate.kind, tau=gate.tau, risk=self.risk, recover_steps=gate.recover_steps, discrete=self.discrete,
                         window=gate.window, deviation=self.deviation, novelty=self.cover, supervisor=self.supervisor)

    def asker(self, round_index: int, known: StepArrays) -> Asker | None:
        """Round ``round_index + 1``'s query rule (None: label every visited state), built on round
        ``round_index``'s policies; ``known`` is what they were trained on (``novelty``'s starting cover)."""
        if self.cfg.query is None:
            return None
        kind, value = self.cfg.query.kind, self.cfg.query.threshold
        base = self.root / f"round_{round_index:03d}"
        if kind == "novelty":
            driver = load_policy(base)
            assert isinstance(driver, Policy)
            return NoveltyAsker(driver, known.obs, value)
        members = [load_policy(base if j == 0 else base / f"train_seed_{j}") for j in range(self.cfg.train_seeds)]
        ens = Ensemble([m for m in members if isinstance(m, Policy)])
        ens.set_inference(deterministic=True)
        return EnsembleAsker(ens, value)

    def _agents(self, policy: Policy, beta: float | None) -> Callable[[list[gym.Env]], Any]:
        cfg = self.cfg

        def make_agent(envs: list[gym.Env]) -> Any:
            learner = PolicyAgent(policy, len(envs), execute=cfg.policy.execute, seed=cfg.seed)
            if beta is None and self.supervisor is not None:  # the person watches the one rollout env
                self.supervisor.attach(envs[0])
                return GatedAgent(learner, ExpertAgent([HumanExpert(self.supervisor)], envs[0].action_space), self.new_gate)
            if not self.has_expert:
                return learner
            expert = ExpertAgent([make_expert(cfg.env, e, cfg.expert) for e in envs], envs[0].action_space)
            if beta is None:
                return GatedAgent(learner, expert, self.new_gate)
            return MixtureAgent(learner, expert, beta)
        return make_agent

    def _rollout_env(self) -> gym.Env:
        """An env for learner rollouts: the evaluation env, truncated after ``rollout_steps`` when set."""
        env = make_env(self.cfg.env, render_mode="rgb_array" if self.human else None, **self.cfg.env_kwargs)
        return env if self.cfg.rollout_steps is None else gym.wrappers.TimeLimit(env, self.cfg.rollout_steps)

    def evaluate(self, policy: Policy, support: Support | None = None) -> dict[str, float | None]:
        """The learner alone on the eval seeds, with the scripted expert watching (labels only, never acting);
        never the person. Without a scripted expert (a human run on an env without one) the disagreement is None.
        ``support``: the round's training data, against which the ``SHIFT_KEYS`` are measured (None without it)."""
        cfg = self.cfg
        res = run_episodes(lambda: make_env(cfg.env, **cfg.env_kwargs), self._agents(policy, 0.0),
                           list(range(cfg.eval_seed, cfg.eval_seed + cfg.eval_episodes)), num_envs=cfg.num_envs)
        shift: dict[str, float | None] = dict.fromkeys(SHIFT_KEYS)
        if support is not None:
            rep, _ = shift_report(support, res)
            shift = {"out_of_support_fraction": rep.out_of_support_fraction, "first_exit_step_median": rep.first_exit_step_median,
                     **{f"distance_{q}": v for q, v in rep.distance_quantiles.items()}}
        disagreement = None
        if self.has_expert:
            dev = np.concatenate([action_deviations(r.extras["learner_action"], r.extras["expert_action"], self.discrete) for r in res])
            disagreement = float(np.mean(dev > cfg.tau))
        return {"success_rate": float(np.mean([r.success for r in res])), "mean_return": float(np.mean([r.total_return for r in res])),
                "disagreement": disagreement, **shift}

    # ---- the loop ----
    def run(self, progress: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
        """Runs (or continues) rounds 0..cfg.rounds; returns the round rows. The run directory's writer lock
        is held throughout: a second process on it stops at once with a one-line error."""
        with holding(self.root, "DAgger run"):
            try:
                return self._run(progress)
            finally:
                if self.supervisor is not None:
                    self.supervisor.close()

    def _run(self, progress: Callable[[dict[str, Any]], None] | None) -> list[dict[str, Any]]:
        cfg = self.cfg
        self.root.mkdir(parents=True, exist_ok=True)
        saved = self.root / "dagger.json"
        if not saved.is_file():
            save(cfg, saved)
        demos = self.demos()
        corr, roll = buffers(self.root, self.info)
        rows = self.finished_rounds()
        gate = cfg.gate
        novelty = None if gate is None else gate.novelty
        pre_steps, label_pre_steps = (0, 0) if gate is None else (gate.pre_steps, gate.label_pre_steps)
        for r in range(len(rows), cfg.rounds + 1):
            prev = load_policy(self.root / f"round_{r - 1:03d}") if r > 0 else None
            round_stats: list[dict[str, Any]] = []
            beta = None
            data: StepArrays | None = None  # what this round's policies train on (None: a given round-0 policy)
            if r == 0 and cfg.init_run is not None:
                policy = load_policy(cfg.init_run)
                if not isinstance(policy, Policy):
                    raise IlkitError(f"--init {cfg.init_run}: an ensemble; DAgger starts from a single policy (one member directory)")
                save_policy(policy, self.root / "round_000")
            elif r == 0:
                data = self.training_steps(demos, corr, roll, 0)
                policy = self.fit(data, None, 0)
            else:
                beta, seeds = self.rollout_plan(r)
                done = {t["rollout_seed"]: t for t in self.committed(roll, r) if t["round"] == r}
                round_stats = [done[s] for s in seeds if s in done]
                todo = [s for s in seeds if s not in done]

                known = self.training_steps(demos, corr, roll, r) if todo and (cfg.query is not None or novelty is not None) else None
                asker = self.asker(r - 1, known) if known is not None else None
                if known is not None and novelty is not None:  # what round r - 1's driver knows, then this round's labels
                    self.cover = NoveltyCover(prev, known.obs, novelty, "gate.novelty")

                def on_episode(res: EpisodeResult) -> None:
                    st = record_rollout(res, corr, roll, round_index=r, gated=beta is None, pre_steps=pre_steps,
                                        label_pre_steps=label_pre_steps, interface=self.interface, tau=cfg.tau, discrete=self.discrete,
                                        label_mask=None if asker is None else asker(res.obs))
                    round_stats.append(st)
                    if self.on_rollout is not None:
                        self.on_rollout(st)

                if todo and self.supervisor is not None:
                    self.supervisor.begin_round(r, len(seeds), len(seeds) - len(todo))
                try:
                    if todo:
                        run_episodes(self._rollout_env, self._agents(prev, beta), todo,
                                     num_envs=cfg.num_envs, on_episode=on_episode)
                except OperatorStopped as e:  # the rollout in progress never reached on_episode: nothing of it is written
                    sup = self.supervisor
                    assert sup is not None
                    if sup.env is not None:
                        sup.env.close()
                    self.stopped = (f"{e.reason} in round {r}, rollout {sup.rollout} of {sup.rollouts} at step {sup.step} "
                                    f"(not saved; {len(round_stats)} of the round's rollouts are)")
                    return rows
                if todo and self.supervisor is not None:
                    self.supervisor.note(f"round {r}: {self.supervisor.takeovers_round} take-overs; training...")
                data = self.training_steps(demos, corr, roll, r)
                policy = self.fit(data, prev, r)
            trained_on = data if data is not None else self.training_steps(demos, corr, roll, r)  # the round's support
            support = Support.fit(trained_on.obs, trained_on.episode) if len(trained_on.metas) > 1 else None
            ev = self.evaluate(policy, support)
            if cfg.train_seeds > 1 and data is not None:
                ev = mean_evaluations([ev] + [self.evaluate(self.fit(data, prev, r, member=j), support)
                                              for j in range(1, cfg.train_seeds)])
            corrections = sum(t["labels"] for t in self.committed(roll, r))
            steps_r = sum(t["steps"] for t in round_stats)
            # a person's device reads at learner-driven steps are no labels: no rollout disagreement for them
            row = {"round": r, "beta": beta, "gate": "none" if cfg.gate is None else cfg.gate.kind, "sampler": cfg.sampler,
                   "demo_labels": demos.num_steps, "correction_labels": corrections, "expert_labels": demos.num_steps + corrections,
                   **ev, "rollout_steps": steps_r,
                   "rollout_disagreement": (sum(t["disagree_steps"] for t in round_stats) / steps_r) if steps_r and not self.human else None,
                   "expert_steps": sum(t["expert_steps"] for t in round_stats),
                   "interventions": sum(len(t["intervention_segments"]) for t in round_stats) if cfg.gate is not None else None,
                   "takeover_steps": [[s for s, _ in t["intervention_segments"]] for t in round_stats] if cfg.gate is not None else None}
            self._commit_round(row)
            if self.human and cfg.env.startswith("fork"):
                from ilkit.envs.fork import LENGTH, ROAD_HALF_WIDTH

                plot_takeovers(takeover_points(roll), self.root / "takeovers.png", (-ROAD_HALF_WIDTH, ROAD_HALF_WIDTH, 0.0, LENGTH))
            rows.append(row)
            if progress is not None:
                progress(row)
        return rows


def mean_evaluations(evs: list[dict[str, Any]]) -> dict[str, Any]:
    """The mean of several policies' ``evaluate`` figures (None where one is unmeasured), with each one's
    success rate and return kept."""
    out: dict[str, Any] = {k: None if any(e[k] is None for e in evs) else float(np.mean([e[k] for e in evs])) for k in evs[0]}
    return {**out, "success_rates": [e["success_rate"] for e in evs], "mean_returns": [e["mean_return"] for e in evs]}


def takeover_points(roll: Dataset) -> dict[int, np.ndarray]:
    """Per round, the (N, 2) (obs[0], obs[1]) where each take-over of its committed rollouts started."""
    last: dict[tuple[int, int], int] = {}  # (round, seed) -> the committed line (the last one, as ``committed`` reads)
    for m in roll.episodes:
        last[(m.tags["round"], m.tags["rollout_seed"])] = m.index
    points: dict[int, list[np.ndarray]] = {}
    for (r, _), i in sorted(last.items()):
        starts = [s for s, _ in roll.episodes[i].tags["intervention_segments"]]
        if starts:
            points.setdefault(r, []).append(np.asarray(roll.load_episode(i).obs)[starts, :2])
    return {r: np.concatenate(p) for r, p in points.items()}
