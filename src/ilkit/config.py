"""Configs as files: nested, typed dataclasses read from YAML, TOML or JSON, plus dotted overrides.

Every command's settings are one dataclass whose parts are dataclasses too (``DaggerConfig.gate`` is a
``GateConfig``). A run is configured, lowest precedence first, by the dataclass defaults, a file
(``--config FILE``), the command's own everyday flags, and ``--set key.sub=value`` overrides. The
resolved config is saved beside the run as JSON and ``load`` reads it back to the same object::

    cfg = load(DaggerConfig, "configs/dagger/fork-hg.yaml", ["gate.tau=0.2", "rounds=8"])
    save(cfg, "runs/x/dagger.json");  assert load(DaggerConfig, "runs/x/dagger.json") == cfg

Errors are one line naming the file and the key: ``configs/x.yaml: gate.tau = 'high' is not a float``.
Values of ``--set`` are read as YAML scalars (``8`` int, ``0.2`` float, ``true``, ``null``, ``[1, 2]``).
"""

from __future__ import annotations

import dataclasses
from collections import abc
import json
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Sequence, TypeVar

from ilkit.errors import IlkitError

T = TypeVar("T")
SUFFIXES = (".yaml", ".yml", ".toml", ".json")


def read_file(path: str | Path) -> dict[str, Any]:
    """A config file as a nested dict (by suffix: YAML, TOML or JSON); a one-line error otherwise."""
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise IlkitError(f"config {path}: use a file ending in {', '.join(SUFFIXES)}")
    if not path.is_file():
        raise IlkitError(f"config {path}: no such file")
    try:
        text = path.read_text()
        if path.suffix.lower() == ".toml":
            data = tomllib.loads(text)
        elif path.suffix.lower() == ".json":
            data = json.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text)
    except UnicodeDecodeError:
        raise IlkitError(f"config {path}: not UTF-8 text") from None
    except Exception as e:  # noqa: BLE001 - yaml, toml and json each raise their own parse error
        first = (str(e).splitlines() or [""])[0]
        raise IlkitError(f"config {path}: cannot be parsed ({type(e).__name__}: {first})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise IlkitError(f"config {path}: must hold a mapping of settings, got {type(data).__name__}")
    return data


def parse_value(text: str) -> Any:
    """An override's value as a YAML scalar or list (``8``, ``0.2``, ``true``, ``null``, ``[1, 2]``, ``abc``)."""
    import yaml

    try:
        return json.loads(text)  # numbers as JSON reads them (YAML 1.1 takes 3e-4 for a string)
    except json.JSONDecodeError:
        pass
    try:
        return yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError:
        return text


def apply_overrides(data: dict[str, Any], overrides: Sequence[str], option: str = "--set") -> dict[str, Any]:
    """``["gate.tau=0.2", "rounds=8"]`` applied to a nested dict (a copy); a one-line error for a malformed one."""
    out = json.loads(json.dumps(data))  # a deep copy of plain data
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or any(not part for part in key.strip().split(".")):
            raise IlkitError(f"{option} {item!r}: expected key=value, e.g. gate.tau=0.2")
        set_path(out, key.strip(), parse_value(value))
    return out


def set_path(data: dict[str, Any], key: str, value: Any) -> None:
    """Sets ``data["a"]["b"] = value`` for key ``a.b``, making the parts that are missing (or null)."""
    *parents, last = key.split(".")
    node = data
    for part in parents:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    node[last] = value


def from_dict(cls: type[T], data: dict[str, Any], where: str = "config") -> T:
    """Builds dataclass ``cls`` from nested plain data, checking every key and type; one-line errors name
    ``where`` and the dotted key. A part typed ``X | None`` may be null, or a mapping (its defaults fill in)."""
    return _build(cls, data, where, "")


def load(cls: type[T], path: str | Path | None = None, overrides: Sequence[str] = (),
         base: dict[str, Any] | None = None) -> T:
    """Defaults, then ``base`` (e.g. the command's flags), then the file, then ``overrides``: a ``cls``."""
    data: dict[str, Any] = {}
    if base:
        data = merge(data, base)
    where = "--set"
    if path is not None:
        data = merge(data, read_file(path))
        where = str(path)
    return from_dict(cls, apply_overrides(data, overrides), where)


def merge(low: dict[str, Any], high: dict[str, Any]) -> dict[str, Any]:
    """``high`` on top of ``low``, recursing into mappings both have."""
    out = dict(low)
    for k, v in high.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def to_dict(cfg: Any) -> dict[str, Any]:
    """A config as plain JSON-ready data (tuples become lists, paths strings)."""
    return json.loads(json.dumps(dataclasses.asdict(cfg), default=str))  # paths as text


def save(cfg: Any, path: str | Path) -> Path:
    """Writes the resolved config as JSON (atomically, making its folder); ``load(type(cfg), path)`` gives it back."""
    from ilkit.data.jsonl import write_json

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, to_dict(cfg))
    return path


# ---- building ------------------------------------------------------------------------------------------
def _build(cls: type, data: Any, where: str, prefix: str) -> Any:
    if not isinstance(data, dict):
        raise IlkitError(f"{where}: {prefix.rstrip('.') or 'the config'} must be a mapping of settings, got {data!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise IlkitError(f"{where}: unknown setting {prefix}{unknown[0]} (known here: {', '.join(names)})")
    for f in dataclasses.fields(cls):  # a partial mapping for a part fills in from that part's default, not its class's
        if f.name in data and isinstance(data[f.name], dict) and f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
            if dataclasses.is_dataclass(default):
                data = {**data, f.name: merge(to_dict(default), data[f.name])}
    kwargs = {k: _value(hints[k], v, where, f"{prefix}{k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except IlkitError as e:
        raise IlkitError(f"{where}: {e}") from None
    except (TypeError, ValueError) as e:
        raise IlkitError(f"{where}: {prefix.rstrip('.') or cls.__name__} is malformed ({e})") from None


def _value(tp: Any, v: Any, where: str, key: str) -> Any:
    """``v`` checked (and converted: list -> tuple, int -> float) against annotation ``tp``."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if v is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        errors = []
        for a in options:
            try:
                return _value(a, v, where, key)
            except IlkitError as e:
                errors.append(e)
        raise errors[0]
    if dataclasses.is_dataclass(tp):
        return _build(tp, {} if v is None else v, where, f"{key}.")
    if tp is Any:
        return v
    if tp is bool:
        if isinstance(v, bool):
            return v
    elif tp is int:
        if isinstance(v, int) and not isinstance(v, bool):
            return v
    elif tp is float:
        if isinstance(v, str):  # YAML 1.1 reads 3e-4 as text
            try:
                v = float(v)
            except ValueError:
                pass
        if isinstance(v, (int, float)) and not isinstance(v, bool) and not (isinstance(v, float) and math.isnan(v)):
            return float(v)
    elif tp is str:
        if isinstance(v, str):
            return v
    elif tp is Path:
        if isinstance(v, (str, Path)):
            return Path(v)
    elif origin in (list, tuple, abc.Sequence):
        if isinstance(v, (list, tuple)):
            inner = args[0] if args else Any
            items = [_value(inner, x, where, f"{key}[{i}]") for i, x in enumerate(v)]
            return items if origin is list else tuple(items)
    elif origin is dict:
        if isinstance(v, dict):
            return dict(v)
    else:
        return v
    raise IlkitError(f"{where}: {key} = {v!r} is not {_describe(tp)}")


def _describe(tp: Any) -> str:
    names = {bool: "true or false", int: "an integer", float: "a number", str: "a string", Path: "a path"}
    if tp in names:
        return names[tp]
    origin = typing.get_origin(tp)
    if origin is dict:
        return "a mapping"
    return "a list"
