"""Verdicts on ``ilkit bench dagger`` curves (a lab module of ``benchmarks/``, not of the package): does a DAgger curve reach the expert with half of BC's labels?

Target: DAgger and HG-DAgger reach >= 95% of the expert's success (return where the env has no
success signal) with at most half the labels BC needs. BC's grid of demo counts only brackets what
BC needs (between the last budget that misses and the first that reaches; beyond the largest budget
L when none reaches), so a verdict is PASS only when the method is within half the bracket's lower
end, FAIL when it needs more than half the upper end, and UNDECIDED in between (refine --bc-demos,
which ``refine_bc`` does by bisection, given a way to train BC points). A curve that never reaches the line FAILs only once its
labels pass half the upper end: stopping short of it is UNDECIDED (add --rounds). A method's round
0 is BC on its starting demos, so it is credited only from round 1 on.

Rows are the bench's dicts: ``env``, ``method`` (``bc`` or a DAgger method), ``sampler``,
``expert_labels``, ``success_rate``, ``mean_return``, ``expert_success_rate``, ``expert_mean_return``,
and for BC ``demos``; DAgger rows carry ``round``.
"""

from __future__ import annotations

from typing import Any, Callable

from ilkit.bench.dagger import EXPERT, PER_POINT, mean_rows  # noqa: F401 - EXPERT and PER_POINT for pool.py

FRACTION = 0.95
TOLERANCE = 1e-9
"""Slack in "reaches FRACTION of the expert": floating-point rounding of means must not decide a verdict."""


def refine_bc(runs: list[list[dict[str, Any]]], train: Callable[[int], list[dict[str, Any]]], max_rounds: int = 10) -> list[int]:
    """Bisects BC's grid in place while a verdict on the mean curve is UNDECIDED for want of BC points.

    Each step trains BC at the middle demo count of the bracket around the mean curve's first
    crossing (``train(demos)`` -> one row per run, in run order) and inserts the rows in demo order, so
    every run keeps one grid. It stops when no undecided verdict could be decided by a BC point (its
    ``refine``: a curve that stops short needs rounds, not BC points), the bracket's ends are
    consecutive demo counts, or BC never reaches the line (more demos than the grid's largest would
    be needed: not bisected). Returns the demo counts added."""
    added: list[int] = []
    for _ in range(max_rounds):
        mean = runs[0] if len(runs) == 1 else mean_rows(runs, list(range(len(runs))))
        if not any(v["refine"] for v in verdicts(mean)):
            break
        hit, miss = bc_crossing([r for r in mean if r["method"] == "bc"], mean[0]["expert_success_rate"] > 0,
                                min(r["mean_return"] for r in mean))
        if hit is None:
            break
        hi, lo = hit["demos"], miss["demos"] if miss is not None else 0
        if hi - lo <= 1:
            break
        n = (lo + hi) // 2
        for run, new in zip(runs, train(n), strict=True):
            at = next(k for k, r in enumerate(run) if r["method"] != "bc" or r["demos"] > n)
            run.insert(at, new)
        added.append(n)
    return added


def labels_to_reach(rows: list[dict[str, Any]], use_success: bool, lo: float | None = None) -> int | None:
    """Fewest expert labels at which a curve reaches FRACTION of the expert (None: never).

    Returns can be negative, so without a success signal "95%" is of the way from ``lo`` (default: the
    curve's worst return) to the expert's return."""
    if lo is None and rows:
        lo = min(x["mean_return"] for x in rows)
    hits = [r["expert_labels"] for r in rows if at_line(r, use_success, lo)]
    return min(hits) if hits else None


def at_line(row: dict[str, Any], use_success: bool, lo: float) -> bool:
    """Whether one point reaches FRACTION of the expert (``labels_to_reach``'s test)."""
    # TOLERANCE: a mean of rates such as (0.9 + 1.0 + 0.95) / 3 is 0.95 to within rounding, not below it
    if use_success:
        return row["success_rate"] >= FRACTION * row["expert_success_rate"] - TOLERANCE
    return row["mean_return"] - lo >= FRACTION * (row["expert_mean_return"] - lo) - TOLERANCE


def held(curve: list[dict[str, Any]], need: int | None, use_success: bool, lo: float) -> tuple[int, int]:
    """(k, m): of the m points with more labels than the first crossing ``need``, k are at the line too.

    The verdict judges the first crossing only; this says whether the curve stays there."""
    later = [r for r in curve if need is not None and r["expert_labels"] > need]
    return sum(at_line(r, use_success, lo) for r in later), len(later)


def bc_crossing(bc: list[dict[str, Any]], use_success: bool, lo: float) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    """BC's rows either side of its first crossing of the line: (the fewest-label row that reaches it,
    the largest row below that one, which misses it); None where there is no such row."""
    upper = labels_to_reach(bc, use_success, lo)
    if upper is None:
        return None, None
    ordered = sorted(bc, key=lambda r: r["expert_labels"])
    below = [r for r in ordered if r["expert_labels"] < upper]
    return next(r for r in ordered if r["expert_labels"] == upper), (below[-1] if below else None)


def bc_bracket(bc: list[dict[str, Any]], use_success: bool, lo: float) -> tuple[int | None, int, str]:
    """What BC's grid says about the labels BC needs: (upper, lower, words).

    ``upper`` is the fewest labels at which a BC point reaches the line (None: none does). BC's need lies
    above ``lower``, the labels of the largest point below ``upper`` that misses it (0 when BC's first
    point already reaches the line). When the two points are consecutive demo counts, BC's need is
    ``upper`` exactly; when BC never reaches the line, it needs more than its largest budget, ``lower``.
    """
    hit, miss = bc_crossing(bc, use_success, lo)
    if hit is None:
        top = max(bc, key=lambda r: r["expert_labels"])
        return None, top["expert_labels"], f"BC never reached it within {top['expert_labels']} ({top.get('demos', '?')} demos)"
    upper = hit["expert_labels"]
    if miss is None:
        return upper, 0, f"BC needs at most {upper} (its smallest budget, {hit.get('demos', '?')} demos, already reaches it)"
    if "demos" in hit and "demos" in miss and hit["demos"] - miss["demos"] == 1:
        return upper, upper, f"BC needs {upper} ({hit['demos']} demos; {miss['demos']} miss)"
    return upper, miss["expert_labels"], (f"BC needs {miss['expert_labels'] + 1}-{upper} (between {miss.get('demos', '?')} "
                                          f"and {hit.get('demos', '?')} demos)")


def verdicts(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """PASS / FAIL / UNDECIDED per (env, method, sampler) against the target.

    BC's grid brackets its need (``bc_bracket``): a method passes when it reaches the line within half
    the bracket's lower end, whatever BC does between its grid points, and fails when it needs more than
    half the upper end. A curve that never reaches the line fails only once its labels pass half the
    upper end; one that stops short of that ran out of rounds, not of labels. Otherwise UNDECIDED: the
    line says whether more ``--bc-demos`` (``refine``: a BC point inside the bracket could decide it) or
    more ``--rounds`` would. ``pass`` is True only for PASS.
    """
    out = []
    for env in dict.fromkeys(r["env"] for r in rows):
        er = [r for r in rows if r["env"] == env]
        use_success = er[0]["expert_success_rate"] > 0
        lo = min(r["mean_return"] for r in er)  # one scale for every curve of the env
        bc = [r for r in er if r["method"] == "bc"]
        bc_need, bc_lower, bc_txt = bc_bracket(bc, use_success, lo)
        for method in dict.fromkeys(r["method"] for r in er if r["method"] != "bc"):
            for sampler in dict.fromkeys(r["sampler"] for r in er if r["method"] == method):
                curve = [r for r in er if r["method"] == method and r["sampler"] == sampler and r.get("round") != 0]
                if not curve:  # not run with this sampler, or only its round 0
                    continue
                need = labels_to_reach(curve, use_success, lo)
                last = max(r["expert_labels"] for r in curve)
                verdict, refine, hint = judge(need, last, bc_need, bc_lower)
                k, m = held(curve, need, use_success, lo)
                stays = f" (and at {k} of {m} later points)" if m else ""
                out.append({"env": env, "method": method, "sampler": sampler, "labels": need, "bc_labels": bc_need,
                            "bc_labels_lower": bc_lower, "verdict": verdict, "pass": verdict == "PASS", "refine": refine,
                            "later_points": m, "later_points_at_line": k,
                            "line": f"{env} {method} {sampler}: {reach_words(need, last, use_success)}{stays}; {bc_txt}: {verdict}{hint}"})
    return out


def judge(need: int | None, last: int, bc_need: int | None, bc_lower: int) -> tuple[str, bool, str]:
    """(verdict, whether a BC point inside the bracket could decide it, hint) for a curve that first
    reaches the line at ``need`` labels (None: not within its ``last``), against BC's bracket."""
    if need is not None:
        if need <= bc_lower / 2:
            return "PASS", False, ""
        if bc_need is not None and need > bc_need / 2:
            return "FAIL", False, ""
        return "UNDECIDED", True, " (BC's grid is too coarse here: add " + (
            "demo counts between the two above" if bc_need is not None and bc_lower > 0 else
            "smaller demo counts" if bc_need is not None else "larger demo counts") + " to --bc-demos)"
    if bc_need is not None and last >= bc_need / 2:
        return "FAIL", False, ""
    if bc_need is None and last > bc_lower / 2:  # past any line this grid can draw: BC's need is beyond the grid
        return "UNDECIDED", False, " (it can no longer pass, and BC's need lies beyond its grid: add larger demo counts to --bc-demos)"
    refine = bc_need is not None and last > bc_lower / 2  # a BC need under 2 x last would make it a FAIL
    grid = " or demo counts between the two above to --bc-demos" if refine else ""
    return "UNDECIDED", refine, f" (the curve stops at {last} labels, under half of what BC may need: add --rounds{grid})"


def reach_words(need: int | None, last: int, use_success: bool) -> str:
    """"reaches 95% of expert success with N labels", or "never reaches ... within M labels" (``last``,
    the curve's most labels) for a verdict line."""
    what = f"{FRACTION:.0%} of expert {'success' if use_success else 'return'}"
    if need is not None:
        return f"reaches {what} with {need} labels"
    return f"never reaches {what} within {last} labels"


def with_seed_verdicts(mean: list[dict[str, Any]], per_seed: list[list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """Adds each seed's own verdict (``per_seed``) to the verdicts on the mean curves (a single run
    has nothing to add: its verdicts are the mean's)."""
    if len(per_seed) < 2:
        return mean
    out = []
    for i, v in enumerate(mean):
        seeds = [run[i]["verdict"] for run in per_seed]
        out.append({**v, "per_seed": seeds, "line": v["line"] + f" (per seed: {', '.join(seeds)})"})
    return out
