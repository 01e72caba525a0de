"""Pieces every ``ilkit`` command module shares: the config options, list parsing, output, old flags.

Every command reads one config dataclass. Its value is, lowest precedence first: the dataclass defaults,
``--config FILE``, the command's everyday flags (those given), then ``--set key.sub=value`` items.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Callable, Optional, Sequence, TypeVar

import typer
from typer.core import TyperCommand

from ilkit.errors import IlkitError

T = TypeVar("T")

EnvKwargs = typer.Option(None, "--env-kwargs", help="Env options as key=value (repeatable), e.g. perturb=0.5.")
ConfigFile = typer.Option(None, "--config", help="Settings file (YAML, TOML or JSON); flags and --set go on top.")
SetItems = typer.Option(None, "--set", help="One setting, key.sub=value (repeatable), e.g. --set gate.tau=0.2.")
JsonOut = typer.Option(False, "--json", help="Print one JSON object last.")

PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def resolve_data(config: Optional[Path], sets: Optional[list[str]], flags: dict[str, Any],
                 base: Optional[dict[str, Any]] = None) -> dict[str, Any]:
    """The settings as plain data: ``base`` < ``config`` file < ``flags`` (dotted key -> value; None = not
    given) < ``sets``."""
    from ilkit.config import apply_overrides, merge, read_file, set_path

    data = merge(base or {}, read_file(config) if config is not None else {})
    for key, value in flags.items():
        if value is not None:
            set_path(data, key, value)
    return apply_overrides(data, sets or [])


def resolve(cls: type[T], config: Optional[Path], sets: Optional[list[str]], flags: dict[str, Any],
            base: Optional[dict[str, Any]] = None) -> T:
    """The command's config ``cls`` from ``resolve_data``; one-line errors name the file (or "settings") and the key."""
    from ilkit.config import from_dict

    return from_dict(cls, resolve_data(config, sets, flags, base), str(config) if config is not None else "settings")


def parse_list(text: str, kind: type, option: str) -> tuple[Any, ...]:
    """'1,4,8' -> (1, 4, 8); a one-line error naming the option otherwise (an empty list too)."""
    try:
        values = tuple(kind(v.strip()) for v in text.split(",") if v.strip())
    except ValueError:
        raise IlkitError(f"{option} {text!r}: expected comma-separated {kind.__name__} values") from None
    if not values:
        raise IlkitError(f"{option} {text!r}: expected at least one value")
    return values


def check_plot_path(path: Path | None, option: str = "--plot") -> None:
    """A plot path whose suffix matplotlib can write, checked before any work."""
    if path is not None and path.suffix.lower() not in PLOT_SUFFIXES:
        raise IlkitError(f"{option} {path}: use a file ending in {', '.join(PLOT_SUFFIXES)}")


def out(obj: dict, as_json: bool, text: str) -> None:
    """Prints ``text`` for a person, or with ``as_json`` only ``obj`` as one JSON line."""
    from ilkit.eval.report import json_line

    if text and not as_json:
        typer.echo(text)
    if as_json:
        typer.echo(json_line(obj))


# ---- old flags -----------------------------------------------------------------------------------------
# An old flag maps to a dotted key (its value becomes ``--set key=value``), to ``key.*`` (its ``k=v`` value
# becomes ``--set key.k=v``), to ``key!`` (a switch: ``--set key=true``), or to a function of its value
# that returns the ``--set`` items.
Legacy = dict[str, "str | Callable[[str], list[str]]"]


def _query(value: str) -> list[str]:
    from ilkit.algos.dagger.config import QueryConfig

    q = QueryConfig.parse(value)
    return ["query=null"] if q is None else [f"query.kind={q.kind}", f"query.threshold={q.threshold}"]


def _head_kwargs(value: str) -> list[str]:
    head, sep, kv = value.partition(":")
    if not sep or not head or "=" not in kv:
        raise IlkitError(f"--head-kwargs {value!r}: expected HEAD:key=value, e.g. ar:bins=64")
    return [f"head_kwargs.{head}.{kv}"]


def _samplers(value: str) -> list[str]:
    from ilkit.data.samplers import split_specs

    return ["samplers=[" + ", ".join(f"'{spec}'" for spec in split_specs(value)) + "]"]


_GATE = {"--tau": "gate.tau", "--recover-steps": "gate.recover_steps", "--gate-window": "gate.window",
         "--gate-deviation": "gate.deviation", "--gate-novelty": "gate.novelty", "--risk": "gate.risk",
         "--label-pre-steps": "gate.label_pre_steps"}
def _obs_dims(value: str) -> list[str]:
    from ilkit.policies.config import parse_obs_dims

    return [f"policy.obs_dims={parse_obs_dims(value)}"]


_SHAPE = {"--hidden": "policy.hidden", "--depth": "policy.depth", "--chunk": "policy.chunk", "--obs-dims": _obs_dims}

LEGACY: dict[str, Legacy] = {
    "collect": {"--expert": "expert", "--keep": "keep", "--action-noise": "action_noise"},
    "train": {"--batch-size": "train.batch_size", "--lr": "train.lr", "--ema": "train.ema", "--obs-noise": "train.obs_noise",
              "--n-obs": "policy.n_obs", "--head-kwargs": "policy.head_kwargs.*", "--ensemble": "ensemble.members",
              "--ensemble-combine": "ensemble.combine", **{k: v for k, v in _SHAPE.items() if k != "--chunk"}},
    "eval": {"--deterministic": "deterministic!", "--inference-steps": "inference_steps", "--temperature": "temperature",
             "--video-episodes": "video_episodes"},
    "dagger": {"--expert": "expert", "--data": "data", "--init": "init_run", "--episodes-per-round": "per_round",
               "--beta": "beta", "--query": _query, "--retrain": "retrain", "--finetune-steps": "finetune_steps",
               "--sampler": "sampler", "--execute": "policy.execute", "--pre-steps": "gate.pre_steps",
               "--rollout-steps": "rollout_steps", "--steps": "train.steps", "--train-seeds": "train_seeds",
               "--batch-size": "train.batch_size", "--eval-episodes": "eval_episodes", **_GATE, **_SHAPE},
    "bench suite": {"--discrete-policy": "discrete_policy", "--steps": "train.steps", "--batch-size": "train.batch_size",
                    "--lr": "train.lr", "--obs-noise": "train.obs_noise", "--n-obs": "policy.n_obs", "--chunk": "policy.chunk",
                    "--hidden": "policy.hidden", "--depth": "policy.depth", "--execute": "execute", "--ensemble": "ensemble",
                    "--metaworld-obs": "metaworld_obs", "--episodes": "episodes", "--num-envs": "num_envs"},
    "bench chunking": {f"--{k.replace('_', '-')}": k for k in ("hidden", "depth", "num_envs", "perturb", "chunks", "executors", "demos", "steps")},
    "bench multimodal": {"--chunk": "chunk", "--demos": "demos", "--steps": "steps", "--head-kwargs": _head_kwargs},
    "bench compounding": {"--noise": "noise", "--seeds": "seeds", "--steps": "steps", "--horizons": "horizons"},
    "bench dagger": {**{f"--{k.replace('_', '-')}": k for k in ("bc_demos", "init_demos", "methods", "metaworld_obs")},
        **{f"--{k.replace('_', '-')}": f"dagger.{k}" for k in (
            "rounds", "per_round", "eval_episodes", "rollout_steps", "beta", "retrain", "finetune_steps", "train_seeds")},
        "--policy": "dagger.policy.head", "--steps": "dagger.train.steps", "--samplers": _samplers,
        "--query": lambda v: [f"dagger.{s}" for s in _query(v)],
        **{k: f"dagger.{v}" for k, v in {**_GATE, **_SHAPE, "--execute": "policy.execute"}.items() if isinstance(v, str)}},
}
"""Per command path, the flags older ilkit took that now live in its config (one release of grace)."""

LIST_KEYS = ("perturb", "chunks", "executors", "horizons", "bc_demos", "methods")
"""Settings that old flags gave as comma-separated text and configs hold as lists."""


def _gated(args: list[str]) -> bool:
    """Whether ``ilkit dagger`` ARGS ask for a gate (``--gate auto|human``)."""
    for i, arg in enumerate(args):
        if arg.startswith("--gate="):
            return arg.split("=", 1)[1] != "none"
        if arg == "--gate" and i + 1 < len(args):
            return args[i + 1] != "none"
    return False


def translate_legacy(argv: Sequence[str], command: str, known: set[str]) -> list[str]:
    """``argv`` with the old flags of ``command`` (a path such as ``bench suite``) rewritten as ``--set``
    items, each with a one-line deprecation warning; flags the command still has (``known``) stay."""
    table = LEGACY.get(command, {})
    out: list[str] = []
    args = list(argv)
    i = 0
    log = logging.getLogger("ilkit")
    gated = command == "dagger" and _gated(args)
    while i < len(args):
        arg = args[i]
        name, eq, inline = arg.partition("=")
        target = table.get(name) if name.startswith("--") and name not in known else None
        if target is None:
            out.append(arg)
            i += 1
            continue
        if isinstance(target, str) and target.startswith("gate.") and not gated:  # plain DAgger had these for its logs only
            log.warning("%s is deprecated, and without --gate auto it sets nothing (plain DAgger has no gate): dropped", name)
            i += 1 if eq else 2
            continue
        if isinstance(target, str) and target.endswith("!"):
            key = target[:-1]
            items, i = [key if "=" in key else f"{key}=true"], i + 1
        else:
            if eq:
                value, i = inline, i + 1
            elif i + 1 < len(args):
                value, i = args[i + 1], i + 2
            else:
                raise IlkitError(f"option {name} requires an argument")
            if callable(target):
                items = target(value)
            elif target.endswith(".*"):
                key, sep, v = value.partition("=")
                if not sep:
                    raise IlkitError(f"{name} {value!r}: expected key=value")
                items = [f"{target[:-2]}.{key}={v}"]
            elif target.rsplit(".", 1)[-1] in LIST_KEYS:
                items = [f"{target}=[{value}]"]
            else:
                items = [f"{target}={value}"]
        log.warning("%s is deprecated: use %s (the old flag goes in the next release)", name,
                    " ".join(f"--set {s}" for s in items))
        for s in items:
            out += ["--set", s]
    return out


ARGS_KEY = "ilkit.args"
"""``ctx.meta`` key of a command's arguments (old flags already rewritten), as ``LegacyCommand`` parsed them."""


class LegacyCommand(TyperCommand):
    """A command that accepts its old flags (``LEGACY``) for one release, rewritten as ``--set`` items."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        path = ctx.command_path.split(" ", 1)[1] if " " in ctx.command_path else ctx.command_path
        known = {name for p in self.params for name in (*p.opts, *p.secondary_opts)}
        args = translate_legacy(args, path, known)
        ctx.meta[ARGS_KEY] = list(args)  # what ``ilkit train --nproc`` hands to its ranks
        return super().parse_args(ctx, args)
