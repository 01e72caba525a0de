"""Overlay the success-vs-labels curves of several `ilkit bench dagger` / `bench pool` outputs on one plot.

Each curve is LABEL=FILE:METHOD[:SAMPLER] (sampler uniform by default; method bc gives BC's demo grid).
The first file's expert sets the 95% level; --half-bc FILE draws half of the labels BC needs in FILE
(its first 95% point). Prints each curve's first point at the level. Usage, from the repo root:

    .venv/bin/python scripts/plot_curves.py OUT.png "novelty gate=docs/runs/A.json:hg-dagger" \
        "BC=docs/runs/B.json:bc" [--half-bc docs/runs/B.json] [--title TEXT]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ilkit.bench.pool import load_bench
from ilkit.bench.verdicts import FRACTION, at_line
from ilkit.errors import IlkitError


def curve(spec: str) -> tuple[str, list[dict[str, Any]]]:
    """(label, rows sorted by labels) for LABEL=FILE:METHOD[:SAMPLER]; exits with a one-line error on bad input."""
    label, sep, rest = spec.partition("=")
    parts = rest.split(":", 2)  # a sampler may hold a colon (balanced:0.5)
    if not sep or not label or len(parts) not in (2, 3):
        sys.exit(f"plot_curves: curve {spec!r} is not LABEL=FILE:METHOD[:SAMPLER]")
    path, method = Path(parts[0]), parts[1]
    sampler = parts[2] if len(parts) == 3 else "uniform"
    try:
        out = load_bench(path)
    except IlkitError as e:
        sys.exit(f"plot_curves: cannot read {path}: {e}")
    rows = sorted((r for r in out["rows"] if r.get("method") == method and (method == "bc" or r.get("sampler") == sampler)),
                  key=lambda r: r["expert_labels"])
    if not rows:
        sys.exit(f"plot_curves: {path} has no rows with method {method!r}" + ("" if method == "bc" else f" and sampler {sampler!r}"))
    return label, rows


def first_at_level(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The curve's first point at FRACTION of the expert's success, by the bench's own test (None: never)."""
    return next((r for r in rows if at_line(r, True, 0.0)), None)


def main(argv: list[str] | None = None) -> list[tuple[str, int | None]]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("curves", nargs="+")
    ap.add_argument("--half-bc", type=str, default=None, help="a file whose BC rows set the half-need line")
    ap.add_argument("--title", default=None)
    args = ap.parse_args(argv)
    curves = [curve(c) for c in args.curves]

    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    from ilkit.eval.plots import save_figure  # selects the Agg backend

    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    firsts = []
    for i, (label, rows) in enumerate(curves):
        first = first_at_level(rows)
        firsts.append((label, None if first is None else first["expert_labels"]))
        print(f"{label}: never at {FRACTION:.0%} of the expert" if first is None else
              f"{label}: first at {FRACTION:.0%} of the expert at {first['expert_labels']} labels ({first['success_rate']:.3f})")
        ax.plot([r["expert_labels"] for r in rows], [r["success_rate"] for r in rows], ".-", color=f"C{i}", ms=4, lw=1.2, label=label)
    ax.axhline(FRACTION * curves[0][1][0]["expert_success_rate"], color="0.4", ls="--", lw=0.8, label=f"{FRACTION:.0%} of expert")
    if args.half_bc is not None:
        _, bc = curve(f"BC={args.half_bc}:bc")
        need = first_at_level(bc)
        if need is None:
            sys.exit(f"plot_curves: BC in {args.half_bc} never reaches {FRACTION:.0%} of the expert, so it has no half-need line")
        ax.axvline(need["expert_labels"] / 2, color="0.4", ls=":", lw=0.8, label=f"half of BC's labels ({need['expert_labels'] / 2:g})")
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
    ax.set_xlabel("expert labels")
    ax.set_ylabel("success rate")
    if args.title:
        ax.set_title(args.title, fontsize=10)
    ax.legend(fontsize=7, loc="lower right")
    save_figure(fig, args.out)
    return firsts


if __name__ == "__main__":
    main()
