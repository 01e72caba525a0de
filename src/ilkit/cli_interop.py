"""``ilkit export FORMAT ...`` and ``ilkit import FORMAT ...``: datasets to and from other tools' formats.

Each format's commands live in its own block below and call ``ilkit.data.interop.<format>``; imports of
those modules happen inside the commands, so ``--help`` needs no torch or h5py import.
"""

from __future__ import annotations

from pathlib import Path

import typer

from ilkit.cli_common import JsonOut, LegacyCommand
from ilkit.cli_common import out as _out

export_app = typer.Typer(no_args_is_help=True, help="Write an ilkit dataset in another tool's format.")
import_app = typer.Typer(no_args_is_help=True, help="Read another tool's dataset into a new ilkit dataset.")


# ---- LeRobot ------------------------------------------------------------------------------------------------
@export_app.command("lerobot", cls=LegacyCommand)
def export_lerobot(
    dataset: Path = typer.Argument(..., help="ilkit dataset directory."),
    out: Path = typer.Option(..., "--out", help="LeRobot dataset folder to create (must not exist, or be empty)."),
    version: str = typer.Option("v3.0", "--version", help="LeRobot layout: v3.0 (LeRobot >= 0.4) or v2.1 (LeRobot <= 0.3)."),
    json_out: bool = JsonOut,
) -> None:
    """Write a dataset as a LeRobot dataset folder (LeRobotDataset(repo_id, root=OUT) loads it)."""
    from ilkit.data.interop.lerobot import export_lerobot as run

    rep = run(dataset, out, version=version)
    _out(rep.to_json(), json_out, f"exported {rep.episodes} episodes ({rep.frames} frames) to {rep.path} as LeRobot {rep.version}")


@import_app.command("lerobot", cls=LegacyCommand)
def import_lerobot(
    path: Path = typer.Argument(..., help="LeRobot dataset folder (v2.0, v2.1 or v3.0, with meta/info.json)."),
    out: Path = typer.Option(..., "--out", help="ilkit dataset directory to create (must not exist, or be empty)."),
    json_out: bool = JsonOut,
) -> None:
    """Read a LeRobot dataset folder into a new ilkit dataset (checked whole before anything is written)."""
    from ilkit.data.interop.lerobot import import_lerobot as run

    rep = run(path, out)
    _out(rep.to_json(), json_out, f"imported {rep.episodes} episodes ({rep.frames} frames) from LeRobot {rep.version} into {rep.path}")
