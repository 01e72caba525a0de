"""``ilkit export FORMAT ...`` and ``ilkit import FORMAT ...``: datasets to and from other tools' formats.

Each format's commands live in its own block below and call ``ilkit.data.interop.<format>``; imports of
those modules happen inside the commands, so ``--help`` needs no torch or h5py import.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ilkit.cli_common import JsonOut, LegacyCommand
from ilkit.cli_common import out as _out
from ilkit.errors import IlkitError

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


# ---- robomimic and Minari -------------------------------------------------------------------------------
def _report_text(verb: str, rep: object) -> str:
    lines = [f"{verb} {rep.episodes} episodes ({rep.steps} steps): {rep.path}"]  # type: ignore[attr-defined]
    return "\n".join(lines + [f"note: {n}" for n in rep.notes])  # type: ignore[attr-defined]


def _masks(items: Optional[list[str]]) -> dict[str, list[int]]:
    from ilkit.cli_common import parse_list

    out: dict[str, list[int]] = {}
    for item in items or []:
        key, sep, indices = item.partition("=")
        if not sep or not key:
            raise IlkitError(f"--mask {item!r}: expected KEY=EPISODES, e.g. valid=0,5,9")
        out[key] = list(parse_list(indices, int, f"--mask {key}"))
    return out


@export_app.command("robomimic", cls=LegacyCommand)
def export_robomimic(
    dataset: Path = typer.Argument(..., help="ilkit dataset directory."),
    out: Path = typer.Option(..., "--out", help="The robomimic HDF5 file to write (must not exist)."),
    mask: Optional[list[str]] = typer.Option(None, "--mask", help="A filter key: KEY=EPISODES writes mask/KEY listing "
                                             "those episodes' demos (repeatable), e.g. --mask valid=0,5,9."),
    compress: bool = typer.Option(False, "--compress", help="gzip obs and next_obs (lossless; smaller, slower)."),
    json_out: bool = JsonOut,
) -> None:
    """Write a dataset as one robomimic HDF5 file (data/demo_i/{obs, next_obs, actions, rewards, dones})."""
    from ilkit.data.interop.robomimic import export_robomimic as run

    rep = run(dataset, out, masks=_masks(mask), compress=compress)
    _out(rep.to_json(), json_out, _report_text("exported", rep))


@import_app.command("robomimic", cls=LegacyCommand)
def import_robomimic(
    file: Path = typer.Argument(..., help="robomimic HDF5 file."),
    out: Path = typer.Option(..., "--out", help="The ilkit dataset directory to create (must not exist, or be empty)."),
    env: Optional[str] = typer.Option(None, "--env", help="ilkit env id to record (default: env_args' env_name)."),
    filter_key: Optional[str] = typer.Option(None, "--filter-key", help="Import only the demos mask/KEY lists, e.g. train."),
    obs_keys: Optional[str] = typer.Option(None, "--obs-keys", help="Low-dimensional obs keys to concatenate into "
                                           "observation.state, in order (default: all, sorted)."),
    json_out: bool = JsonOut,
) -> None:
    """Read a robomimic HDF5 file into a new dataset (checked in full before anything is written)."""
    from ilkit.cli_common import parse_list
    from ilkit.data.interop.robomimic import import_robomimic as run

    keys = list(parse_list(obs_keys, str, "--obs-keys")) if obs_keys is not None else None
    rep = run(file, out, env=env, filter_key=filter_key, obs_keys=keys)
    _out(rep.to_json(), json_out, _report_text("imported", rep))


@export_app.command("minari", cls=LegacyCommand)
def export_minari(
    dataset: Path = typer.Argument(..., help="ilkit dataset directory."),
    out: str = typer.Option(..., "--out", help="Minari dataset id (namespace/name-vN, under MINARI_DATASETS_PATH) or a "
                            "path starting with / or ./ whose last part is name-vN."),
    json_out: bool = JsonOut,
) -> None:
    """Write a dataset as a Minari dataset (what minari.load_dataset reads), images stored raw."""
    from ilkit.data.interop.minari import export_minari as run

    rep = run(dataset, out)
    _out(rep.to_json(), json_out, _report_text("exported", rep))


@import_app.command("minari", cls=LegacyCommand)
def import_minari(
    source: str = typer.Argument(..., help="Minari dataset id (under MINARI_DATASETS_PATH) or its directory."),
    out: Path = typer.Option(..., "--out", help="The ilkit dataset directory to create (must not exist, or be empty)."),
    env: Optional[str] = typer.Option(None, "--env", help="ilkit env id to record (default: the env spec's id)."),
    json_out: bool = JsonOut,
) -> None:
    """Read a local Minari dataset into a new dataset (checked in full before anything is written)."""
    from ilkit.data.interop.minari import import_minari as run

    rep = run(source, out, env=env)
    _out(rep.to_json(), json_out, _report_text("imported", rep))
