"""The Python API behind ``import ilkit``: train, evaluate, dagger (and, re-exported by ``ilkit``, the
``ilkit.collect`` package, ``Dataset`` and ``load_policy``). The commands ``ilkit train``, ``ilkit eval`` and
``ilkit dagger`` are these functions plus flag parsing and printing.

Each function takes its command's config object (``config=``; default: the command's defaults) and keyword
``settings`` on top of it, named as the config's fields. Nested parts are reached by their fields' own names
(``chunk=8`` sets ``policy.chunk``, ``batch_size=64`` sets ``train.batch_size``; a field of the top level
wins, so ``seed`` is DAgger's own seed), ``policy="mdn"`` names the head, and a whole part may be given as a
mapping or a config object (``gate={"kind": "auto"}``). An unknown name or a bad value is a one-line
``IlkitError`` naming it, as a bad ``--set`` is.
"""

from __future__ import annotations

from dataclasses import asdict, fields, is_dataclass
from pathlib import Path
from typing import Any, Callable, TypeVar

from ilkit.algos import distributed
from ilkit.algos.bc import (BCConfig, EnsembleConfig, TrainConfig, TrainResult, check_settings, check_spec, finished_run, train_ensemble,
                            train_on_dataset)
from ilkit.algos.dagger import DaggerConfig, DaggerRun
from ilkit.config import from_dict, save, set_path, to_dict
from ilkit.config import load as load_config
from ilkit.data import Dataset
from ilkit.data.jsonl import read_json_object, write_json
from ilkit.errors import IlkitError
from ilkit.eval.evaluate import EvalConfig, EvalReport, evaluate_expert, evaluate_policy
from ilkit.policies import Ensemble, Policy, PolicySpec, load_policy
from ilkit.policies.checkpoint import read_config
from ilkit.rollout.runner import EpisodeResult

T = TypeVar("T")
TRAIN_JSON = "train.json"
RESUME_JSON = "resume.json"


def configure(cls: type[T], config: T | None, settings: dict[str, Any], where: str,
              parts: dict[str, type] | None = None) -> T:
    """``config`` (default ``cls()``) with ``settings`` applied as the module docstring says, validated once."""
    data = to_dict(config if config is not None else cls())
    top = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    for key, value in settings.items():
        if is_dataclass(value) and not isinstance(value, type):
            value = to_dict(value)
        if key == "policy" and isinstance(value, str):
            key = "policy.head"
        elif key not in top:
            part = next((name for name, c in (parts or {}).items() if key in {f.name for f in fields(c)}), None)  # type: ignore[arg-type]
            key = f"{part}.{key}" if part else key  # no part: from_dict names the unknown key
        set_path(data, key, value)
    return from_dict(cls, data, where)


def train(dataset: str | Path | Dataset, out: str | Path | None = None, *, config: BCConfig | None = None,
          **settings: Any) -> tuple[Policy | Ensemble, TrainResult]:
    """Behaviour cloning on ``dataset`` (``ilkit train``): returns the trained policy (an ``Ensemble`` with
    ``members`` > 1) and its ``TrainResult``. With ``out`` (a new or empty directory) the run is saved there:
    train.json (the resolved ``BCConfig``) and resume.json (the dataset) first, a checkpoint every
    ``checkpoint_every`` steps while it trains (``resume_train(out)`` goes on from it after a kill), then
    the policy, metrics.csv and config.json (last: the run is finished), as ``ilkit train --out`` saves it.
    ``settings``: fields of ``BCConfig``'s parts, e.g. ``policy="mdn", chunk=8, steps=500, batch_size=64``.
    Under ``torchrun`` (``ilkit.algos.distributed``) every rank calls it alike; rank 0 alone checks and
    writes ``out``."""
    cfg = configure(BCConfig, config, settings, "ilkit.train",
                    {"policy": PolicySpec, "train": TrainConfig, "ensemble": EnsembleConfig})
    p = cfg.policy
    check_spec(p)
    ds = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
    check_processes(cfg, distributed.from_env().world)
    ranks, _ = distributed.setup(cfg.train.device)
    out = Path(out) if out is not None else None
    if out is not None and ranks.main:
        leftovers = {RESUME_JSON, f".{RESUME_JSON}.tmp", f"{RESUME_JSON}.tmp", f"{TRAIN_JSON}.tmp"}  # a kill before train.json
        if out.exists() and (not out.is_dir() or any(p.name not in leftovers for p in out.iterdir())):  # never mix a new run with old files
            hint = f", or continue it with --resume {out}" if (out / TRAIN_JSON).is_file() and not finished_run(out) else ""
            raise IlkitError(f"--out {out} already exists{' and is not empty' if out.is_dir() else ''}: "
                             f"choose another --out or remove it{hint}")
        if len(ds) == 0:
            raise IlkitError(f"dataset {ds.root}: no episodes to load")
        for i in range(len(ds)):  # bad data fails here, before --out holds a run that --resume would take for one
            ds.load_episode(i, images=False)
        check_settings(p.head, discrete=ds.info.action.choices is not None)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / RESUME_JSON, {"dataset": str(ds.root.resolve())})
        save(cfg, out / TRAIN_JSON)  # last: a folder with train.json is a run that --resume continues
    distributed.barrier(ranks)  # the other ranks start once rank 0 has checked and begun the run
    return _fit(ds, out, cfg, resume=False)


def resume_train(run: str | Path) -> tuple[Policy | Ensemble, TrainResult]:
    """Continues the ``ilkit train`` run in ``run`` (``ilkit train --resume RUN``) after a kill: its settings
    from train.json, its dataset from resume.json, the weights and all training state from its latest
    checkpoint (from step 0 without one); returns what ``train`` returns, the same weights as a run never
    stopped. Errors: not a run directory, a finished run, a dataset changed since the run started."""
    run = Path(run)
    for name in (TRAIN_JSON, RESUME_JSON):
        if not (run / name).is_file():
            raise IlkitError(f"--resume {run}: no {name} there (not a run of ilkit train, or one made before "
                             "ilkit train could resume)")
    if finished_run(run):
        raise IlkitError(f"--resume {run}: the run has finished (config.json is written); nothing to resume")
    cfg = load_config(BCConfig, run / TRAIN_JSON)
    check_processes(cfg, distributed.from_env().world)
    where = read_json_object(run / RESUME_JSON, f"--resume {run}: {RESUME_JSON}").get("dataset")
    if not isinstance(where, str):
        raise IlkitError(f"--resume {run}: {RESUME_JSON} has no 'dataset' path")
    return _fit(Dataset(where), run, cfg, resume=True)


def check_processes(cfg: BCConfig, world: int) -> None:
    """One-line errors for settings that ``world`` > 1 training processes cannot run: an ensemble, a batch
    that does not split evenly among them."""
    if cfg.ensemble.members > 1 and world > 1:
        raise IlkitError(f"ensemble.members {cfg.ensemble.members} trains in one process only: drop --nproc "
                         "(or train the members as separate runs)")
    distributed.check_batch(cfg.train.batch_size, world)


def _fit(ds: Dataset, out: Path | None, cfg: BCConfig, *, resume: bool) -> tuple[Policy | Ensemble, TrainResult]:
    p = cfg.policy
    shape = {k: v for k, v in asdict(p).items() if k != "head"}
    if cfg.ensemble.members > 1:
        return train_ensemble(ds, p.head, cfg.train, cfg.ensemble.members, out, combine=cfg.ensemble.combine, resume=resume, **shape)
    return train_on_dataset(ds, p.head, cfg.train, out, resume=resume, **shape)


def evaluate(policy: str | Path | Policy | Ensemble | None = None, env: str | None = None, *,
             config: EvalConfig | None = None, render_episodes: int = 0,
             **settings: Any) -> tuple[EvalReport, list[EpisodeResult]]:
    """Seeded evaluation (``ilkit eval``) of ``policy`` (a run directory or a loaded policy) or, with
    ``expert="scripted"`` and no policy, of ``env``'s expert. ``env`` defaults to a run's training env under
    the options its demos were collected with (``env_kwargs`` adds to them). Returns the report and the
    episodes (``EpisodeResult``; the first ``render_episodes`` carry their rgb frames).
    ``settings``: ``EvalConfig`` fields, e.g. ``episodes=20, seed=1000, execute="receding:4"``."""
    cfg = configure(EvalConfig, config, {**settings, **({"env": env} if env is not None else {})}, "ilkit.evaluate")
    env, kwargs, parallel = cfg.env, cfg.env_kwargs, cfg.num_envs > 1
    if cfg.expert is not None:
        if policy is not None:
            raise IlkitError("give either a RUN directory or --expert, not both")
        if env is None:
            raise IlkitError("--expert needs --env ENV")
        if cfg.execute is not None:
            raise IlkitError("--execute applies to policies; an expert acts one step at a time")
        if cfg.deterministic or cfg.inference_steps is not None or cfg.temperature is not None or cfg.inference_delay:
            raise IlkitError("deterministic, inference_steps, temperature and inference_delay apply to policies, not to --expert")
        return evaluate_expert(env, cfg.episodes, seed=cfg.seed, expert=cfg.expert, num_envs=cfg.num_envs,
                               render_episodes=render_episodes, env_kwargs=kwargs, parallel=parallel)
    if policy is None:
        raise IlkitError("give a RUN directory (from ilkit train) or --expert scripted --env ENV")
    trained_on: dict[str, Any] = {}
    where = "the policy"
    if isinstance(policy, (str, Path)):
        where, trained_on = f"run {policy}", read_config(policy).get("dataset") or {}
        policy = load_policy(policy)
    policy.set_inference(deterministic=cfg.deterministic or None, steps=cfg.inference_steps, temperature=cfg.temperature)
    if env is None:  # the training env, under the options its demos were collected with (env_kwargs adds/overrides)
        env = trained_on.get("env_id")
        kwargs = {**(trained_on.get("env_kwargs") or {}), **kwargs}
    if env is None:
        raise IlkitError(f"{where}: no training env recorded; pass --env ENV")
    return evaluate_policy(policy, env, cfg.episodes, seed=cfg.seed, execute=cfg.execute, num_envs=cfg.num_envs,
                           render_episodes=render_episodes, env_kwargs=kwargs, parallel=parallel,
                           inference_delay=cfg.inference_delay)


def dagger(env: str, out: str | Path, *, config: DaggerConfig | None = None,
           progress: Callable[[dict[str, Any]], None] | None = None, **settings: Any) -> list[dict[str, Any]]:
    """A new DAgger / HG-DAgger run (``ilkit dagger``) on ``env`` in directory ``out``: returns one row per
    round (success, labels, disagreement, ...); ``progress`` is called with each row as its round ends. The
    run (config, buffers, each round's policy) is saved in ``out``; ``DaggerRun.resume(out)`` continues it.
    ``settings``: ``DaggerConfig`` fields, e.g. ``rounds=3, demos=10, policy="mdn", gate={"kind": "auto"}``."""
    cfg = configure(DaggerConfig, config, {**settings, "env": env}, "ilkit.dagger", {"policy": PolicySpec, "train": TrainConfig})
    if (Path(out) / "dagger.json").exists():
        raise IlkitError(f"--out {out} already holds a DAgger run: use --resume {out} or another --out")
    return DaggerRun(cfg, out).run(progress=progress)
