import json

import pytest
from typer.testing import CliRunner

from ilkit.algos.bc import TrainConfig
from ilkit.bench.suite import METAWORLD_TASKS, SuiteConfig, run_task
from ilkit.bench.suite_report import targets
from ilkit.cli import app
from ilkit.errors import IlkitError
from ilkit.policies.config import PolicySpec

ROW_KEYS = {"env", "policy", "demos", "success_rate", "mean_return", "expert_success_rate", "expert_mean_return",
            "train_seconds", "eval_episodes"}


def row(env, demos, success=1.0, ret=100.0, expert_ret=100.0, seconds=10.0):
    return {"env": env, "demos": demos, "success_rate": success, "mean_return": ret, "expert_mean_return": expert_ret,
            "return_ratio": ret / expert_ret, "train_seconds": seconds}


def test_targets_pass_fail_and_not_measured():
    good = [row(t, 10, success=0.92) for t in METAWORLD_TASKS]
    assert targets(good)[0]["result"] == "pass"
    assert targets([{**r, "success_rate": 0.85} for r in good])[0]["result"] == "fail"
    assert targets([{**good[0], "train_seconds": 601.0}] + good[1:])[0]["result"] == "fail"  # over 10 minutes
    assert targets(good[:2])[0]["result"].startswith("not measured")  # not all five tasks
    assert targets([row(t, 50) for t in METAWORLD_TASKS])[0]["result"].startswith("not measured")  # the target is at 10 demos
    lunar = targets([row("lunarlander", 50, ret=190.0, expert_ret=200.0)])[0]
    assert lunar["result"] == "pass" and "0.950" in lunar["measured"]
    assert targets([row("lunarlander", 50, ret=189.0, expert_ret=200.0)])[0]["result"] == "fail"
    assert targets([row("lunarlander", 20, ret=200.0, expert_ret=200.0)])[0]["result"].startswith("not measured")


def test_cli_suite_runs_small_and_prints_json_last(tmp_path):
    args = ["bench", "suite", "--tasks", "lunarlander-continuous", "--demos", "2", "--steps", "20", "--episodes", "2",
            "--hidden", "32", "--depth", "1", "--ensemble", "2", "--out", str(tmp_path), "--json"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert out["bench"] == "suite" and len(out["rows"]) == 1 and out["reused"] == []
    r = out["rows"][0]
    assert ROW_KEYS <= set(r) and r["env"] == "lunarlander-continuous" and r["demos"] == 2 and r["eval_episodes"] == 2
    assert r["expert_success_rate"] == 1.0 and r["train_seconds"] > 0 and r["ensemble"] == 2
    assert len(list(tmp_path.glob("lunarlander-continuous/run-*-e2-*/member-*"))) == 2
    assert out["targets"][0]["result"].startswith("not measured")
    assert (tmp_path / "suite.png").stat().st_size > 0 and out["plot"] == str(tmp_path / "suite.png")
    again = CliRunner().invoke(app, args)  # the same settings: the row is read back, nothing runs
    assert again.exit_code == 0, again.output
    out2 = json.loads(again.stdout.strip().splitlines()[-1])
    assert out2["reused"] == ["lunarlander-continuous"] and out2["rows"] == out["rows"]


def test_suite_needs_a_registered_head_for_the_action_type(tmp_path):
    with pytest.raises(IlkitError, match="bench suite: unknown policy 'nope'"):  # the config refuses it, before any task runs
        SuiteConfig(tasks=["lunarlander"], discrete_policy="nope", out=str(tmp_path))
    with pytest.raises(IlkitError, match="policy 'categorical' needs discrete actions, not continuous ones"):
        SuiteConfig(tasks=["lunarlander"], policy=PolicySpec(head="categorical"), out=str(tmp_path))
    assert not (tmp_path / "lunarlander").exists(), "nothing is collected before the check"


def test_metaworld_relative_view_collects_trains_and_evaluates_under_it(tmp_path):
    from ilkit.data import Dataset
    from ilkit.envs.metaworld import RELATIVE_POLICY_DIMS
    from ilkit.policies.checkpoint import read_config

    cfg = SuiteConfig(tasks=["metaworld/reach-v3"], demos=1, train=TrainConfig(steps=5), episodes=1,
                      policy=PolicySpec(hidden=16, depth=1), metaworld_obs="relative", out=str(tmp_path))
    r = run_task("metaworld/reach-v3", cfg)
    assert r["observation"] == "relative" and r["expert_success_rate"] == 1.0
    demos = Dataset(tmp_path / "metaworld-reach-v3" / "demos-obs-relative")
    assert demos.info.obs.shape == (48,) and demos.info.extra["env_kwargs"] == {"obs": "relative"}
    (run,) = (tmp_path / "metaworld-reach-v3").glob("run-*-relative-*")
    saved = read_config(run)
    assert saved["policy"]["obs_dims"] == list(RELATIVE_POLICY_DIMS)
    assert saved["dataset"]["env_kwargs"] == {"obs": "relative"}, "ilkit eval RUN gets the same env"
    with pytest.raises(IlkitError, match="--metaworld-obs must be one of full, relative, got 'abs'"):
        SuiteConfig(metaworld_obs="abs")


# --- the 50 Meta-World tasks, --group, resumption, the group table, the figure --------------------------

from ilkit.bench import metaworld_tasks, suite  # noqa: E402
from ilkit.bench.suite_report import group_table, save_plot  # noqa: E402


def test_the_task_list_is_50_unique_names_in_four_groups_of_28_11_6_5():
    assert len(metaworld_tasks.TASKS) == 50 == len(set(metaworld_tasks.TASKS))
    assert {g: len(t) for g, t in metaworld_tasks.GROUPS.items()} == {"easy": 28, "medium": 11, "hard": 6, "very-hard": 5}
    assert metaworld_tasks.group_of("metaworld/push-v3") == "hard" and metaworld_tasks.group_of("lunarlander") is None
    env_dict = pytest.importorskip("metaworld.env_dict")
    assert {t.removeprefix("metaworld/") for t in metaworld_tasks.TASKS} == set(env_dict.ALL_V3_ENVIRONMENTS)


def test_tasks_all_and_group_select_in_order_each_once():
    assert metaworld_tasks.select(["all"]) == list(metaworld_tasks.TASKS)
    hard = ["metaworld/" + t for t in metaworld_tasks.GROUPS["hard"]]
    assert metaworld_tasks.select(["fork", "metaworld/push-v3"], ["hard"]) == [
        "fork", "metaworld/push-v3", *[t for t in hard if t != "metaworld/push-v3"]]  # push-v3 once, where first named
    assert SuiteConfig(groups=["very-hard"]).task_list() == ["metaworld/" + t for t in metaworld_tasks.GROUPS["very-hard"]]
    assert SuiteConfig().task_list() == suite.DEFAULT_TASKS
    with pytest.raises(IlkitError, match="--group 'expert': unknown Meta-World group; use one of easy, medium, hard, very-hard"):
        SuiteConfig(groups=["expert"])
    with pytest.raises(IlkitError, match="env_kwargs.obs='pixels' and metaworld_obs='relative' both choose"):
        SuiteConfig(env_kwargs={"obs": "pixels"}, metaworld_obs="relative")


def fake_task(calls, fail_at=None):
    """A stand-in for run_task: a row per task without any work; raises KeyboardInterrupt at call ``fail_at``."""
    def run(env, cfg):
        if fail_at is not None and len(calls) == fail_at:
            raise KeyboardInterrupt  # a kill between rows
        calls.append(env)
        return {"env": env, "group": metaworld_tasks.group_of(env), "policy": cfg.policy.head, "demos": cfg.demos,
                "success_rate": 0.9, "expert_success_rate": 1.0, "mean_return": 1.0, "expert_mean_return": 1.0,
                "return_ratio": 1.0, "train_seconds": 2.0, "task_seconds": 3.0, "eval_episodes": cfg.episodes,
                "observation": "full", "recipe": suite.recipe_key(cfg)}
    return run


def test_cli_group_runs_the_groups_tasks_and_rejects_unknown_groups(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(suite, "run_task", fake_task(calls))
    result = CliRunner().invoke(app, ["bench", "suite", "--group", "very-hard,hard", "--out", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    assert calls == ["metaworld/" + t for g in ("very-hard", "hard") for t in metaworld_tasks.GROUPS[g]]
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert [g["group"] for g in out["groups"]] == ["hard", "very-hard", "all"] and out["groups"][-1]["tasks"] == 11
    bad = CliRunner().invoke(app, ["bench", "suite", "--group", "easy,impossible", "--out", str(tmp_path)])
    assert isinstance(bad.exception, IlkitError), bad.output  # ilkit's main prints it as one line, exit 2
    assert str(bad.exception) == "settings: --group 'impossible': unknown Meta-World group; use one of easy, medium, hard, very-hard"


def test_resumption_skips_finished_rows_and_a_kill_between_rows_loses_nothing(tmp_path, monkeypatch):
    cfg = SuiteConfig(groups=["very-hard"], out=str(tmp_path))
    tasks = cfg.task_list()
    calls = []
    monkeypatch.setattr(suite, "run_task", fake_task(calls, fail_at=2))
    with pytest.raises(KeyboardInterrupt):
        suite.run_suite(cfg)
    rows_file = tmp_path / "rows.jsonl"
    assert [json.loads(line)["env"] for line in rows_file.read_text().splitlines()] == tasks[:2]
    with open(rows_file, "a") as f:
        f.write('{"env": "metaworld/stick-pu')  # a kill in the middle of an append tears the last line
    calls.clear()
    monkeypatch.setattr(suite, "run_task", fake_task(calls))
    result, text = suite.run_suite(cfg)
    assert calls == tasks[2:] and result["reused"] == tasks[:2]
    assert [r["env"] for r in result["rows"]] == tasks and "rows.jsonl: 2;" in text
    assert [json.loads(line)["env"] for line in rows_file.read_text().splitlines()] == tasks  # the torn tail is gone
    calls.clear()
    assert suite.run_suite(cfg)[0]["reused"] == tasks and calls == []  # finished: nothing runs
    changed = SuiteConfig(groups=["very-hard"], episodes=7, out=str(tmp_path))  # another recipe: its own rows
    suite.run_suite(changed)
    assert calls == tasks
    kept = [json.loads(line) for line in rows_file.read_text().splitlines()]
    assert len(kept) == 10 and {r["recipe"] for r in kept} == {suite.recipe_key(cfg), suite.recipe_key(changed)}
    assert suite.recipe_key(SuiteConfig(tasks=["all"], out="elsewhere")) == suite.recipe_key(SuiteConfig())  # tasks and out aside


def mw_row(env, success, expert=1.0, seconds=10.0):
    return {"env": env, "demos": 10, "success_rate": success, "expert_success_rate": expert, "train_seconds": seconds,
            "task_seconds": 2 * seconds, "observation": "relative", "group": metaworld_tasks.group_of(env)}


def test_group_table_means_and_the_50_task_targets():
    easy, medium = ["metaworld/" + t for t in metaworld_tasks.GROUPS["easy"][:2]], "metaworld/" + metaworld_tasks.GROUPS["medium"][0]
    rows = [mw_row(easy[0], 1.0, seconds=10.0), mw_row(easy[1], 0.5, expert=0.9, seconds=30.0), mw_row(medium, 0.8),
            {"env": "lunarlander", "demos": 10, "success_rate": 1.0, "expert_success_rate": 1.0, "train_seconds": 99.0}]
    table = {g["group"]: g for g in group_table(rows)}
    assert list(table) == ["easy", "medium", "all"]  # lunarlander belongs to no group
    assert table["easy"]["tasks"] == 2 and table["easy"]["of"] == 28
    assert table["easy"]["success_rate"] == pytest.approx(0.75) and table["easy"]["expert_success_rate"] == pytest.approx(0.95)
    assert table["easy"]["train_seconds"] == pytest.approx(20.0) and table["easy"]["task_seconds"] == pytest.approx(40.0)
    assert table["easy"]["within_expert"] == 1 and table["medium"]["within_expert"] == 0
    assert table["all"]["success_rate"] == pytest.approx(2.3 / 3) and table["all"]["tasks"] == 3
    full = [mw_row(t, 1.0) for t in metaworld_tasks.TASKS]
    assert [v["result"] for v in targets(full)] == ["pass", "pass", "pass"]
    edge = [{**r, "success_rate": 0.95} if r["env"] == easy[0] else r for r in full]  # 1.0 - 0.95 is 0.05 exactly
    assert [v["result"] for v in targets(edge)] == ["pass", "pass", "pass"]
    gap = [{**r, "success_rate": 0.94} if r["env"] == easy[0] else r for r in full]
    assert [v["result"] for v in targets(gap)] == ["pass", "pass", "fail"] and easy[0] in targets(gap)[2]["measured"]
    very_hard = [{**r, "success_rate": 0.9} if r["group"] == "very-hard" else r for r in full]  # mean 0.99, group 0.90
    assert [v["result"] for v in targets(very_hard)] == ["pass", "fail", "fail"]
    low = [{**r, "success_rate": 0.97, "expert_success_rate": 0.97} for r in full]
    assert [v["result"] for v in targets(low)] == ["fail", "pass", "pass"]
    assert all(v["result"].startswith("not measured (needs all 50 tasks, 49 here)") for v in targets(full[1:]))
    pixels = [{**r, "observation": "pixels"} for r in full]
    assert all(v["result"] == "not measured (the targets are from state)" for v in targets(pixels))
    assert targets([mw_row(t, 1.0) for t in METAWORLD_TASKS])[0]["target"].startswith("Meta-World mean success >= 90%")


def test_the_figure_is_written(tmp_path):
    rows = [mw_row(t, s) for t, s in zip(metaworld_tasks.TASKS[::10], (0.2, 1.0, 0.6, 0.0, 0.9))]
    path = save_plot(rows + [{"env": "fork", "success_rate": 0.5, "expert_success_rate": 1.0}], tmp_path / "fig" / "suite.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000


def test_env_kwargs_give_a_pixel_sweep_whose_expert_runs_without_pixels(tmp_path, monkeypatch):
    from ilkit.data import Dataset

    seen = {}
    real = suite.evaluate_expert

    def expert(env, episodes, **kw):
        seen.update(kw["env_kwargs"])
        return real(env, episodes, **kw)

    monkeypatch.setattr(suite, "evaluate_expert", expert)
    cfg = SuiteConfig(tasks=["fork"], demos=2, train=TrainConfig(steps=3, batch_size=8), episodes=1, out=str(tmp_path),
                      policy=PolicySpec(hidden=16, depth=1, image_features=8), env_kwargs={"obs": "pixels", "image_size": 32})
    r = run_task("fork", cfg)
    assert r["observation"] == "pixels" and r["group"] is None and r["recipe"] == suite.recipe_key(cfg)
    demos = Dataset(tmp_path / "fork" / "demos-image_size-32-obs-pixels")
    assert demos.info.extra["env_kwargs"] == {"obs": "pixels", "image_size": 32} and "observation.image" in demos.info.features
    assert seen == {} and r["expert_success_rate"] == 1.0  # the expert's episodes, without rendering
    assert len(list((tmp_path / "fork").glob(f"run-*-pixels-{suite.recipe_key(cfg)}"))) == 1
