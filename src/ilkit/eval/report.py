"""Plain-text tables and the ``--json`` convention (the last line printed is one JSON object)."""

from __future__ import annotations

import json
import math
from typing import Any, Sequence


def fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return f"{v:.3f}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def table(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> str:
    """Aligned text table of the given columns."""
    cells = [[c for c in columns]] + [[fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(columns))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def json_line(obj: dict[str, Any]) -> str:
    """One compact JSON object on one line (NaN becomes null)."""
    def clean(o: Any) -> Any:
        if isinstance(o, float) and (math.isnan(o) or math.isinf(o)):
            return None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return o

    return json.dumps(clean(obj), separators=(",", ":"), default=str)


def failed_line(seeds: Sequence[int], episodes: int, limit: int = 20) -> str:
    """The text under an eval table naming the lost episodes' seeds (the first ``limit``); empty when none was lost."""
    if not seeds:
        return ""
    shown = ", ".join(str(s) for s in seeds[:limit]) + (", ..." if len(seeds) > limit else "")
    return f"\nfailed seeds ({len(seeds)} of {episodes}): {shown}"
