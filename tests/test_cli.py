"""End-to-end smoke runs of every command through a subprocess, on tiny data."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ILKIT = [sys.executable, "-m", "ilkit.cli"]


def ilkit(*args: str, ok: bool = True) -> subprocess.CompletedProcess:
    proc = subprocess.run([*ILKIT, *args], capture_output=True, text=True, timeout=600)
    if ok:
        assert proc.returncode == 0, proc.stderr
    return proc


def last_json(proc: subprocess.CompletedProcess) -> dict:
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_collect_info_train_eval(tmp_path):
    data, run = tmp_path / "demos", tmp_path / "run"
    out = last_json(ilkit("collect", "fork", "--expert", "scripted", "--episodes", "4", "--out", str(data), "--seed", "1", "--json"))
    assert out["kept"] == 4
    info = last_json(ilkit("info", str(data), "--json"))
    assert info["episodes"] == 4 and info["sources"] == {"expert": 4} and info["interfaces"] == {"scripted": 4}
    assert "episodes: 4" in ilkit("info", str(data)).stdout
    tr = last_json(ilkit("train", str(data), "--policy", "mse", "--out", str(run), "--steps", "30", "--batch-size", "32",
                         "--chunk", "2", "--seed", "0", "--hidden", "32", "--depth", "1", "--json"))
    assert tr["steps"] == 30 and (run / "model.safetensors").is_file() and (run / "config.json").is_file()
    video, plot = tmp_path / "ep.gif", tmp_path / "traj.png"
    ev = last_json(ilkit("eval", str(run), "--episodes", "3", "--seed", "5", "--video", str(video), "--video-episodes", "1",
                         "--plot", str(plot), "--json"))
    for key in ("success_rate", "mean_return", "mean_length", "episodes", "collision_rate"):
        assert key in ev
    assert ev["episodes"] == 3 and video.stat().st_size > 0 and plot.stat().st_size > 0
    lost = ev["failed_seeds"]  # exactly the lost episodes of seeds 5-7
    assert len(lost) == round((1 - ev["success_rate"]) * 3) and set(lost) <= {5, 6, 7} and lost == sorted(lost)
    ex = last_json(ilkit("eval", "--expert", "scripted", "--env", "fork", "--episodes", "3", "--seed", "5", "--json"))
    assert ex["success_rate"] == 1.0 and ex["agent"] == "expert:scripted"


def test_train_obs_dims_and_eval_under_the_demos_env_kwargs(tmp_path):
    data, run = tmp_path / "demos", tmp_path / "run"
    ilkit("collect", "track", "--episodes", "2", "--out", str(data), "--env-kwargs", "horizon=15")
    ilkit("train", str(data), "--out", str(run), "--steps", "5", "--hidden", "8", "--depth", "1", "--obs-dims", "1")
    ev = last_json(ilkit("eval", str(run), "--episodes", "2", "--json"))
    assert ev["mean_length"] == 15, "eval runs the env the demos were collected in (horizon=15), not its default"
    more = last_json(ilkit("eval", str(run), "--episodes", "2", "--env-kwargs", "noise=0.0", "--json"))
    assert more["mean_length"] == 15, "--env-kwargs adds to the recorded options"
    bad = ilkit("train", str(data), "--out", str(tmp_path / "r2"), "--steps", "5", "--obs-dims", "0:3", ok=False)
    assert bad.returncode == 2 and "obs_dims [0, 1, 2]" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["info", "/nonexistent/x"], "no such directory"),
        (["collect", "nope", "--out", "/nonexistent/x", "--episodes", "1"], "unknown env 'nope'"),
        (["train", "/nonexistent/x", "--policy", "mse", "--out", "/nonexistent/r"], "no such directory"),
        (["train", "/nonexistent/x", "--policy", "wat", "--out", "/nonexistent/r"], "unknown policy 'wat'"),
        (["eval", "/nonexistent/run", "--episodes", "1"], "run /nonexistent/run: no such directory"),
        (["eval", "--expert", "scripted", "--episodes", "1"], "--expert needs --env"),
        (["eval", "--expert", "scripted", "--env", "fork", "--episodes", "1", "--execute", "bogus"], "--execute applies to policies"),
        (["collect", "fork", "--out", "/nonexistent/x", "--episodes", "1", "--action-noise", "-1"], "--action-noise must be in [0, 10]"),
        (["train", "/nonexistent/x", "--policy", "mse", "--out", "/nonexistent/r", "--obs-noise", "-1"], "obs_noise must be >= 0"),
        (["bench", "compounding", "--noise", "-0.5"], "noise must be >= 0"),
        (["train", "/nonexistent/x", "--policy", "ar", "--out", "/nonexistent/r", "--head-kwargs", "bins"], "--head-kwargs 'bins': expected key=value"),
        (["bench", "multimodal", "--heads", "ar", "--head-kwargs", "ar:bins"], "expected HEAD:key=value"),
        (["bench", "dagger", "--envs", "fork", "--per-round", "0"], "per_round and eval_episodes >= 1"),
        (["train", "/nonexistent/x", "--policy", "mse", "--out", "/nonexistent/r", "--ensemble", "0"], "ensemble.members must be >= 1"),
        (["train", "/nonexistent/x", "--policy", "mse", "--out", "/nonexistent/r", "--ensemble", "2", "--ensemble-combine", "median"], "use mean or mixture"),
        (["bench", "suite", "--tasks", "fork", "--ensemble", "0"], "ensemble must be >= 1"),
        (["bench", "suite", "--tasks", "fork", "--metaworld-obs", "wat"], "--metaworld-obs must be one of full, relative"),
        (["bench", "dagger", "--envs", "fork", "--metaworld-obs", "wat"], "--metaworld-obs must be one of full, relative"),
        (["bench", "dagger", "--envs", "fork", "--methods", "dagger,bc"], "--methods dagger,bc: choose from dagger, hg-dagger"),
        (["bench", "dagger", "--envs", "fork", "--rollout-steps", "0"], "rollout_steps must be >= 1"),
        (["bench", "dagger", "--envs", "fork", "--workdir", str(Path(__file__).parent)], "is not a new or empty folder"),
        (["bench", "dagger", "--envs", "fork", "--resume"], "--resume needs --workdir DIR"),
        (["bench", "dagger", "--envs", "fork", "--resume", "--workdir", str(Path(__file__).parent)], "holds no bench.json"),
        (["bench", "dagger", "--envs", "fork", "--beta", "linear:0"], "beta 'linear:0'"),
        (["dagger", "fork", "--out", "/tmp/never-made", "--rollout-steps", "0"], "rollout_steps must be >= 1"),
        (["dagger", "fork", "--out", "/tmp/never-made", "--train-seeds", "0"], "train_seeds and num_envs must be >= 1"),
        (["bench", "dagger", "--envs", "fork", "--train-seeds", "0"], "train_seeds and num_envs must be >= 1"),
        (["dagger", "fork", "--out", "/tmp/never-made", "--gate", "auto", "--risk", "often"], "gate.risk 'often': use env or none"),
        (["bench", "dagger", "--envs", "fork", "--risk", "often"], "gate.risk 'often': use env or none"),
        (["dagger", "fork", "--out", "/tmp/never-made", "--gate", "auto", "--gate-window", "0"], "gate.recover_steps and gate.window must be >= 1"),
        (["bench", "dagger", "--envs", "fork", "--gate-window", "0"], "gate.recover_steps and gate.window must be >= 1"),
        (["bench", "dagger", "--envs", "fork", "--recover-steps", "0"], "gate.recover_steps and gate.window must be >= 1"),
        (["bench", "dagger", "--envs", "fork", "--samplers", "uniform,mixed"], "--sampler 'mixed': use uniform"),
        (["train", "/nonexistent/x", "--policy", "mse", "--out", "/nonexistent/r", "--obs-dims", "0,a"], "--obs-dims '0,a': 'a' is not"),
        (["train", "/nonexistent/x", "--out", "/nonexistent/r", "--lr", "nan"], "train.lr = nan is not a number"),
        (["eval", "--expert", "scripted", "--env", "fork", "--episodes", "1", "--plot", "/nonexistent/p.txt"], "use a file ending in .png"),
        (["eval", "--expert", "scripted", "--env", "fork", "--episodes", "1", "--video", "/nonexistent/v.gif", "--video-episodes", "-1"],
         "video_episodes must be >= 1"),
        (["collect", "fork", "--out", "/nonexistent/x", "--episodes", "1", "--env-kwargs", "perturb=2"], "bad --env-kwargs {'perturb': 2}"),
        (["demo", "--out", "/nonexistent/d", "--demos", "0"], "error: --demos 0"),
        (["demo", "--out", "/nonexistent/d", "--episodes", "0"], "error: --episodes 0"),
        (["bench", "compounding", "--horizons", "0,10"], "need at least two different horizons >= 1"),
        (["bench", "compounding", "--plot", "/nonexistent/c.txt"], "use a file ending in .png"),
        (["bench", "chunking", "--perturb", ""], "perturb: give at least one level"),
        (["bench", "dagger", "--quick", "--envs", "fork", "--policy", "bogus"], "unknown policy 'bogus'"),
        (["bench", "dagger", "--quick", "--envs", "fork", "--chunk", "0"], "policy.chunk must be >= 1"),
        (["bench", "multimodal", "--out", "/nonexistent/m", "--chunk", "0"], "chunk must be >= 1"),
        (["bench", "multimodal", "--out", "/nonexistent/m", "--head-kwargs", "mdn:components=0"], "components=0 is invalid"),
        (["bench", "chunking", "--out", "/nonexistent/c", "--hidden", "0"], "hidden must be >= 1"),
        (["bench", "suite", "--out", "/nonexistent/s", "--tasks", "lunarlander", "--discrete-policy", "mse"], "needs continuous actions"),
        (["bench", "suite", "--out", "/nonexistent/s", "--tasks", "CartPole-v1"], "task 'CartPole-v1' has no scripted expert"),
        (["bench", "suite", "--out", "/nonexistent/s", "--tasks", "fork", "--execute", "bogus"], "unknown executor"),
        (["dagger", "fork", "--out", "/tmp/never-made", "--query", "disagreement:0.1"], "needs train_seeds >= 2"),
        (["bench", "dagger", "--envs", "fork", "--query", "disagreement:0.1"], "needs train_seeds >= 2"),
        (["bench", "dagger", "--envs", "fork", "--query", "some"], "query 'some': use all, disagreement:Q or novelty:R"),
        (["dagger", "fork", "--out", "/tmp/never-made", "--policy", "nope"], "unknown policy 'nope'"),
        (["dagger", "fork", "--out", "/tmp/never-made", "--policy", "categorical"], "needs discrete actions"),
        (["dagger", "fork", "--out", "/tmp/never-made", "--execute", "bogus"], "unknown executor 'bogus'"),
        (["dagger", "fork", "--out", "/tmp/never-made", "--data", "/nonexistent/d"], "dataset /nonexistent/d: no such directory"),
    ],
)
def test_bad_input_is_one_line_exit_2(args, message):
    proc = ilkit(*args, ok=False)
    assert proc.returncode == 2, proc.stderr
    # an old flag's deprecation note is a line of its own ("ilkit: warning: ..."); the error is still one line
    lines = [x for x in proc.stderr.strip().splitlines() if not x.startswith("ilkit: warning: ")]
    command = " ".join(["ilkit", *args[: 2 if args[0] == "bench" else 1]])
    assert len(lines) == 1 and lines[0].startswith(f"{command}: error:") and message in lines[0]
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("args", "command", "message"),
    [
        (["train", "--bogus"], "ilkit train", "No such option: --bogus"),
        (["info"], "ilkit info", "Missing argument 'dataset'."),
        (["bench", "dagger", "--repeats", "abc"], "ilkit bench dagger", "Invalid value for '--repeats'"),
    ],
)
def test_a_usage_error_is_one_line_naming_the_command(args, command, message):
    proc = ilkit(*args, ok=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{command}: error: {message}") and lines[0].endswith(f"(see '{command} --help')")


def test_a_bare_group_prints_its_help_and_help_exits_0():
    proc = ilkit("bench", ok=False)
    assert proc.returncode == 2 and "Usage: ilkit bench" in proc.stdout and "dagger" in proc.stdout and not proc.stderr
    assert "Usage: ilkit train" in ilkit("train", "--help").stdout


def test_an_unforeseen_error_is_one_line_exit_1_and_ilkit_traceback_shows_it(monkeypatch, capsys):
    from ilkit import cli

    def boom(**_):
        raise ValueError("boom\nsecond line")

    monkeypatch.setattr(cli, "app", boom)
    monkeypatch.delenv("ILKIT_TRACEBACK", raising=False)
    with pytest.raises(SystemExit) as e:
        cli.main()
    assert e.value.code == 1
    assert capsys.readouterr().err.strip().splitlines() == [
        "ilkit: internal error: ValueError: boom (rerun with ILKIT_TRACEBACK=1 for the traceback)"]
    monkeypatch.setenv("ILKIT_TRACEBACK", "1")
    with pytest.raises(ValueError, match="boom"):
        cli.main()


def test_info_verify_reads_every_episode(tmp_path):
    data = tmp_path / "d"
    ilkit("collect", "fork", "--episodes", "2", "--out", str(data))
    assert last_json(ilkit("info", str(data), "--verify", "--json"))["verified_episodes"] == 2
    (data / "data" / "episode_000001.parquet").write_bytes(b"PAR1 not a parquet file")
    assert "verified_episodes" not in last_json(ilkit("info", str(data), "--json"))  # metadata alone looks fine
    proc = ilkit("info", str(data), "--verify", ok=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()] and "episode 1: cannot read data/episode_000001.parquet" in proc.stderr


def test_train_refuses_an_out_that_holds_files(tmp_path):
    data = tmp_path / "d"
    ilkit("collect", "fork", "--episodes", "1", "--out", str(data))
    ilkit("train", str(data), "--out", str(tmp_path / "run"), "--steps", "2", "--hidden", "8", "--depth", "1")
    for out in (tmp_path / "run", data):  # a second run over the first, or a checkpoint inside the dataset
        proc = ilkit("train", str(data), "--out", str(out), "--steps", "2", ok=False)
        assert proc.returncode == 2 and "already exists and is not empty" in proc.stderr
    (tmp_path / "empty").mkdir()
    ilkit("train", str(data), "--out", str(tmp_path / "empty"), "--steps", "2", "--hidden", "8", "--depth", "1")


def test_corrupt_dataset_is_one_line(tmp_path):
    data = tmp_path / "d"
    ilkit("collect", "fork", "--episodes", "2", "--out", str(data))
    (data / "meta" / "info.json").write_text("{not json")
    proc = ilkit("info", str(data), ok=False)
    assert proc.returncode == 2 and "meta/info.json is not valid JSON" in proc.stderr


def test_demo_runs_small(tmp_path):
    out = last_json(ilkit("demo", "--out", str(tmp_path / "demo"), "--demos", "6", "--steps", "20", "--episodes", "4", "--json"))
    agents = [r["agent"] for r in out["rows"]]
    assert agents[0] == "expert" and "bc-mse" in agents
    assert (tmp_path / "demo" / "rollouts.png").is_file()
    assert len(agents) == 3 and (tmp_path / "demo" / "histograms.png").is_file()  # mse vs the expressive head


def test_dagger_run_resume_and_human_gate(tmp_path):
    run = tmp_path / "dg"
    common = ["--steps", "20", "--batch-size", "32", "--hidden", "16", "--depth", "1", "--eval-episodes", "2", "--env-kwargs", "horizon=15"]
    out = last_json(ilkit("dagger", "track", "--expert", "scripted", "--policy", "mse", "--rounds", "1", "--out", str(run), "--demos", "2",
                          "--episodes-per-round", "2", "--beta", "linear:2", "--sampler", "balanced:0.5", "--rollout-steps", "10",
                          "--json", *common))
    assert [r["round"] for r in out["rounds"]] == [0, 1] and out["rounds"][1]["beta"] == 0.5
    assert out["rounds"][1]["rollout_steps"] == 20  # 2 rollouts cut at 10 of the horizon's 15
    other = ilkit("dagger", "--resume", str(run), "--rounds", "2", "--policy", "mdn", "--steps", "5", ok=False)
    assert other.returncode == 2 and "drop --policy, --set (only --rounds may change)" in other.stderr
    more = last_json(ilkit("dagger", "--resume", str(run), "--rounds", "2", "--json"))
    assert [r["round"] for r in more["rounds"]] == [0, 1, 2]
    again = ilkit("dagger", "track", "--rounds", "1", "--out", str(run), ok=False)
    assert again.returncode == 2 and "--resume" in again.stderr
    human = ilkit("dagger", "fork", "--gate", "human", "--set", "num_envs=2", "--rounds", "1", "--out", str(tmp_path / "h"), ok=False)
    assert human.returncode == 2 and "num_envs must be 1" in human.stderr and len(human.stderr.strip().splitlines()) == 1
    person = ilkit("dagger", "fork", "--gate", "auto", "--device", "mouse", "--out", str(tmp_path / "h"), ok=False)
    assert person.returncode == 2 and "--device set how a person takes over: they need --gate human" in person.stderr
    assert len(person.stderr.strip().splitlines()) == 1 and not (tmp_path / "h").exists()
    bad = ilkit("dagger", "track", "--sampler", "balanced:2", "--rounds", "1", "--out", str(tmp_path / "b"), *common, ok=False)
    assert bad.returncode == 2 and "balanced" in bad.stderr


def test_bench_dagger_quick_prints_rows_and_a_plot(tmp_path):
    out = last_json(ilkit("bench", "dagger", "--quick", "--envs", "fork", "--plot", str(tmp_path / "dagger.png"), "--json"))
    assert out["bench"] == "dagger" and {r["method"] for r in out["rows"]} == {"bc", "dagger", "hg-dagger"}
    assert "targets" not in out and out["config"]["dagger"]["rounds"] == 1  # the curves only; the runs' settings nested
    assert out["plot"] == str(tmp_path / "dagger.png") and (tmp_path / "dagger.png").is_file()


def test_train_and_eval_an_ensemble(tmp_path):
    data, run = tmp_path / "demos", tmp_path / "ens"
    ilkit("collect", "fork", "--episodes", "2", "--out", str(data))
    tr = last_json(ilkit("train", str(data), "--policy", "mse", "--out", str(run), "--steps", "5", "--hidden", "16", "--depth", "1",
                         "--ensemble", "2", "--json"))
    assert tr["ensemble"] == 2 and (run / "member-1" / "model.safetensors").is_file()
    ev = last_json(ilkit("eval", str(run), "--episodes", "2", "--json"))
    assert ev["episodes"] == 2 and ev["agent"] == "policy:mse"


def test_eval_inference_options(tmp_path):
    data, run = tmp_path / "demos", tmp_path / "run"
    ilkit("collect", "fork", "--episodes", "2", "--out", str(data))
    ilkit("train", str(data), "--policy", "flow", "--out", str(run), "--steps", "3", "--batch-size", "16", "--chunk", "2",
          "--hidden", "16", "--depth", "1", "--head-kwargs", "hidden=16", "--head-kwargs", "depth=1")
    ev = last_json(ilkit("eval", str(run), "--episodes", "2", "--inference-steps", "3", "--json"))
    assert ev["episodes"] == 2
    bad = ilkit("eval", str(run), "--episodes", "2", "--deterministic", ok=False)
    assert bad.returncode == 2 and "no mean or mode" in bad.stderr and "Traceback" not in bad.stderr
    ilkit("train", str(data), "--policy", "mdn", "--out", str(tmp_path / "mdn"), "--steps", "3", "--hidden", "16", "--depth", "1")
    assert last_json(ilkit("eval", str(tmp_path / "mdn"), "--episodes", "2", "--deterministic", "--json"))["episodes"] == 2
    bad = ilkit("eval", str(tmp_path / "mdn"), "--episodes", "2", "--inference-steps", "4", ok=False)
    assert bad.returncode == 2 and "no sampling steps" in bad.stderr
    bad = ilkit("eval", str(tmp_path / "mdn"), "--episodes", "2", "--temperature", "0.5", ok=False)
    assert bad.returncode == 2 and "no softmax temperature" in bad.stderr


def test_dagger_human_gate_stop_says_how_to_resume(tmp_path, monkeypatch):
    """In-process (a subprocess has no person to script): the window is a fake that presses Escape at step 5."""
    from typer.testing import CliRunner

    from ilkit.cli import app
    from ilkit.collect.devices import InputState

    class EscapeWindow:
        def __init__(self, title, frame_shape, scale=2.0):
            self.polls, self.closed = 0, False

        def poll(self):
            self.polls += 1
            return InputState(pressed=("Escape",)) if self.polls == 6 else InputState()

        def show(self, frame, lines):
            pass

        def close(self):
            self.closed = True

    monkeypatch.setattr("ilkit.collect.window.Window", EscapeWindow)
    run = tmp_path / "h"
    res = CliRunner().invoke(app, ["dagger", "fork", "--gate", "human", "--fps", "1000", "--rounds", "1", "--demos", "2", "--out", str(run),
                                   "--set", "train.steps=5", "--set", "policy.hidden=8", "--set", "policy.depth=1",
                                   "--set", "eval_episodes=1", "--set", "per_round=1"])
    assert res.exit_code == 0, res.output
    last = res.output.strip().splitlines()[-1]
    assert last == (f"the operator stopped the run: stop key Escape in round 1, rollout 1 of 1 at step 5 (not saved; 0 of the "
                    f"round's rollouts are); ilkit dagger --resume {run} continues")
    assert json.loads((run / "dagger.json").read_text())["num_envs"] == 1  # --gate human: one env unless told otherwise
