"""``ilkit bench pool``: the rows and verdicts of ``ilkit bench dagger`` benches run at disjoint seeds, pooled.

A ``--repeats`` bench judges the mean curves of its seeds. Its seed sets need not run in one go: run
``--seed 0 --repeats 3`` today and ``--seed 3000000 --repeats 3`` tomorrow, on one machine or two,
keep each ``--json`` output, and pool them. The result is that of ``--seed 0 --repeats 6`` run at once:
the same mean rows (each seed's figures are kept in a row's ``runs``, and they are averaged in seed
order, as a repeats bench does) and the same verdicts, per seed too. A pooled output is a bench output
itself, so it can be pooled again.

The benches must be alike: the same settings (``config``) apart from the seeds, the same grid (BC's
demo counts, the rounds, methods and samplers, row for row) and no seed twice. Nothing is trained: BC
points a verdict would need are added with ``ilkit bench dagger --resume --bc-demos ...`` on each
bench's workdir, and the outputs pooled again.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ilkit.bench.dagger import ADDED_SETTINGS, RESUMABLE, SEED_SET
from ilkit.bench.verdicts import EXPERT, PER_POINT, mean_rows, verdicts, with_seed_verdicts
from ilkit.errors import IlkitError

SHARED = ("env", "method", "sampler", "round", "demos")
"""What names a row's place in the grid: pooled benches must have the same places in the same order."""
SEED_FIGURES = PER_POINT + EXPERT
"""A seed's own figures in a row (a mean row keeps them per seed in ``runs``)."""


def load_bench(path: Path) -> dict[str, Any]:
    """One ``ilkit bench dagger --json`` output (its last line); one-line errors naming the file and field."""
    if not path.is_file():
        raise IlkitError(f"bench pool: {path}: no such file")
    lines = [x for x in path.read_text(errors="replace").splitlines() if x.strip()]
    try:
        obj = json.loads(lines[-1]) if lines else None
    except json.JSONDecodeError as e:
        raise IlkitError(f"bench pool: {path}: its last line is not JSON ({e})") from None
    if not isinstance(obj, dict) or obj.get("bench") != "dagger":
        raise IlkitError(f"bench pool: {path}: not the --json output of ilkit bench dagger (no \"bench\": \"dagger\")")
    for key, kind in (("rows", list), ("seeds", list), ("config", dict)):
        if not isinstance(obj.get(key), kind):
            raise IlkitError(f"bench pool: {path}: field {key!r} is missing or not a {kind.__name__} (an output from "
                             "before ilkit bench pool: rerun its command with --resume on its workdir to rewrite it)")
    if not obj["rows"] or not all(isinstance(s, int) for s in obj["seeds"]):
        raise IlkitError(f"bench pool: {path}: no rows, or field 'seeds' is not a list of integers")
    need = ("env", "method", "sampler", "expert_labels", "success_rate", "mean_return")
    for i, row in enumerate(obj["rows"]):
        if not isinstance(row, dict) or any(k not in row for k in need):
            raise IlkitError(f"bench pool: {path}: row {i} is not a bench row (it needs {', '.join(need)})")
    return obj


def seed_runs(bench: dict[str, Any], path: Path) -> dict[int, list[dict[str, Any]]]:
    """Each seed's own rows in ``bench``: a row's shared fields with that seed's figures."""
    seeds = bench["seeds"]
    runs: dict[int, list[dict[str, Any]]] = {s: [] for s in seeds}
    for i, row in enumerate(bench["rows"]):
        each = row.get("runs", [{"seed": seeds[0], **{k: row[k] for k in SEED_FIGURES if k in row}}])
        if [r.get("seed") for r in each] != seeds:
            raise IlkitError(f"bench pool: {path}: row {i} has figures for seeds {[r.get('seed') for r in each]}, "
                             f"its field 'seeds' says {seeds}")
        shared = {k: v for k, v in row.items() if k not in SEED_FIGURES and k != "runs"}
        for r in each:
            if "expert_success_rate" not in r:
                raise IlkitError(f"bench pool: {path}: row {i} keeps no expert figures per seed (an output from "
                                 "before ilkit bench pool: rerun its command with --resume on its workdir to rewrite it)")
            runs[r["seed"]].append({**shared, **{k: v for k, v in r.items() if k != "seed"}})
    return runs


def check_alike(first: dict[str, Any], other: dict[str, Any], a: Path, b: Path) -> None:
    """One-line errors unless ``other`` ran with ``first``'s settings (seeds aside) on ``first``'s grid."""
    skip = SEED_SET + RESUMABLE  # the grid check below covers the resumable ones
    for k in sorted(set(first["config"]) | set(other["config"])):
        x, y = (c["config"].get(k, ADDED_SETTINGS.get(k)) for c in (first, other))
        if k not in skip and x != y:
            raise IlkitError(f"bench pool: {a} and {b} differ in --{k.replace('_', '-')}: {x!r} and {y!r}")
    places = [[tuple(r.get(k) for k in SHARED) for r in x["rows"]] for x in (first, other)]
    for i, (p, q) in enumerate(zip(*places)):
        if p != q:
            raise IlkitError(f"bench pool: {a} row {i} is {describe(p)}, {b}'s is {describe(q)} (pool benches with the "
                             "same --bc-demos, --rounds, --methods and --samplers; --resume on a workdir adds what it lacks)")
    if len(places[0]) != len(places[1]):
        raise IlkitError(f"bench pool: {a} has {len(places[0])} rows, {b} {len(places[1])} (pool benches with the same "
                         "--bc-demos, --rounds, --methods and --samplers; --resume on a workdir adds what it lacks)")


def describe(place: tuple) -> str:
    env, method, sampler, rnd, demos = place
    return f"{env} bc at {demos} demos" if method == "bc" else f"{env} {method} {sampler} round {rnd}"


def pool(paths: list[Path], seeds: list[int] | None = None) -> dict[str, Any]:
    """The pooled bench: ``{"bench": "dagger", "config", "seeds", "rows", "targets", "pooled", "machines"}``, as
    one ``--repeats`` bench over all the files' seeds would print it (``config``'s seed and repeats are None:
    ``seeds`` lists them; ``machines``: each file's ``machine``, None for an output from before it was kept).
    With ``seeds``, only those of the files' seeds are pooled: e.g. one seed set of a nine-seed output, read
    from the output alone while its workdir is busy or gone."""
    if not paths:
        raise IlkitError("bench pool: give one or more --json outputs of ilkit bench dagger")
    benches = [load_bench(p) for p in paths]
    runs: dict[int, list[dict[str, Any]]] = {}
    owner: dict[int, Path] = {}
    for path, bench in zip(paths, benches):
        check_alike(benches[0], bench, paths[0], path)
        for s, rows in seed_runs(bench, path).items():
            if s in runs:
                raise IlkitError(f"bench pool: seed {s} is in both {owner[s]} and {path} (pool disjoint seed sets)")
            runs[s], owner[s] = rows, path
    if seeds is not None:
        missing = [s for s in seeds if s not in runs]
        if missing or not seeds:
            raise IlkitError(f"bench pool --seeds: {', '.join(map(str, missing)) or 'none given'}: the files hold seeds "
                             f"{', '.join(map(str, sorted(runs)))}")
        runs = {s: runs[s] for s in seeds}
    seeds = sorted(runs)
    ordered = [runs[s] for s in seeds]
    rows = ordered[0] if len(seeds) == 1 else mean_rows(ordered, seeds)
    targets = with_seed_verdicts(verdicts(rows), [verdicts(r) for r in ordered])
    config = {**benches[0]["config"], "seed": None, "repeats": None}
    return {"bench": "dagger", "config": config, "seeds": seeds, "rows": rows, "targets": targets,
            "pooled": [str(p) for p in paths], "machines": [m for b in benches for m in b.get("machines", [b.get("machine")])]}
