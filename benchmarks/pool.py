"""Pooling ``ilkit bench dagger --json`` outputs run at disjoint seeds into the rows and verdicts of one bench.

A ``--repeats`` bench's rows are the mean curves of its seeds. Its seed sets need not run in one go: run
``--seed 0 --repeats 3`` today and ``--seed 3000000 --repeats 3`` tomorrow, on one machine or two,
keep each ``--json`` output, and pool them. The result is that of ``--seed 0 --repeats 6`` run at once:
the same mean rows (each seed's figures are kept in a row's ``runs``, and they are averaged in seed
order, as a repeats bench does) and the same verdicts, per seed too. A pooled output is a bench output
itself, so it can be pooled again.

Benches may also share seeds when they ran different parts of the grid there: ``samplers=[uniform]``
at nine seeds today, ``samplers=[balanced:0.5] bc_demos=[2]`` at the same seeds tomorrow, one bench per
seed. A seed's rows are then the union of its files' rows (BC does not depend on the sampler), and a
point two files both hold must have the same figures in both: the same settings and seed train and
evaluate the same way, so a difference means they are not the same runs.

The benches must be alike: the same settings (``config``, compared key by dotted key) apart from the
seeds and the grid, the same grid (BC's demo counts, the rounds, methods and samplers) at every seed
once merged, and no file that adds nothing at a seed another file holds. A setting only one method's
rows depend on (``READ_BY``: plain DAgger's ``dagger.beta`` and ``dagger.query``, HG-DAgger's
``dagger.gate``) is compared only among the files that ran that method, so an HG-DAgger bench with its
own gate pools with a plain DAgger bench's BC grid. Nothing is trained: BC points a verdict would need
are added with ``ilkit bench dagger --resume --set bc_demos=[...]`` on each bench's workdir, and the
outputs pooled again.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ilkit.bench.dagger import RESUMABLE, SEED_SET, BenchConfig, flat_items, from_flat
from ilkit.config import from_dict, to_dict
from ilkit.errors import IlkitError
from verdicts import EXPERT, PER_POINT, mean_rows, verdicts, with_seed_verdicts

SHARED = ("env", "method", "sampler", "round", "demos")
"""What names a row's place in the grid: pooled benches must have the same places in the same order."""
SEED_FIGURES = PER_POINT + EXPERT
"""A seed's own figures in a row (a mean row keeps them per seed in ``runs``)."""
READ_BY = {"dagger.beta": "dagger", "dagger.query": "dagger", "dagger.gate": "hg-dagger"}
"""Settings (a dotted key and the keys under it) only one interactive method's rows depend on, with that
method (BC's rows read none of them; plain DAgger reads ``dagger.gate.tau`` only for a logged rate)."""


def load_bench(path: Path) -> dict[str, Any]:
    """One ``ilkit bench dagger --json`` output (its last line); one-line errors naming the file and field."""
    if not path.is_file():
        raise IlkitError(f"pool: {path}: no such file")
    lines = [x for x in path.read_text(errors="replace").splitlines() if x.strip()]
    try:
        obj = json.loads(lines[-1]) if lines else None
    except json.JSONDecodeError as e:
        raise IlkitError(f"pool: {path}: its last line is not JSON ({e})") from None
    if not isinstance(obj, dict) or obj.get("bench") != "dagger":
        raise IlkitError(f"pool: {path}: not the --json output of ilkit bench dagger (no \"bench\": \"dagger\")")
    for key, kind in (("rows", list), ("seeds", list), ("config", dict)):
        if not isinstance(obj.get(key), kind):
            raise IlkitError(f"pool: {path}: field {key!r} is missing or not a {kind.__name__} (an output from "
                             "before pooling: rerun its command with --resume on its workdir to rewrite it)")
    if not obj["rows"] or not all(isinstance(s, int) for s in obj["seeds"]):
        raise IlkitError(f"pool: {path}: no rows, or field 'seeds' is not a list of integers")
    need = ("env", "method", "sampler", "expert_labels", "success_rate", "mean_return")
    for i, row in enumerate(obj["rows"]):
        if not isinstance(row, dict) or any(k not in row for k in need):
            raise IlkitError(f"pool: {path}: row {i} is not a bench row (it needs {', '.join(need)})")
    return obj


def seed_runs(bench: dict[str, Any], path: Path) -> dict[int, list[dict[str, Any]]]:
    """Each seed's own rows in ``bench``: a row's shared fields with that seed's figures."""
    seeds = bench["seeds"]
    runs: dict[int, list[dict[str, Any]]] = {s: [] for s in seeds}
    for i, row in enumerate(bench["rows"]):
        each = row.get("runs", [{"seed": seeds[0], **{k: row[k] for k in SEED_FIGURES if k in row}}])
        if [r.get("seed") for r in each] != seeds:
            raise IlkitError(f"pool: {path}: row {i} has figures for seeds {[r.get('seed') for r in each]}, "
                             f"its field 'seeds' says {seeds}")
        shared = {k: v for k, v in row.items() if k not in SEED_FIGURES and k != "runs"}
        for r in each:
            if "expert_success_rate" not in r:
                raise IlkitError(f"pool: {path}: row {i} keeps no expert figures per seed (an output from "
                                 "before pooling: rerun its command with --resume on its workdir to rewrite it)")
            runs[r["seed"]].append({**shared, **{k: v for k, v in r.items() if k != "seed"}})
    return runs


def settings(bench: dict[str, Any]) -> dict[str, Any]:
    """``bench``'s config as a complete nested mapping (a flat one from before ``BenchConfig.dagger`` read
    through ``from_flat``; a setting it lacks, kept before the setting existed, reads as its default)."""
    if "_settings" not in bench:
        bench["_settings"] = to_dict(from_dict(BenchConfig, {**from_flat(bench["config"]), "seed": 0, "repeats": 1}))
    return bench["_settings"]


def setting(bench: dict[str, Any], key: str) -> Any:
    return flat_items(settings(bench)).get(key)


def owner(key: str) -> str | None:
    """The method whose rows alone read ``key`` (None: every row may)."""
    return next((m for k, m in READ_BY.items() if key == k or key.startswith(k + ".")), None)


def reads(bench: dict[str, Any], key: str) -> bool:
    """Whether ``bench``'s rows depend on setting ``key``: always, unless only a method it did not run reads it."""
    return owner(key) is None or owner(key) in settings(bench)["methods"]


def check_alike(benches: list[dict[str, Any]], paths: list[Path]) -> None:
    """One-line errors unless the benches ran with the same settings, each compared among the files whose
    rows read it (seeds and grid aside: ``merge`` and ``same_grid`` check those)."""
    for k in sorted({k for b in benches for k in flat_items(settings(b))} - set(SEED_SET + RESUMABLE)):
        readers = [(p, setting(b, k)) for p, b in zip(paths, benches) if reads(b, k)]
        for path, value in readers[1:]:
            if value != readers[0][1]:
                raise IlkitError(f"pool: {readers[0][0]} and {path} differ in {k}: "
                                 f"{readers[0][1]!r} and {value!r}")


Place = tuple
"""A row's place in the grid: its ``SHARED`` fields."""


def place(row: dict[str, Any]) -> Place:
    return tuple(row.get(k) for k in SHARED)


def merge(held: dict[Place, dict[str, Any]], rows: list[dict[str, Any]], seed: int, path: Path, owner: Path) -> None:
    """Adds one file's rows at ``seed`` to the rows ``owner`` (and maybe others) gave it. A point both hold
    must have the same figures; a file that adds no point is a seed given twice."""
    new = 0
    for row in rows:
        at = place(row)
        if at not in held:
            held[at], new = row, new + 1
        elif (diff := next((k for k in sorted(set(row) | set(held[at])) if row.get(k) != held[at].get(k)), None)) is not None:
            raise IlkitError(f"pool: seed {seed} {describe(at)} differs between {owner} and {path} ({diff} "
                             f"{held[at].get(diff)!r} and {row.get(diff)!r}): not the same runs")
    if not new:
        raise IlkitError(f"pool: seed {seed} is in both {owner} and {path} (pool disjoint seed sets, or files "
                         "that ran different parts of the grid at a seed)")


def grid_order(places: list[Place]) -> list[Place]:
    """The pooled grid in a bench's own order: per env, BC by demo count, then each method and sampler
    (in the order the files name them) round by round."""
    envs = {e: i for i, e in enumerate(dict.fromkeys(p[0] for p in places))}
    curves = {c: i for i, c in enumerate(dict.fromkeys(p[:3] for p in places if p[1] != "bc"))}

    def key(p: Place) -> tuple:
        env, method, _, rnd, demos = p
        return (envs[env], 0, demos, 0) if method == "bc" else (envs[env], 1, curves[p[:3]], rnd)

    return sorted(places, key=key)


def same_grid(runs: dict[int, dict[Place, dict[str, Any]]], owners: dict[int, list[Path]]) -> list[Place]:
    """The grid every seed holds, in order; a one-line error naming a point one seed lacks."""
    grid = grid_order(list(dict.fromkeys(p for held in runs.values() for p in held)))
    for s, held in runs.items():
        if missing := [p for p in grid if p not in held]:
            where = " and ".join(map(str, owners[s]))
            raise IlkitError(f"pool: seed {s} ({where}) has no {describe(missing[0])}, which other seeds have "
                             f"({len(missing)} such points; pool benches with the same bc_demos, dagger.rounds, methods and "
                             "samplers at every seed; --resume on a workdir adds what it lacks)")
    return grid


def describe(at: Place) -> str:
    env, method, sampler, rnd, demos = at
    return f"{env} bc at {demos} demos" if method == "bc" else f"{env} {method} {sampler} round {rnd}"


def pool(paths: list[Path], seeds: list[int] | None = None) -> dict[str, Any]:
    """The pooled bench: ``{"bench": "dagger", "config", "seeds", "rows", "targets", "pooled", "machines"}``: the
    rows one ``--repeats`` bench over all the files' seeds would print, and their verdicts (``config``'s seed
    and repeats are None: ``seeds`` lists them; ``machines``: each file's ``machine`` field, None where it has none).
    With ``seeds``, only those of the files' seeds are pooled: e.g. one seed set of a nine-seed output, read
    from the output alone while its workdir is busy or gone."""
    if not paths:
        raise IlkitError("pool: give one or more --json outputs of ilkit bench dagger")
    benches = [load_bench(p) for p in paths]
    runs: dict[int, dict[Place, dict[str, Any]]] = {}
    owners: dict[int, list[Path]] = {}
    check_alike(benches, paths)
    for path, bench in zip(paths, benches):
        for s, rows in seed_runs(bench, path).items():
            if s in runs:
                merge(runs[s], rows, s, path, owners[s][-1])
                owners[s].append(path)
            else:
                runs[s], owners[s] = {}, [path]
                merge(runs[s], rows, s, path, path)
    if seeds is not None:
        missing = [s for s in seeds if s not in runs]
        if missing or not seeds:
            raise IlkitError(f"pool --seeds: {', '.join(map(str, missing)) or 'none given'}: the files hold seeds "
                             f"{', '.join(map(str, sorted(runs)))}")
        runs = {s: runs[s] for s in seeds}
    seeds = sorted(runs)
    grid = same_grid(runs, owners)
    ordered = [[runs[s][p] for p in grid] for s in seeds]
    rows = ordered[0] if len(seeds) == 1 else mean_rows(ordered, seeds)
    targets = with_seed_verdicts(verdicts(rows), [verdicts(r) for r in ordered])
    return {"bench": "dagger", "config": pooled_config(benches, grid), "seeds": seeds, "rows": rows,
            "targets": targets, "pooled": [str(p) for p in paths],
            "machines": [m for b in benches for m in b.get("machines", [b.get("machine")])]}


def pooled_config(benches: list[dict[str, Any]], grid: list[Place]) -> dict[str, Any]:
    """The first file's settings (a method's own settings from the first file that ran it), with the pooled
    grid's BC demo counts, rounds, methods and samplers, and no seed or repeats (``seeds`` lists them)."""
    first = json.loads(json.dumps(settings(benches[0])))
    for key in READ_BY:
        part = key.split(".")[1]
        if (ran := next((b for b in benches if reads(b, key)), None)) is not None:
            first["dagger"][part] = settings(ran)["dagger"][part]
    runs = [p for p in grid if p[1] != "bc"]
    first["bc_demos"] = sorted({p[4] for p in grid if p[1] == "bc"})
    first["methods"] = list(dict.fromkeys(p[1] for p in runs)) or first["methods"]
    first["samplers"] = list(dict.fromkeys(p[2] for p in runs)) or first["samplers"]
    first["dagger"]["rounds"] = max((p[3] for p in runs), default=first["dagger"]["rounds"])
    return {**first, "seed": None, "repeats": None}
