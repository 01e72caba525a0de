"""The DAgger target on ``ilkit bench dagger`` outputs: 95% of the expert's success with at most half the
labels BC needs.

    python benchmarks/dagger_target.py OUT.json [OUT2.json ...] [--seeds S,S] [--plot FIG.png] [--json]

Reads one or more ``ilkit bench dagger --json`` outputs (the last line of each file), pools their seed
sets (``pool.py``: disjoint seeds, or the same seeds with other parts of the grid), and prints the
pooled table, one PASS / FAIL / UNDECIDED line per (env, method, sampler) with each seed's own verdict
(``verdicts.py``), and the figure: the bench's curves with the 95% line and half of BC's labels.
An UNDECIDED line says what would decide it: more ``bc_demos`` (``ilkit bench dagger --resume
--workdir DIR --set bc_demos=[...]`` on each bench's workdir) or more ``dagger.rounds``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # pool.py and verdicts.py beside this script

from pool import pool  # noqa: E402
from verdicts import FRACTION  # noqa: E402

from ilkit.bench.dagger import save_plot  # noqa: E402
from ilkit.errors import IlkitError  # noqa: E402
from ilkit.eval.report import json_line, table  # noqa: E402

COLUMNS = ["env", "method", "sampler", "expert_labels", "success_rate", "mean_return", "expert_success_rate", "expert_mean_return"]


def target_lines(targets: list[dict[str, Any]]):
    """A panel decorator for ``save_plot``: the 95% level and half of BC's labels (a band where BC's grid
    only brackets its need)."""
    def decorate(ax: Any, env: str, rows: list[dict[str, Any]]) -> None:
        use_success = rows[0]["expert_success_rate"] > 0
        lo = min(r["mean_return"] for r in rows)
        level = FRACTION * rows[0]["expert_success_rate"] if use_success else lo + FRACTION * (rows[0]["expert_mean_return"] - lo)
        ax.axhline(level, color="0.4", ls="--", lw=0.8, label=f"{FRACTION:.0%} of expert")
        bracket = next(((t["bc_labels_lower"], t["bc_labels"]) for t in targets if t["env"] == env), None)
        if bracket is None:
            return
        lower, upper = bracket
        if upper is not None and lower < upper:  # BC's grid brackets its need: shade what it cannot tell
            ax.axvspan(max(lower, 1) / 2, upper / 2, color="0.85", lw=0, label="half of BC's labels (bracket)")
        else:
            ax.axvline((upper or lower) / 2, color="0.4", ls=":", lw=0.8,
                       label="half of BC's labels" if upper is not None else "half of BC's largest budget")
    return decorate


def main(argv: list[str] | None = None) -> int:
    """The command line above; one-line errors, exit 2."""
    ap = argparse.ArgumentParser(prog="dagger_target.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", type=Path, metavar="OUT.json", help="ilkit bench dagger --json outputs")
    ap.add_argument("--seeds", help="comma-separated seeds: pool only these of the files' seeds")
    ap.add_argument("--plot", type=Path, default=Path("runs/bench/dagger_target.png"), help="the figure (default %(default)s)")
    ap.add_argument("--json", action="store_true", help="print one JSON object last (itself poolable)")
    args = ap.parse_args(argv)
    try:
        if args.plot.suffix.lower() not in (".png", ".pdf", ".svg", ".jpg", ".jpeg"):
            raise IlkitError(f"--plot {args.plot}: use a file ending in .png, .pdf, .svg, .jpg or .jpeg")
        try:
            seeds = None if args.seeds is None else [int(s) for s in args.seeds.split(",") if s.strip()]
        except ValueError:
            raise IlkitError(f"--seeds {args.seeds!r}: expected comma-separated int values") from None
        res = pool(args.files, seeds)
        save_plot(res["rows"], args.plot, target_lines(res["targets"]))
    except IlkitError as e:
        print(f"dagger_target.py: error: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json_line({**res, "plot": str(args.plot)}))
    else:
        print(table(res["rows"], COLUMNS))
        print(f"seeds {', '.join(map(str, res['seeds']))}")
        print("\n".join(v["line"] for v in res["targets"]))
        print(f"plot {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
