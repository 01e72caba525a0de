"""Pieces every ``ilkit`` command module shares: list parsing, output, the --env-kwargs option."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from ilkit.errors import IlkitError

EnvKwargs = typer.Option(None, "--env-kwargs", help="Env options as key=value (repeatable), e.g. perturb=0.5.")


PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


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


def typed(ctx: typer.Context, name: str) -> bool:
    """True when option ``name`` (the parameter's name) was given on the command line, not defaulted."""
    source = ctx.get_parameter_source(name)
    return source is not None and source.name == "COMMANDLINE"


def out(obj: dict, as_json: bool, text: str) -> None:
    from ilkit.eval.report import json_line

    if text and not as_json:
        typer.echo(text)
    if as_json:
        typer.echo(json_line(obj))
