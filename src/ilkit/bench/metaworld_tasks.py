"""The 50 Meta-World v3 tasks as ENV names, grouped by difficulty as in Seo et al. 2022.

The grouping (easy 28 / medium 11 / hard 6 / very hard 5) is the one of "Masked World Models for Visual
Control" (Seo et al. 2022, appendix), which 3D Diffusion Policy (Ze et al. 2024) reports by. It was taken
from LeRobot's copy of that table (``lerobot/envs/metaworld_config.json``, ``DIFFICULTY_TO_TASKS``), which
agrees with it task for task as we remember the paper; the paper's own appendix was not opened while
writing this file, so a task whose group differs there would be a transcription error here. The names
are those metaworld 3.1.1 registers (``metaworld.env_dict.ALL_V3_ENVIRONMENTS``: the same 50, checked by
``tests/bench/test_suite.py`` where metaworld is installed).

``select(tasks, groups)`` turns ``--tasks`` / ``--group`` into a list of ENV names: ``all`` stands for the
50 tasks, and any other name passes through unchanged (it is checked later, against the env registry).
"""

from __future__ import annotations

from ilkit.errors import IlkitError

PREFIX = "metaworld/"
ALL = "all"
"""The ``--tasks`` value that stands for every task of ``GROUPS``."""

GROUPS: dict[str, tuple[str, ...]] = {
    "easy": (
        "button-press-v3", "button-press-topdown-v3", "button-press-topdown-wall-v3", "button-press-wall-v3",
        "coffee-button-v3", "dial-turn-v3", "door-close-v3", "door-lock-v3", "door-open-v3", "door-unlock-v3",
        "drawer-close-v3", "drawer-open-v3", "faucet-close-v3", "faucet-open-v3", "handle-press-v3",
        "handle-press-side-v3", "handle-pull-v3", "handle-pull-side-v3", "lever-pull-v3", "plate-slide-v3",
        "plate-slide-back-v3", "plate-slide-back-side-v3", "plate-slide-side-v3", "reach-v3", "reach-wall-v3",
        "window-close-v3", "window-open-v3", "peg-unplug-side-v3",
    ),
    "medium": (
        "basketball-v3", "bin-picking-v3", "box-close-v3", "coffee-pull-v3", "coffee-push-v3", "hammer-v3",
        "peg-insert-side-v3", "push-wall-v3", "soccer-v3", "sweep-v3", "sweep-into-v3",
    ),
    "hard": ("assembly-v3", "hand-insert-v3", "pick-out-of-hole-v3", "pick-place-v3", "push-v3", "push-back-v3"),
    "very-hard": ("shelf-place-v3", "disassemble-v3", "stick-pull-v3", "stick-push-v3", "pick-place-wall-v3"),
}
"""Group -> Meta-World task names (without the ``metaworld/`` prefix), in the paper's order."""

TASKS: tuple[str, ...] = tuple(PREFIX + t for ts in GROUPS.values() for t in ts)
"""The 50 ENV names (``metaworld/<task>``), easy first."""

_GROUP_OF = {PREFIX + t: g for g, ts in GROUPS.items() for t in ts}


def group_of(env: str) -> str | None:
    """The difficulty group of ENV name ``env`` (``metaworld/push-v3`` -> ``hard``); None for other envs."""
    return _GROUP_OF.get(env)


def check_group(name: str) -> str:
    """``name`` if it is a group; a one-line error listing the groups otherwise."""
    if name not in GROUPS:
        raise IlkitError(f"--group {name!r}: unknown Meta-World group; use one of {', '.join(GROUPS)}")
    return name


def select(tasks: list[str], groups: list[str] | None = None) -> list[str]:
    """ENV names of ``tasks`` (``all`` expanded to the 50) then of ``groups``, in that order, each name once."""
    names: list[str] = []
    for t in tasks:
        names.extend(TASKS if t == ALL else [t])
    for g in groups or []:
        names.extend(PREFIX + t for t in GROUPS[check_group(g)])
    return list(dict.fromkeys(names))
