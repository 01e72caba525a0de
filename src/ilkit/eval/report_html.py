"""``ilkit report``: one self-contained HTML page for a training run or for a benchmark's results JSON.

Self-contained: figures are PNGs and rollouts GIFs, inlined as ``data:`` URIs; there is no script, no
stylesheet or font to fetch, so the page opens offline, mailed or archived, exactly as written.

A run page (``report_run``; a directory from ``ilkit train``) shows the run's config (train.json, else the
checkpoint's config.json), its learning curves (metrics.csv; an ensemble: each member's), a summary of the
dataset it was trained on (when that dataset is still there), and an evaluation made for the page:
``episodes`` seeded episodes (seeds ``seed``..) of the policy and of the env's scripted expert on the same
seeds, as a table; the first ``videos`` episodes as GIFs; the distribution of the policy's executed actions
beside the demonstrations'; and the failed seeds, the first ``failed_videos`` of them with their GIFs. Envs
that draw no frames (track) get the page without GIFs, and say so.

A bench page (``report_bench``; a JSON object with ``rows``, as ``ilkit bench ... --json`` prints and
results.json files hold) shows its config, its rows as a table, its targets when it has them, a success-rate
chart when the rows have ``success_rate``, and the figures it names (``figures``, ``plot``: paths as written,
or relative to the JSON's folder).
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ilkit.data.jsonl import read_json_object
from ilkit.errors import IlkitError
from ilkit.rollout.runner import EpisodeResult

MAX_GIF_FRAMES = 120
"""Longer episodes keep every n-th frame (the GIF plays faster by as much, and says so)."""
MAX_GIF_SIDE = 256
"""Larger frames are halved until they fit."""

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.9em; } td, th { border: 1px solid #ddd; padding: 3px 8px; text-align: right; }
th { background: #f4f4f4; } td:first-child, th:first-child { text-align: left; }
pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; } figcaption { font-size: 0.85em; color: #555; }
.wide { overflow-x: auto; } .note { color: #666; font-style: italic; } .fail { color: #b00; } .ok { color: #070; }
"""


# ---- building blocks -------------------------------------------------------------------------------------
def data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def figure_png(fig: Any, dpi: int = 100) -> bytes:
    """A matplotlib figure as PNG bytes (the figure is closed)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


def gif_bytes(frames: Sequence[np.ndarray], fps: float) -> tuple[bytes, int]:
    """An episode's (H, W, 3) uint8 frames as a looping GIF, and the frame stride it kept (1: every frame)."""
    import imageio.v3 as iio

    stride = max(1, math.ceil(len(frames) / MAX_GIF_FRAMES))
    kept = [np.asarray(f, np.uint8) for f in frames[::stride]]
    while max(kept[0].shape[:2]) > MAX_GIF_SIDE:
        kept = [f[::2, ::2] for f in kept]
    return iio.imwrite("<bytes>", np.stack(kept), extension=".gif", duration=1000 / fps, loop=0), stride


def img(uri: str, alt: str, caption: str = "") -> str:
    body = f'<img src="{uri}" alt="{html.escape(alt)}">'
    return f"<figure>{body}<figcaption>{html.escape(caption)}</figcaption></figure>" if caption else body


def cell(v: Any) -> str:
    from ilkit.eval.report import fmt

    if isinstance(v, (dict, list)):
        return html.escape(json.dumps(v))
    return html.escape(fmt(v))


def table(rows: Sequence[dict[str, Any]], columns: Sequence[str] | None = None) -> str:
    """An HTML table of ``rows`` (default columns: every key, in first-seen order)."""
    if columns is None:
        columns = list(dict.fromkeys(k for r in rows for k in r))
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{cell(r.get(c))}</td>" for c in columns) + "</tr>" for r in rows)
    return f'<div class="wide"><table><tr>{head}</tr>{body}</table></div>'


def page(title: str, sections: Sequence[tuple[str, str]]) -> str:
    parts = [f"<h1>{html.escape(title)}</h1>"] + [f"<h2>{html.escape(h)}</h2>\n{body}" for h, body in sections]
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{STYLE}</style></head><body>\n" + "\n".join(parts) + "\n</body></html>\n")


def note(text: str) -> str:
    return f'<p class="note">{html.escape(text)}</p>'


def pre_json(obj: Any) -> str:
    return f"<pre>{html.escape(json.dumps(obj, indent=2, default=str))}</pre>"


# ---- a training run --------------------------------------------------------------------------------------
def read_metrics(path: Path) -> dict[str, np.ndarray]:
    """metrics.csv as column -> float array (blank cells are nan); a one-line error for an unreadable file."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        return {k: np.array([float(r[k]) if r.get(k) not in (None, "") else np.nan for r in rows]) for k in (rows[0] if rows else {})}
    except (ValueError, csv.Error) as e:
        raise IlkitError(f"{path}: not a metrics table ({e})") from None


def learning_curves(metrics: dict[str, dict[str, np.ndarray]]) -> bytes:
    """One panel per metric (loss first, log scale where positive), one line per source (run or member)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(k for m in metrics.values() for k in m if k != "step"))
    names.sort(key=lambda k: (k != "loss", k))
    cols = min(3, len(names))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 2.6 * rows), squeeze=False)
    for ax, name in zip(axes.flat, names):
        for label, m in metrics.items():
            if name in m:
                ax.plot(m["step"], m[name], lw=1.2, label=label)
        values = np.concatenate([m[name] for m in metrics.values() if name in m])
        if name == "loss" and np.all(values[np.isfinite(values)] > 0):
            ax.set_yscale("log")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("step", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    if len(metrics) > 1:
        axes.flat[0].legend(fontsize=7)
    return figure_png(fig)


def action_histograms(demos: np.ndarray | None, rollouts: np.ndarray, choices: int | None) -> bytes:
    """Per action dimension, the policy's executed actions over the demonstrations' (density); discrete
    actions as the share of each choice."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rollouts = rollouts.reshape(len(rollouts), -1)
    dims = 1 if choices else rollouts.shape[1]
    fig, axes = plt.subplots(1, dims, figsize=(3.2 * dims, 2.6), squeeze=False)
    for d, ax in enumerate(axes[0]):
        if choices:
            x = np.arange(choices)
            for offset, (label, a, color) in enumerate((("demos", demos, "0.6"), ("policy", rollouts, "tab:blue"))):
                if a is not None and len(a):
                    share = np.bincount(a.reshape(-1).astype(int), minlength=choices)[:choices] / a.size
                    ax.bar(x + 0.4 * offset - 0.2, share, width=0.4, color=color, label=label)
            ax.set_xticks(x)
            ax.set_xlabel("action", fontsize=8)
        else:
            data = [rollouts[:, d]] + ([demos.reshape(len(demos), -1)[:, d]] if demos is not None and len(demos) else [])
            lo, hi = min(float(np.min(a)) for a in data), max(float(np.max(a)) for a in data)
            bins = np.linspace(lo, hi if hi > lo else lo + 1, 41)
            if demos is not None and len(demos):
                ax.hist(data[1], bins=bins, density=True, color="0.6", alpha=0.6, label="demos")
            ax.hist(data[0], bins=bins, density=True, histtype="step", lw=1.5, color="tab:blue", label="policy")
            ax.set_xlabel(f"action[{d}]", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0][0].legend(fontsize=7)
    return figure_png(fig)


def episode_gifs(results: Sequence[EpisodeResult], fps: float) -> str:
    out = []
    for r in results:
        if not r.frames:
            continue
        data, stride = gif_bytes(r.frames, fps)
        outcome = "success" if r.success else "failure"
        speed = f", {stride}x speed" if stride > 1 else ""
        out.append(img(data_uri(data, "image/gif"), f"episode seed {r.seed}",
                       f"seed {r.seed}: {outcome}, return {r.total_return:.2f}, {r.length} steps{speed}"))
    return "".join(out)


def report_run(run: str | Path, *, episodes: int = 10, seed: int = 1000, videos: int = 2, failed_videos: int = 3,
               env: str | None = None, env_kwargs: dict[str, Any] | None = None) -> str:
    """The HTML page of run directory ``run`` (see the module docstring); ``episodes=0`` leaves out the
    evaluation. ``env`` (default: the training env, under its demos' options plus ``env_kwargs``)."""
    from ilkit.data import Dataset
    from ilkit.envs.registry import env_spec, make_env
    from ilkit.eval.evaluate import evaluate_expert, evaluate_policy
    from ilkit.policies import load_policy
    from ilkit.policies.checkpoint import read_config

    run = Path(run)
    if (run / "dagger.json").is_file() and not (run / "config.json").is_file():
        raise IlkitError(f"run {run}: a DAgger run; report a round's policy (a directory with config.json) instead")
    if episodes < 0 or videos < 0 or failed_videos < 0:
        raise IlkitError(f"--episodes, --videos and --failed-videos must be >= 0, got {episodes}, {videos}, {failed_videos}")
    cfg = read_config(run)
    trained_on = cfg.get("dataset") or {}
    head = (cfg.get("policy") or {}).get("head", "?")
    sections: list[tuple[str, str]] = []

    settings = read_json_object(run / "train.json", f"run {run}: train.json") if (run / "train.json").is_file() else None
    shown = settings if settings is not None else {k: v for k, v in cfg.items() if k not in ("normalizer",)}
    label = "train.json (the resolved settings)" if settings is not None else "config.json (no train.json: not made by ilkit train)"
    sections.append(("Config", f"<details><summary>{html.escape(label)}</summary>{pre_json(shown)}</details>"))

    members = (cfg.get("ensemble") or {}).get("members") or []
    sources = {m: run / m / "metrics.csv" for m in members} if members else {"run": run / "metrics.csv"}
    metrics = {label: read_metrics(p) for label, p in sources.items() if p.is_file()}
    metrics = {k: m for k, m in metrics.items() if "step" in m and len(m["step"])}
    sections.append(("Learning curves", img(data_uri(learning_curves(metrics), "image/png"), "learning curves")
                     if metrics else note(f"no metrics.csv in {run}")))

    demos_actions, choices = None, None
    ds_path = trained_on.get("path")
    if ds_path and (Path(ds_path) / "meta" / "info.json").is_file():
        ds = Dataset(ds_path)
        summary = {k: v for k, v in ds.summary().items() if k != "problems"}
        body = table([{"field": k, "value": v} for k, v in summary.items()])
        demos_actions, choices = ds.load_steps().action, ds.info.action.choices
    elif trained_on:
        body = note(f"no dataset at {ds_path} (a relative path is from where the run was trained); "
                    f"what the checkpoint recorded about it:") + pre_json(
            {k: v for k, v in trained_on.items() if k != "features"})
    else:
        body = note("the checkpoint records no dataset")
    sections.append(("Dataset", body))

    if episodes:
        env_name = env or trained_on.get("env_id")
        if env_name is None:
            raise IlkitError(f"run {run}: no training env recorded; pass --env ENV")
        kwargs = {**((trained_on.get("env_kwargs") or {}) if env is None else {}), **(env_kwargs or {})}
        probe = make_env(env_name, **kwargs)
        renders = "rgb_array" in (probe.metadata.get("render_modes") or [])
        fps = float(probe.metadata.get("render_fps") or 10)
        probe.close()
        policy = load_policy(run)
        report, results = evaluate_policy(policy, env_name, episodes, seed=seed, num_envs=1,
                                          render_episodes=episodes if renders else 0, env_kwargs=kwargs)
        rows = [report.to_json()]
        if env_spec(env_name).expert is not None:
            rows.append(evaluate_expert(env_name, episodes, seed=seed, num_envs=1, env_kwargs=kwargs)[0].to_json())
        cols = ["agent", "episodes", "success_rate", "mean_return", "std_return", "mean_length"]
        cols += [c for c in ("collision_rate", "final_coverage", "left_fraction", "right_fraction", "execute", "ms_per_step")
                 if any(r.get(c) is not None for r in rows)]
        sections.append(("Evaluation", note(f"{env_name}{' ' + json.dumps(kwargs) if kwargs else ''}, {episodes} episodes, "
                                            f"seeds {seed}..{seed + episodes - 1}, the expert on the same seeds") + table(rows, cols)))
        no_frames = note(f"env {env_name!r} draws no frames (render_mode rgb_array): no videos")
        sections.append(("Rollouts", episode_gifs(results[:videos], fps) if renders else no_frames))
        executed = np.concatenate([np.asarray(r.actions).reshape(r.length, -1) for r in results if r.length])
        sections.append(("Action distribution", note("every executed action of the evaluation episodes (policy) and every "
                                                     "recorded action of the dataset (demos)") +
                         img(data_uri(action_histograms(demos_actions, executed, choices), "image/png"), "action distribution")))
        failed = [r for r in results if not r.success]
        if failed:
            seeds = ", ".join(str(r.seed) for r in failed)
            body = (f'<p class="fail">{len(failed)} of {len(results)} episodes failed: seeds {seeds}</p>'
                    + (episode_gifs(failed[:failed_videos], fps) if renders else no_frames)
                    + note(f"ilkit eval {run} --seed S --episodes 1 --video S.gif replays seed S"))
        else:
            body = f'<p class="ok">every one of the {len(results)} episodes succeeded</p>'
        sections.append(("Failed seeds", body))
    return page(f"ilkit report: {run} ({head})", sections)


# ---- a benchmark's results -------------------------------------------------------------------------------
def success_chart(rows: Sequence[dict[str, Any]], label_keys: Sequence[str]) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [" / ".join(str(r[k]) for k in label_keys if r.get(k) is not None) or str(i) for i, r in enumerate(rows)]
    values = [float(r["success_rate"]) if r.get("success_rate") is not None else np.nan for r in rows]
    fig, ax = plt.subplots(figsize=(max(4.0, 0.45 * len(rows) + 1.5), 3.0))
    ax.bar(range(len(rows)), values, color="tab:blue")
    ax.set_xticks(range(len(rows)), labels, rotation=45, ha="right", fontsize=7)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate", fontsize=8)
    return figure_png(fig)


def read_results(path: Path) -> dict[str, Any]:
    """A results JSON object, or the output of a ``--json`` command (lines, the last one the object)."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise IlkitError(f"bench results {path}: not UTF-8 text") from None
    lines = [line for line in text.splitlines() if line.strip()]
    for candidate in (text, lines[-1] if lines else ""):
        try:
            obj = json.loads(candidate)
        except json.JSONDecodeError:
            continue
        if isinstance(obj, dict):
            return obj
    raise IlkitError(f"bench results {path}: not a JSON object (nor --json output whose last line is one)")


def report_bench(path: str | Path) -> str:
    """The HTML page of a bench results JSON (see the module docstring)."""
    path = Path(path)
    obj = read_results(path)
    rows = obj.get("rows")
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise IlkitError(f"bench results {path}: 'rows' must be a list of objects (the output of ilkit bench ... --json)")
    name = obj.get("bench", path.stem)
    sections: list[tuple[str, str]] = []
    if obj.get("config") is not None:
        sections.append(("Config", f"<details><summary>config</summary>{pre_json(obj['config'])}</details>"))
    sections.append(("Results", (note("partial: the bench was stopped before its last row") if obj.get("partial") else "")
                     + (table(rows) if rows else note("no rows"))))
    if isinstance(obj.get("targets"), list) and obj["targets"]:
        sections.append(("Targets", table([t for t in obj["targets"] if isinstance(t, dict)])))
    if any(r.get("success_rate") is not None for r in rows):
        keys = [k for k in ("condition", "policy", "agent", "head", "env", "interface") if any(k in r for r in rows)]
        sections.append(("Success rate", img(data_uri(success_chart(rows, keys), "image/png"), "success rate per row")))
    named = dict(obj["figures"]) if isinstance(obj.get("figures"), dict) else {}
    if isinstance(obj.get("plot"), str):
        named["plot"] = obj["plot"]
    figures = []
    for label, where in named.items():
        found = next((p for p in (Path(str(where)), path.parent / str(where), path.parent / Path(str(where)).name) if p.is_file()), None)
        if found is None:
            figures.append(note(f"{label}: {where} not found"))
        elif found.suffix.lower() not in (".png", ".gif", ".svg"):
            figures.append(note(f"{label}: {where} is not a PNG, GIF or SVG"))
        else:
            mime = {".png": "image/png", ".gif": "image/gif", ".svg": "image/svg+xml"}[found.suffix.lower()]
            figures.append(img(data_uri(found.read_bytes(), mime), label, f"{label}: {found.name}"))
    if figures:
        sections.append(("Figures", "".join(figures)))
    return page(f"ilkit report: bench {name} ({path})", sections)


def write_report(path: str | Path, out: str | Path | None = None, **run_options: Any) -> Path:
    """Writes the page of ``path`` (a run directory or a bench JSON) to ``out`` (default: RUN/report.html, or
    the JSON's name with .html) and returns where."""
    path = Path(path)
    if not (path.is_dir() or (path.is_file() and path.suffix == ".json")):
        raise IlkitError(f"{path}: give a run directory (from ilkit train) or a bench results .json file"
                         + ("" if path.exists() else " (no such file or directory)"))
    target = Path(out) if out is not None else path / "report.html" if path.is_dir() else path.with_suffix(".html")
    if target.suffix.lower() not in (".html", ".htm"):
        raise IlkitError(f"--out {target}: use a .html path")
    text = report_run(path, **run_options) if path.is_dir() else report_bench(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(target)
    return target
