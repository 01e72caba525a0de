"""JSON files that survive a kill: append-only ``.jsonl`` logs (DAgger's rounds.jsonl, the bench's
bc_rows.jsonl) and settings files written whole (dagger.json, bench.json).

A kill while appending can tear only the last line, so a reader keeps the lines up to the first one
that does not parse, and a writer drops such a tail before it appends. A settings file is written
beside its place and renamed over it, so it is the old file or the new one, never half of one."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ilkit.errors import IlkitError


def read_json_object(path: Path, where: str) -> dict[str, Any]:
    """The JSON object in ``path``; a one-line error starting with ``where`` if it is not UTF-8, not JSON or not an object."""
    try:
        obj = json.loads(path.read_text())
    except UnicodeDecodeError:
        raise IlkitError(f"{where} is not UTF-8 text") from None
    except json.JSONDecodeError as e:
        raise IlkitError(f"{where} is not valid JSON ({e.msg} at line {e.lineno})") from None
    if not isinstance(obj, dict):
        raise IlkitError(f"{where} must hold a JSON object, got {type(obj).__name__}")
    return obj


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """The objects of ``path``'s lines up to the first that does not parse (none if the file is missing)."""
    rows: list[dict[str, Any]] = []
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                break
    return rows


def append_jsonl(path: Path, row: dict[str, Any], keep: list[dict[str, Any]]) -> None:
    """Rewrites ``path`` as the rows ``keep`` if it holds anything else (a torn tail), then appends ``row`` (fsynced)."""
    good = "".join(json.dumps(r) + "\n" for r in keep)
    if path.is_file() and path.read_text() != good:
        path.write_text(good)
    with open(path, "a") as f:
        f.write(json.dumps(row) + "\n")
        f.flush()
        os.fsync(f.fileno())


def write_json(path: Path, obj: Any) -> None:
    """Writes ``obj`` as indented JSON to ``path`` through a temporary file renamed over it."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)
