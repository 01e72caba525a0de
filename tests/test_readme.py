"""The README's CLI table against the CLI itself: every command has a row, and every option a row
names is an option of that command (so the front door cannot drift from the code)."""

import re
from pathlib import Path

import typer.main

from ilkit.cli import app

README = Path(__file__).resolve().parents[1] / "README.md"


def cli_rows() -> list[str]:
    section = README.read_text().split("\n## CLI\n", 1)[1].split("\n## ", 1)[0]
    return [m.group(1) for line in section.splitlines() if (m := re.match(r"\| `ilkit ([^`]*)` \|", line))]


def resolve(usage: str):
    """``bench dagger [--envs ...]`` -> (the click command, its path)."""
    cmd, path, words = typer.main.get_command(app), [], usage.split()
    while words and hasattr(cmd, "commands") and words[0] in cmd.commands:
        cmd = cmd.commands[words[0]]
        path.append(words.pop(0))
    return cmd, " ".join(path)


def leaves(cmd, prefix: str = "") -> set[str]:
    if not hasattr(cmd, "commands"):
        return {prefix}
    return set().union(*(leaves(sub, f"{prefix} {name}".strip()) for name, sub in cmd.commands.items()))


def test_every_command_has_a_row():
    assert leaves(typer.main.get_command(app)) == {resolve(usage)[1] for usage in cli_rows()}


def test_every_option_in_a_row_exists():
    rows = cli_rows()
    assert len(rows) >= 10
    for usage in rows:
        cmd, path = resolve(usage)
        have = {name for p in cmd.params for name in (*p.opts, *p.secondary_opts)}
        named = set(re.findall(r"--[a-z][a-z0-9-]*", usage))
        assert named <= have, f"README row `ilkit {usage[:40]}...` names {sorted(named - have)}, not options of `ilkit {path}`"
