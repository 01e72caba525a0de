"""Reflow distillation: the student's few-step samples track the teacher's many-step ones, the run it
writes loads and records where it came from, and bad input is one line."""

import json
import sys

import pytest
import torch

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.algos.distill import DistillConfig, PairWindows, distill, reflow_pairs
from ilkit.data.schema import ACTION, ACTION_IS_PAD, ACTION_NOISE, OBS
from ilkit.data.windows import Windows
from ilkit.errors import IlkitError
from ilkit.policies import load_policy

TINY = dict(chunk=4, hidden=32, depth=1, head_kwargs={"hidden": 64, "depth": 2})


@pytest.fixture(scope="module")
def teacher_run(fork_dataset, tmp_path_factory):
    run = tmp_path_factory.mktemp("teacher") / "flow"
    train_on_dataset(fork_dataset, "flow", TrainConfig(steps=150, batch_size=64, seed=0, progress=False), run, **TINY)
    return run


@pytest.fixture(scope="module")
def student_run(teacher_run, fork_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("student") / "reflow"
    cfg = DistillConfig(teacher_steps=10, pairs=2, student_steps=1,
                        train=TrainConfig(steps=150, batch_size=64, lr=1e-3, warmup_steps=10, checkpoint_every=0, progress=False))
    distill(teacher_run, fork_dataset, out, cfg)
    return out


def draws(policy, obs, steps):
    """Eight draws per observation at ``steps`` sampling steps, always from the same noise."""
    policy.set_inference(steps=steps)
    return policy.sample(obs, 8, generator=torch.Generator().manual_seed(7))


def test_the_students_one_step_is_closer_to_the_teachers_many_steps_than_the_teachers_one_step(teacher_run, student_run,
                                                                                               fork_dataset):
    teacher, student = load_policy(teacher_run), load_policy(student_run)
    obs = torch.from_numpy(fork_dataset.load_steps().obs[::10]).float()[:, None]  # (N, n_obs=1, d)
    reference = draws(teacher, obs, 10)
    teacher_error = (draws(teacher, obs, 1) - reference).pow(2).mean().item()
    student_error = (draws(student, obs, 1) - reference).pow(2).mean().item()
    assert student_error < 0.5 * teacher_error, (student_error, teacher_error)


def test_the_student_is_a_normal_run_that_records_its_teacher(teacher_run, student_run, fork_dataset):
    student = load_policy(student_run)
    assert student.config.head == "flow" and student.head.inference_steps == 1
    assert student.config.head_kwargs == {**TINY["head_kwargs"], "inference_steps": 1}
    cfg = json.loads((student_run / "config.json").read_text())
    d = cfg["distill"]
    assert d["method"] == "reflow" and d["teacher"] == str(teacher_run.resolve()) and d["coupling"] == "fixed"
    assert (d["teacher_steps"], d["pairs"], d["student_steps"]) == (10, 2, 1)
    assert d["windows"] == len(fork_dataset.load_steps().action)  # one window per step
    assert cfg["dataset"]["env_id"] == "fork" and cfg["train"]["steps"] == 150
    assert json.loads((teacher_run / "config.json").read_text())["policy"]["head_kwargs"] == TINY["head_kwargs"]  # teacher untouched


def test_pairs_are_the_teachers_chunks_from_their_own_noise(teacher_run, fork_dataset):
    teacher = load_policy(teacher_run)
    windows = Windows(fork_dataset.load_steps([0]), n_obs=1, chunk=4)
    noise, target = reflow_pairs(teacher, windows, pairs=3, steps=5, seed=1, batch=7)  # batches cut across windows
    assert noise.shape == target.shape == (3 * len(windows), 4, 1) and teacher.head.inference_steps == 10
    teacher.set_inference(steps=5)
    rows = torch.tensor([0, 1, 2, 3 * len(windows) - 1])
    features = teacher.encode(windows.batch(rows // 3)[OBS])
    expect = teacher.normalizer.unnormalize(ACTION, teacher.head.transport(features, noise[rows]))
    assert torch.allclose(target[rows], expect, atol=1e-5)
    assert not torch.allclose(target[0], target[1])  # another noise, another chunk from the same window
    again, _ = reflow_pairs(teacher, windows, pairs=3, steps=5, seed=1)
    assert torch.equal(again, noise)
    batch = PairWindows(windows, noise, target).batch(rows)
    assert torch.equal(batch[ACTION_NOISE], noise[rows]) and torch.equal(batch[ACTION], target[rows])
    assert not batch[ACTION_IS_PAD].any() and torch.equal(batch[OBS], windows.batch(rows // 3)[OBS])


def test_paired_noise_reaches_the_loss(teacher_run, fork_dataset):
    teacher = load_policy(teacher_run)
    batch = Windows(fork_dataset.load_steps([0]), n_obs=1, chunk=4).batch(torch.arange(16))
    noise = torch.randn(16, 4, 1, generator=torch.Generator().manual_seed(0))
    torch.manual_seed(3)
    a, _ = teacher.compute_loss({**batch, ACTION_NOISE: noise})
    torch.manual_seed(3)
    b, _ = teacher.compute_loss({**batch, ACTION_NOISE: noise})
    torch.manual_seed(3)
    c, _ = teacher.compute_loss({**batch, ACTION_NOISE: -noise})
    assert a.item() == b.item() != c.item()


def test_a_run_of_another_head_or_no_run_is_one_line(fork_dataset, tmp_path):
    mse = tmp_path / "mse"
    policy, _ = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=2, batch_size=8, progress=False), mse, chunk=4, hidden=16, depth=1)
    for run, message in ((mse, "reflow distils a flow policy, and this run's head is 'mse'"), (tmp_path / "nope", "no such directory")):
        with pytest.raises(IlkitError) as e:
            distill(run, fork_dataset, tmp_path / "out")
        assert message in str(e.value) and "\n" not in str(e.value)
    batch = Windows(fork_dataset.load_steps([0]), n_obs=1, chunk=4).batch(torch.arange(4))
    with pytest.raises(IlkitError, match="trains on fresh noise only"):
        policy.compute_loss({**batch, ACTION_NOISE: torch.zeros(4, 4, 1)})
    assert not (tmp_path / "out").exists()


def test_data_of_another_shape_is_one_line(teacher_run, fork_discrete_dataset, tmp_path):
    with pytest.raises(IlkitError, match="do not match run .* distil on the teacher's own kind of data"):
        distill(teacher_run, fork_discrete_dataset, tmp_path / "out")


@pytest.mark.parametrize("field", ["teacher_steps", "pairs", "student_steps", "batch"])
def test_settings_below_one_are_refused(field):
    with pytest.raises(IlkitError, match=f"distill: {field} must be an integer >= 1"):
        DistillConfig(**{field: 0})


def test_cli_distills_into_a_run_ilkit_eval_loads(teacher_run, tmp_path, monkeypatch, capsys):
    from ilkit.cli import main

    out = tmp_path / "student"

    def run(*args):
        monkeypatch.setattr(sys, "argv", ["ilkit", *args])
        with pytest.raises(SystemExit) as e:
            main()
        return e.value.code, capsys.readouterr()

    code, res = run("distill", str(teacher_run), "--out", str(out), "--student-steps", "2", "--set", "train.steps=3",
                    "--set", "pairs=1", "--set", "train.batch_size=8", "--json")
    assert code in (0, None), res.err
    obj = json.loads(res.out.strip().splitlines()[-1])
    assert obj["student_steps"] == 2 and obj["steps"] == 3 and obj["dataset"].endswith("fork")  # the teacher's data by default
    assert json.loads((out / "distill.json").read_text())["student_steps"] == 2
    code, res = run("eval", str(out), "--episodes", "2", "--json")
    assert code in (0, None), res.err
    assert json.loads(res.out.strip().splitlines()[-1])["env"] == "fork"
    code, res = run("distill", str(teacher_run), "--out", str(out))
    assert code == 2 and "already exists and is not empty" in res.err and len(res.err.strip().splitlines()) == 1
