"""The dataset side of the ``ilkit`` command line: ``collect`` (scripted experts), ``record`` (people),
``info``, ``replay`` and ``edit``. ``ilkit.cli`` registers these functions as commands; each turns bad
input into one line, as every ``ilkit`` command does.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ilkit.cli_common import ConfigFile, EnvKwargs, JsonOut, SetItems, resolve
from ilkit.cli_common import out as _out
from ilkit.errors import IlkitError


def collect(
    env: str = typer.Argument(..., help="ENV name: fork, fork-discrete, metaworld/<task>, lunarlander, ... or a Gymnasium id."),
    out: Path = typer.Option(..., "--out", help="Dataset directory (created, or appended to if it exists)."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Episodes to keep (default 50)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="First env seed; episode i uses seed+i (default 0)."),
    num_envs: Optional[int] = typer.Option(None, "--num-envs", help="Envs run in parallel, one process each (default 1: in this process)."),
    resume: bool = typer.Option(False, "--resume", help="Continue a killed collect: bring the dataset at --out up to --episodes "
                                "in all, on the seeds after the highest it holds."),
    env_kwargs: Optional[list[str]] = EnvKwargs,
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Record expert demonstrations into a crash-safe dataset (settings: ilkit.collect.CollectConfig)."""
    from ilkit.collect.recorder import CollectConfig, collect as run_collect, ensure_demos
    from ilkit.envs.registry import parse_env_kwargs

    cfg = resolve(CollectConfig, config, sets, {"env": env, "episodes": episodes, "seed": seed, "num_envs": num_envs,
                                                "env_kwargs": parse_env_kwargs(env_kwargs) or None})
    if cfg.num_envs < 1:
        raise IlkitError(f"--num-envs must be >= 1, got {cfg.num_envs}")
    if resume:
        from ilkit.data import Dataset

        before = len(Dataset(out)) if (out / "meta" / "info.json").is_file() else 0
        ds = ensure_demos(cfg.env, out, cfg.episodes, seed=cfg.seed, env_kwargs=cfg.env_kwargs, expert=cfg.expert, keep=cfg.keep,
                          num_envs=cfg.num_envs, parallel=cfg.num_envs > 1, action_noise=cfg.action_noise)
        obj = {"dataset": str(out), "kept": len(ds) - before, "episodes": len(ds)}
        _out(obj, json_out, f"collected {len(ds) - before} more episodes into {out} (it holds {len(ds)})")
        return
    rep = run_collect(cfg.env, out, cfg.episodes, seed=cfg.seed, expert=cfg.expert, keep=cfg.keep, env_kwargs=cfg.env_kwargs,
                      num_envs=cfg.num_envs, parallel=cfg.num_envs > 1, action_noise=cfg.action_noise)
    obj = {"dataset": str(rep.dataset), "kept": rep.kept, "attempts": rep.attempts, "successes": rep.successes}
    _out(obj, json_out, f"collected {rep.kept} episodes into {rep.dataset} ({rep.attempts} attempts, {rep.successes} successful)")


def record(
    env: str = typer.Argument(..., help="ENV name: fork, fork-discrete, pusht, lunarlander, metaworld/<task>, ..."),
    out: Optional[Path] = typer.Option(None, "--out", help="Dataset directory (created; with --resume, appended to)."),
    mode: Optional[str] = typer.Option(None, "--mode", help="teleop, kinesthetic (drag the agent) or puppet (lead a ghost it follows)."),
    device: Optional[str] = typer.Option(None, "--device", help="keyboard, mouse or gamepad."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Episodes to save (default 10; with --resume: that many more)."),
    operator: Optional[str] = typer.Option(None, "--operator", help="Who records (kept with every episode)."),
    fps: Optional[float] = typer.Option(None, "--fps", help="Control steps a second (default: the env's rate, at most 30)."),
    resume: bool = typer.Option(False, "--resume", help="Append to the dataset at --out; seeds go on from its episode count."),
    keys: bool = typer.Option(False, "--keys", help="Print the key table (with --json: {\"keys\": {...}}) and exit."),
    screenshot: Optional[Path] = typer.Option(None, "--screenshot", help="Save the window as a PNG after its first frames."),
    ui: Optional[str] = typer.Option(None, "--ui", help="window (pygame, default) or web (a local web page; prints its URL; --set port=8765, --set host=127.0.0.1: any other address needs the printed token)."),
    env_kwargs: Optional[list[str]] = EnvKwargs,
    config: Optional[Path] = ConfigFile,
    sets: Optional[list[str]] = SetItems,
    json_out: bool = JsonOut,
) -> None:
    """Record demonstrations by hand in a window or a browser: teleop, kinesthetic or puppet (settings: ilkit.collect.record.RecordConfig)."""
    from ilkit.collect.record import DEFAULT_HOST, DEFAULT_PORT, RecordConfig, key_table_for, record as run_record
    from ilkit.envs.registry import parse_env_kwargs

    cfg = resolve(RecordConfig, config, sets, {"env": env, "mode": mode, "device": device, "episodes": episodes, "operator": operator,
                                               "fps": fps, "resume": resume or None, "env_kwargs": parse_env_kwargs(env_kwargs) or None,
                                               "ui": ui})
    if cfg.ui != "web" and (cfg.port != DEFAULT_PORT or cfg.host != DEFAULT_HOST):
        raise IlkitError("port and host set where the web page is served: add --ui web")
    if keys:
        table = key_table_for(cfg.env, cfg.device, cfg.mode, env_kwargs=cfg.env_kwargs)
        obj: dict = {"keys": table.to_json()}
        lines = table.lines()
        if cfg.device == "gamepad":  # which pads pygame sees now (none: recording would stop with a one-line error)
            from ilkit.collect.devices import list_gamepads

            obj["gamepads"] = list_gamepads()
            lines.append(f"gamepads: {', '.join(obj['gamepads']) or 'none connected'}")
        _out(obj, json_out, "\n".join(lines))
        return
    if out is None:
        raise IlkitError("give --out DIR (the dataset to record into), or --keys to print the key table")
    rep = run_record(cfg, out, screenshot=screenshot)
    obj = {"dataset": str(rep.dataset), "saved": rep.saved, "discarded": rep.discarded, "episodes": rep.episodes_in_dataset,
           "control_fps": rep.control_fps, "display_fps": rep.display_fps, "message": rep.message}
    _out(obj, json_out, f"saved {rep.saved} episodes into {rep.dataset} (it holds {rep.episodes_in_dataset}; {rep.discarded} discarded; "
                        f"{rep.control_fps:.1f} control fps, {rep.display_fps:.1f} display fps){': ' + rep.message if rep.message else ''}")


def info(
    dataset: Path = typer.Argument(..., help="Dataset directory."),
    verify: bool = typer.Option(False, "--verify", help="Also read every episode's parquet file and check it "
                                "against the metadata (rows, columns, shapes, dtypes, finite values)."),
    json_out: bool = JsonOut,
) -> None:
    """Summarize a dataset: episodes, steps, sources, interfaces, success."""
    from ilkit.data import Dataset

    ds = Dataset(dataset)
    s = ds.summary()
    if verify:
        for _ in ds.iter_episodes():  # each load validates; the first bad episode is a one-line error
            pass
        s["verified_episodes"] = len(ds)
    lines = [f"{k}: {v}" for k, v in s.items() if k != "problems"]
    lines += [f"problem: {p}" for p in s["problems"]]
    _out(s, json_out, "\n".join(lines))


def replay(
    dataset: Path = typer.Argument(..., help="Dataset directory."),
    episode: int = typer.Option(..., "--episode", help="Episode index to replay."),
    video: Optional[Path] = typer.Option(None, "--video", help="Save the replayed frames as .mp4 or .gif."),
    json_out: bool = JsonOut,
) -> None:
    """Replay an episode's actions from its seed and report where the states diverge from the recording."""
    from ilkit.eval.replay import replay_episode

    rep = replay_episode(dataset, episode, video=video)
    head = f"episode {rep.episode} (seed {rep.seed})"
    if not rep.replayable:
        text = f"{head}: not replayable: {rep.reason}"
    else:
        where = ("no divergence" if rep.first_divergence is None else
                 f"diverges at step {rep.first_divergence} (obs dims {', '.join(map(str, rep.divergence_dims))})")
        text = (f"{head}: replayed {rep.steps_replayed} of {rep.steps_recorded} steps, {where}, max |diff| {rep.max_abs_diff:.3g}; "
                f"success recorded {rep.recorded_success}, replayed {rep.replayed_success}; env ended {rep.env_end}")
        text += f"\nvideo: {rep.video}" if rep.video else ""
    _out(rep.to_json(), json_out, text)


def edit(
    dataset: Path = typer.Argument(..., help="Dataset directory."),
    delete_episodes: str = typer.Option(..., "--delete-episodes", help="Episode indices to delete, e.g. 3,7; the rest are "
                                        "renumbered from 0. Any wrong index deletes nothing."),
    json_out: bool = JsonOut,
) -> None:
    """Delete episodes from a dataset crash-safely (an edited copy is built, checked, then swapped in)."""
    from ilkit.cli_common import parse_list
    from ilkit.data.edit import delete_episodes as run_delete

    rep = run_delete(dataset, parse_list(delete_episodes, int, "--delete-episodes"))
    deleted, left = ("episode" if count == 1 else "episodes" for count in (len(rep.deleted), rep.kept))
    _out(rep.to_json(), json_out, f"deleted {deleted} {', '.join(map(str, rep.deleted))} from {rep.path}: {rep.kept} {left} "
                                  f"({rep.steps_after} of {rep.steps_before} steps) left, renumbered from 0")
