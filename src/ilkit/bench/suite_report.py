"""What ``ilkit bench suite`` reports from its rows: the table by Meta-World group, the targets as
pass/fail, the figure and the text.

A row is ``ilkit.bench.suite.run_task``'s dict (``env``, ``group``, ``success_rate``,
``expert_success_rate``, ``train_seconds``, ``task_seconds``, ...). Targets (from the issues), each judged
only on the rows that measure it, "not measured" otherwise:

- the five default Meta-World tasks: mean success >= 0.90 from 10 demos, <= 10 min training a task;
- Meta-World's 50 tasks from state (``full`` or ``relative``) at 10 demos: mean success >= 0.98, every
  group's mean >= 0.95, every task within 0.05 of its expert (at most 0.05 below it; above it is fine);
- LunarLander: mean return >= 0.95 of the expert's, from 50 demos.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ilkit.bench import metaworld_tasks
from ilkit.eval.report import table

COLUMNS = ["env", "group", "policy", "demos", "success_rate", "expert_success_rate", "mean_return", "expert_mean_return",
           "return_ratio", "train_seconds", "task_seconds", "eval_episodes"]
GROUP_COLUMNS = ["group", "tasks", "success_rate", "expert_success_rate", "within_expert", "train_seconds", "task_seconds"]
OVERALL = "all"
"""The group-table row of every Meta-World task."""

DEFAULT_MW_TASKS = ("metaworld/reach-v3", "metaworld/push-v3", "metaworld/door-open-v3", "metaworld/drawer-close-v3",
                    "metaworld/button-press-v3")
METAWORLD_TARGET = 0.90
METAWORLD_TARGET_DEMOS = 10
TRAIN_SECONDS_LIMIT = 600.0
MW50_MEAN = 0.98
MW50_GROUP = 0.95
MW50_GAP = 0.05
LUNAR_TARGET_RATIO = 0.95
LUNAR_TARGET_DEMOS = 50
EPS = 1e-9
"""Slack of every >= comparison: success rates are multiples of 1/episodes, and 1.0 - 0.95 is 0.0500...04 in floats."""
GROUP_COLOURS = {"easy": "tab:green", "medium": "tab:blue", "hard": "tab:orange", "very-hard": "tab:red", None: "tab:gray"}


def within_expert(row: dict[str, Any]) -> bool:
    """Whether the policy's success is at most ``MW50_GAP`` below the expert's on the same seeds."""
    return row["success_rate"] >= row["expert_success_rate"] - MW50_GAP - EPS


def _mean(rows: list[dict[str, Any]], key: str) -> float | None:
    values = [r[key] for r in rows if r.get(key) is not None]
    return sum(values) / len(values) if values else None


def group_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per Meta-World group present (in ``GROUPS`` order), then ``all``: the mean success of its tasks,
    the expert's, how many tasks are within ``MW50_GAP`` of the expert, mean training and task seconds.
    Rows of other envs are left out; no Meta-World row gives an empty table."""
    mw = [r for r in rows if metaworld_tasks.group_of(r["env"]) is not None]
    parts = [(g, [r for r in mw if metaworld_tasks.group_of(r["env"]) == g]) for g in metaworld_tasks.GROUPS]
    out = []
    for name, members in [*[(g, m) for g, m in parts if m], *([(OVERALL, mw)] if mw else [])]:
        out.append({"group": name, "tasks": len(members), "of": len(metaworld_tasks.GROUPS[name]) if name != OVERALL else len(metaworld_tasks.TASKS),
                    "success_rate": _mean(members, "success_rate"), "expert_success_rate": _mean(members, "expert_success_rate"),
                    "within_expert": sum(within_expert(r) for r in members),
                    "train_seconds": _mean(members, "train_seconds"), "task_seconds": _mean(members, "task_seconds")})
    return out


def _verdict(ok: bool, applies: bool, why: str) -> str:
    return ("pass" if ok else "fail") if applies else f"not measured ({why})"


def _mw50_targets(mw: list[dict[str, Any]], groups: list[dict[str, Any]]) -> list[dict[str, Any]]:
    demos = sorted({r["demos"] for r in mw})
    views = sorted({r.get("observation", "full") for r in mw})
    complete = {r["env"] for r in mw} == set(metaworld_tasks.TASKS)
    applies = complete and demos == [METAWORLD_TARGET_DEMOS] and "pixels" not in views
    why = (f"needs all {len(metaworld_tasks.TASKS)} tasks, {len(mw)} here" if not complete else
           "the targets are from state" if "pixels" in views else f"needs {METAWORLD_TARGET_DEMOS} demos, {demos} here")
    overall = groups[-1]
    per_group = [g for g in groups if g["group"] != OVERALL]
    worst = min(mw, key=lambda r: r["success_rate"] - r["expert_success_rate"])
    return [
        {"target": f"Meta-World mean success >= {MW50_MEAN} over the {len(metaworld_tasks.TASKS)} tasks from {METAWORLD_TARGET_DEMOS} demos (state)",
         "measured": f"{overall['success_rate']:.3f} over {len(mw)} tasks (expert {overall['expert_success_rate']:.3f}), views {views}",
         "result": _verdict(overall["success_rate"] >= MW50_MEAN - EPS, applies, why)},
        {"target": f"every Meta-World group's mean success >= {MW50_GROUP}",
         "measured": ", ".join(f"{g['group']} {g['success_rate']:.3f}" for g in per_group),
         "result": _verdict(all(g["success_rate"] >= MW50_GROUP - EPS for g in per_group), applies, why)},
        {"target": f"every Meta-World task within {MW50_GAP} of its expert's success",
         "measured": f"{overall['within_expert']} of {len(mw)} tasks; worst {worst['env']} "
                     f"{worst['success_rate']:.2f} vs {worst['expert_success_rate']:.2f}",
         "result": _verdict(overall["within_expert"] == len(mw), applies, why)},
    ]


def targets(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Pass/fail of the issues' targets, for the rows that measure them: the five-task target while every
    Meta-World row is a default task, the 50-task targets once another task is among them."""
    out: list[dict[str, Any]] = []
    mw = [r for r in rows if r["env"].startswith("metaworld/")]
    if mw and {r["env"] for r in mw} <= set(DEFAULT_MW_TASKS):
        mean = sum(r["success_rate"] for r in mw) / len(mw)
        slowest = max(r["train_seconds"] for r in mw)
        demos = sorted({r["demos"] for r in mw})
        applies = demos == [METAWORLD_TARGET_DEMOS] and len(mw) == len(DEFAULT_MW_TASKS)
        ok = mean >= METAWORLD_TARGET and slowest <= TRAIN_SECONDS_LIMIT
        out.append({"target": f"Meta-World mean success >= {METAWORLD_TARGET:.0%} over the {len(DEFAULT_MW_TASKS)} default tasks "
                              f"from {METAWORLD_TARGET_DEMOS} demos, <= {TRAIN_SECONDS_LIMIT / 60:.0f} min training per task",
                    "measured": f"{mean:.3f} over {len(mw)} tasks from {demos} demos, slowest training {slowest:.0f}s",
                    "result": _verdict(ok, applies, "needs all default Meta-World tasks at 10 demos")})
    elif mw:
        out += _mw50_targets(mw, group_table(rows))
    for r in rows:
        if r["env"].startswith("lunarlander"):
            ratio = r["return_ratio"]
            ok = ratio is not None and ratio >= LUNAR_TARGET_RATIO
            out.append({"target": f"{r['env']}: mean return >= {LUNAR_TARGET_RATIO:.0%} of the expert's from {LUNAR_TARGET_DEMOS} demos",
                        "measured": f"{ratio:.3f} of the expert's ({r['mean_return']:.1f} vs {r['expert_mean_return']:.1f}) from {r['demos']} demos"
                        if ratio is not None else "expert mean return is 0",
                        "result": _verdict(ok, r["demos"] == LUNAR_TARGET_DEMOS, f"needs {LUNAR_TARGET_DEMOS} demos")})
    return out


def _short(env: str) -> str:
    return env.removeprefix(metaworld_tasks.PREFIX).removesuffix("-v3")


def save_plot(rows: list[dict[str, Any]], path: str | Path, title: str = "") -> Path:
    """Bars of the policy's success per task, sorted by it (highest first), coloured by group, each over a grey
    bar of the expert's success on the same seeds; ``title`` and the means above; saved to ``path``."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from ilkit.eval.plots import save_figure  # selects the Agg backend

    order = sorted(rows, key=lambda r: (-r["success_rate"], -r["expert_success_rate"], r["env"]))
    x = list(range(len(order)))
    fig, ax = plt.subplots(figsize=(max(4.0, 0.24 * len(order) + 1.5), 4.2))
    ax.bar(x, [r["expert_success_rate"] for r in order], width=0.85, color="0.82", zorder=1)
    ax.bar(x, [r["success_rate"] for r in order], width=0.5, zorder=2,
           color=[GROUP_COLOURS.get(metaworld_tasks.group_of(r["env"]), "tab:gray") for r in order])
    ax.set_xticks(x, [_short(r["env"]) for r in order], rotation=90, fontsize=7)
    ax.set_xlim(-0.6, len(order) - 0.4)
    ax.set_ylim(0, 1.22)  # the band above 1 holds the legend
    ax.set_yticks([0, 0.2, 0.4, 0.6, 0.8, 1.0])
    ax.set_ylabel("success rate")
    present = {metaworld_tasks.group_of(r["env"]) for r in order}
    handles = [Patch(color=c, label=g or "other") for g, c in GROUP_COLOURS.items() if g in present]
    ax.legend(handles=[*handles, Patch(color="0.82", label="expert")], fontsize=7, loc="upper center", ncol=len(handles) + 1,
              frameon=False)
    mean = sum(r["success_rate"] for r in order) / len(order)
    expert = sum(r["expert_success_rate"] for r in order) / len(order)
    ax.set_title(f"{title}{': ' if title else ''}mean {mean:.2f} (expert {expert:.2f}) over {len(order)} tasks", fontsize=8)
    return save_figure(fig, path, dpi=110)


def render_text(header: str, result: dict[str, Any], reused: list[str], rows_file: Path) -> str:
    """The printed report: header, per-task rows, the group table, the sweep's time and the target lines."""
    rows = result["rows"]
    hours = result["sweep_seconds"] / 3600
    lines = [header, table(rows, COLUMNS)]
    if result["groups"]:
        lines += ["", "by group (means over tasks; within_expert: tasks at most 0.05 below the expert):",
                  table([{**g, "tasks": f"{g['tasks']}/{g['of']}"} for g in result["groups"]], GROUP_COLUMNS)]
    lines.append(f"sweep time {hours:.2f} h ({result['sweep_seconds']:.0f} s) over {len(rows)} tasks (demos + training + "
                 f"evaluation, summed over runs); rows reused from {rows_file}: {len(reused)}; plot {result['plot']}")
    lines += [f"{v['result'].upper() if v['result'] in ('pass', 'fail') else v['result']}: {v['target']} -- measured {v['measured']}"
              for v in result["targets"]]
    return "\n".join(lines)


def report(rows: list[dict[str, Any]], plot: Path, title: str = "") -> dict[str, Any]:
    """The JSON-ready report of ``rows`` (rows, groups, targets, sweep_seconds, plot), writing the figure (``title``
    above it) to ``plot``."""
    save_plot(rows, plot, title)
    return {"rows": rows, "groups": group_table(rows), "targets": targets(rows),
            "sweep_seconds": sum(r.get("task_seconds") or 0.0 for r in rows), "plot": str(plot)}
