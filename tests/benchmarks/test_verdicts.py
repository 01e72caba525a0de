"""benchmarks/verdicts.py: verdicts against BC's bracket, BC's bisection, and averaging runs row by row."""

from __future__ import annotations

import pytest

from verdicts import labels_to_reach, mean_rows, refine_bc, verdicts


def row(method, sampler, labels, success, demos=None):
    r = {"env": "e", "method": method, "sampler": sampler, "expert_labels": labels, "success_rate": success,
         "mean_return": success, "expert_success_rate": 1.0, "expert_mean_return": 1.0}
    return r if demos is None else {**r, "demos": demos}


def test_verdicts_compare_labels_to_reach_95_percent():
    rows = [row("bc", "uniform", n, s, d) for n, s, d in ((100, 0.5, 1), (200, 0.8, 2), (400, 0.96, 3))]  # BC needs 400 exactly
    rows += [row("dagger", "uniform", 100, 0.6), row("dagger", "uniform", 200, 0.97)]  # 200 <= 400/2: pass
    rows += [row("dagger", "balanced:0.5", 300, 0.99)]  # 300 > 200: fail
    rows += [row("hg-dagger", s, 250, 0.5) for s in ("uniform", "balanced:0.5")]  # never, and past the line at 200: fail
    rows += [{**row("hg-dagger", "uniform", 90, 1.0), "round": 0}]  # round 0 is BC on the starting demos: not credited
    assert labels_to_reach([r for r in rows if r["method"] == "bc"], True) == 400
    # a mean of three rates that is 0.95 exactly, though floating point makes it 0.9499999999999998
    assert labels_to_reach([row("bc", "uniform", 300, (0.9 + 1.0 + 0.95) / 3)], True) == 300
    got = {(v["method"], v["sampler"]): v["verdict"] for v in verdicts(rows)}
    assert got == {("dagger", "uniform"): "PASS", ("dagger", "balanced:0.5"): "FAIL",
                   ("hg-dagger", "uniform"): "FAIL", ("hg-dagger", "balanced:0.5"): "FAIL"}
    assert all(v["pass"] == (v["verdict"] == "PASS") for v in verdicts(rows))
    lines = {(v["method"], v["sampler"]): v["line"] for v in verdicts(rows)}
    assert "reaches 95% of expert success with 200 labels; BC needs 400" in lines[("dagger", "uniform")]
    assert "never reaches 95% of expert success within 250 labels" in lines[("hg-dagger", "uniform")]
    # Without a success signal, every curve is measured on one scale: from the env's worst return to the expert's.
    ret = [{**r, "expert_success_rate": 0.0, "mean_return": r["success_rate"]} for r in rows]
    ret += [{**row("dagger", "uniform", 50, 0.0), "round": 1, "expert_success_rate": 0.0, "mean_return": -9.0}]
    got = {(v["method"], v["sampler"]): (v["verdict"], v["labels"]) for v in verdicts(ret)}
    assert got[("dagger", "uniform")] == ("FAIL", 100) and got[("hg-dagger", "uniform")] == ("FAIL", 250)  # BC needs <= 100 here


def test_verdicts_say_whether_the_curve_stays_at_the_line_after_its_first_crossing():
    rows = [row("bc", "uniform", n, s, d) for n, s, d in ((100, 0.5, 1), (1000, 0.96, 10))]
    rows += [row("hg-dagger", "uniform", n, s) for n, s in ((200, 0.6), (300, 0.97), (400, 0.8), (500, 0.96))]  # crosses, falls, returns
    rows += [row("hg-dagger", "balanced:0.5", n, s) for n, s in ((200, 0.99),)]  # crosses at its last point
    rows += [row("dagger", s, 150, 0.5) for s in ("uniform", "balanced:0.5")]  # never
    got = {(v["method"], v["sampler"]): v for v in verdicts(rows)}
    u = got[("hg-dagger", "uniform")]
    assert (u["labels"], u["later_points"], u["later_points_at_line"]) == (300, 2, 1)
    assert "with 300 labels (and at 1 of 2 later points); BC" in u["line"]
    b = got[("hg-dagger", "balanced:0.5")]
    assert (b["later_points"], b["later_points_at_line"]) == (0, 0) and "later points" not in b["line"]
    assert got[("dagger", "uniform")]["later_points"] == 0


def test_verdicts_read_bcs_grid_as_a_bracket():
    method = [row("dagger", "uniform", 150, 0.97), row("dagger", "balanced:0.5", 90, 0.97),
              row("hg-dagger", "uniform", 250, 0.97), row("hg-dagger", "balanced:0.5", 140, 0.5)]

    def got(bc):
        return {(v["method"], v["sampler"]): v["verdict"] for v in verdicts(bc + method)}, verdicts(bc + method)[0]

    # BC misses at 2 demos (200 labels) and reaches at 5 (400): it needs 201-400, so 150 labels may or may not be half.
    v, first = got([row("bc", "uniform", 200, 0.8, 2), row("bc", "uniform", 400, 0.96, 5)])
    # hg-dagger balanced never reaches it, but stops at 140 labels: past 100, under 200, so BC's grid could decide it.
    assert v == {("dagger", "uniform"): "UNDECIDED", ("dagger", "balanced:0.5"): "PASS",
                 ("hg-dagger", "uniform"): "FAIL", ("hg-dagger", "balanced:0.5"): "UNDECIDED"}
    assert (first["bc_labels"], first["bc_labels_lower"]) == (400, 200)
    assert "BC needs 201-400 (between 2 and 5 demos): UNDECIDED" in first["line"] and "--bc-demos" in first["line"]
    # Consecutive demo counts settle it: BC needs 400.
    v, first = got([row("bc", "uniform", 200, 0.8, 4), row("bc", "uniform", 400, 0.96, 5)])
    assert v[("dagger", "uniform")] == "PASS" and "BC needs 400 (5 demos; 4 miss): PASS" in first["line"]
    # BC never reaches it within 400 labels: it needs more, so within 200 passes; beyond, the grid cannot tell.
    v, first = got([row("bc", "uniform", 200, 0.8, 4), row("bc", "uniform", 400, 0.9, 5)])
    assert v == {("dagger", "uniform"): "PASS", ("dagger", "balanced:0.5"): "PASS",
                 ("hg-dagger", "uniform"): "UNDECIDED", ("hg-dagger", "balanced:0.5"): "UNDECIDED"}
    assert first["bc_labels"] is None and first["bc_labels_lower"] == 400
    # BC's smallest budget already reaches it: BC may need fewer, so nothing passes, and within half is undecided.
    v, first = got([row("bc", "uniform", 200, 0.96, 2), row("bc", "uniform", 400, 0.97, 5)])
    assert v[("dagger", "balanced:0.5")] == "UNDECIDED" and v[("dagger", "uniform")] == "FAIL"
    undecided = next(x for x in verdicts([row("bc", "uniform", 200, 0.96, 2)] + method) if x["verdict"] == "UNDECIDED")
    assert "at most 200 (its smallest budget" in first["line"] and "add smaller demo counts" in undecided["line"]


def test_a_curve_that_never_reaches_the_line_fails_only_past_half_of_bcs_need():
    bc = [row("bc", "uniform", 200, 0.8, 2), row("bc", "uniform", 1000, 0.96, 10)]  # BC needs 201-1,000: line 100-500
    curves = [row("dagger", "uniform", 80, 0.5), row("dagger", "balanced:0.5", 300, 0.5),
              row("hg-dagger", "uniform", 500, 0.5), row("hg-dagger", "balanced:0.5", 90, 0.97)]
    got = {(v["method"], v["sampler"]): v for v in verdicts(bc + curves)}
    short, inside, past = got[("dagger", "uniform")], got[("dagger", "balanced:0.5")], got[("hg-dagger", "uniform")]
    assert (short["verdict"], short["refine"]) == ("UNDECIDED", False)  # under 100: only more rounds can tell
    assert "the curve stops at 80 labels, under half of what BC may need: add --rounds)" in short["line"]
    assert (inside["verdict"], inside["refine"]) == ("UNDECIDED", True)  # 300: a BC need of 600 or less would fail it
    assert "add --rounds or demo counts between the two above to --bc-demos" in inside["line"]
    assert (past["verdict"], past["refine"]) == ("FAIL", False)  # 500 labels, and BC needs at most 1,000
    assert got[("hg-dagger", "balanced:0.5")]["verdict"] == "PASS"
    # BC never reaches the line within 1,000 labels: a curve past 500 that never reached it can no longer pass,
    # and fails only if BC, given more demos, turns out to need less than twice its labels.
    never = [row("bc", "uniform", 200, 0.8, 2), row("bc", "uniform", 1000, 0.9, 10)]
    got = {(v["method"], v["sampler"]): v for v in verdicts(never + curves[:3] + [row("hg-dagger", "balanced:0.5", 600, 0.5)])}
    assert [got[k]["verdict"] for k in got] == ["UNDECIDED"] * 4 and not any(v["refine"] for v in got.values())
    assert "it can no longer pass, and BC's need lies beyond its grid: add larger demo counts to --bc-demos)" in got[("hg-dagger", "balanced:0.5")]["line"]
    assert "stops at 300 labels, under half of what BC may need: add --rounds)" in got[("dagger", "balanced:0.5")]["line"]
    # refine_bc bisects for the curve inside the bracket only: BC reaches it at 6 demos (600 labels), so 300 fails.
    def train(n):
        return [{**row("bc", "uniform", 100 * n, 0.96 if n >= 5 else 0.8, n), "round": None}]
    runs = [[{**r, "round": None} for r in bc] + [{**curves[1], "round": 1}]]
    assert refine_bc(runs, train) == [6] and verdicts(runs[0])[0]["verdict"] == "FAIL"
    runs = [[{**r, "round": None} for r in bc] + [{**curves[0], "round": 1}]]
    assert refine_bc(runs, train) == []


def test_refine_bc_bisects_the_bracket_until_the_verdict_is_decided():
    # BC's true curve: 100 labels a demo, success reaches 0.95 from 13 demos on; the grid has 5 and 20.
    def bc(n, offset=0.0):
        return {**row("bc", "uniform", 100 * n, (0.96 if n >= 13 else 0.5) + offset, n), "round": None}

    calls = []

    def train(n):
        calls.append(n)
        return [bc(n, 0.01 * i) for i in range(len(runs))]

    runs = [[bc(5, 0.01 * i), bc(20, 0.01 * i), {**row("hg-dagger", "uniform", 640, 0.97), "round": 1},
             {**row("hg-dagger", "balanced:0.5", 700, 0.97), "round": 1}] for i in range(2)]
    assert {v["verdict"] for v in verdicts(mean_rows(runs, [0, 1]))} == {"UNDECIDED"}  # 640, 700 within 250-1000
    added = refine_bc(runs, train)
    # 12 (miss), 16 (hit), 14 (hit), 13 (hit): BC needs 13 demos, 1,300 labels, line 650
    assert added == [12, 16, 14, 13] and calls == added
    assert all([r["demos"] for r in run if r["method"] == "bc"] == [5, 12, 13, 14, 16, 20] for run in runs)
    got = {v["sampler"]: v["verdict"] for v in verdicts(mean_rows(runs, [0, 1]))}
    assert got == {"uniform": "PASS", "balanced:0.5": "FAIL"}
    # decided verdicts, or BC never reaching the line, leave the grid alone
    assert refine_bc([[bc(5), bc(20), {**row("hg-dagger", "uniform", 5000, 0.97), "round": 1}]], train) == []
    never = [[{**bc(5), "success_rate": 0.5}, {**bc(20), "success_rate": 0.6}, {**row("dagger", "uniform", 800, 0.97), "round": 1}]]
    assert refine_bc(never, train) == []


def test_mean_rows_average_row_by_row():
    def row(labels, success):
        return {"env": "e", "method": "bc", "sampler": "uniform", "expert_labels": labels, "success_rate": success,
                "mean_return": 10 * success, "expert_success_rate": 1.0, "expert_mean_return": 10.0}
    got = mean_rows([[row(100, 0.5), row(200, 1.0)], [row(101, 0.7), row(210, 0.9)]], [3, 4])
    assert [(r["expert_labels"], r["success_rate"]) for r in got] == [(100, pytest.approx(0.6)), (205, pytest.approx(0.95))]
    expert = {"expert_success_rate": 1.0, "expert_mean_return": 10.0}  # each seed's own, kept for benchmarks/pool.py
    assert got[0]["runs"] == [{"seed": 3, "expert_labels": 100, "success_rate": 0.5, "mean_return": 5.0, **expert},
                              {"seed": 4, "expert_labels": 101, "success_rate": 0.7, "mean_return": 7.0, **expert}]
    with pytest.raises(ValueError):  # runs on different grids cannot be averaged
        mean_rows([[row(1, 0.1)], [row(1, 0.1), row(2, 0.2)]], [0, 1])
