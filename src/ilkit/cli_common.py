"""Pieces every ``ilkit`` command module shares: list parsing, output, the --env-kwargs option."""

from __future__ import annotations

from typing import Any

import typer

from ilkit.errors import IlkitError

EnvKwargs = typer.Option(None, "--env-kwargs", help="Env options as key=value (repeatable), e.g. perturb=0.5.")


def parse_list(text: str, kind: type, option: str) -> tuple[Any, ...]:
    """'1,4,8' -> (1, 4, 8); a one-line error naming the option otherwise."""
    try:
        return tuple(kind(v.strip()) for v in text.split(",") if v.strip())
    except ValueError:
        raise IlkitError(f"{option} {text!r}: expected comma-separated {kind.__name__} values") from None


def out(obj: dict, as_json: bool, text: str) -> None:
    from ilkit.eval.report import json_line

    if text and not as_json:
        typer.echo(text)
    if as_json:
        typer.echo(json_line(obj))
