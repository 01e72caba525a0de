"""``ilkit export FORMAT ...`` and ``ilkit import FORMAT ...``: datasets to and from other tools' formats.

Each format's commands live in its own block below and call ``ilkit.data.interop.<format>``; imports of
those modules happen inside the commands, so ``--help`` needs no torch or h5py import.
"""

from __future__ import annotations

import typer

export_app = typer.Typer(no_args_is_help=True, help="Write an ilkit dataset in another tool's format.")
import_app = typer.Typer(no_args_is_help=True, help="Read another tool's dataset into a new ilkit dataset.")
