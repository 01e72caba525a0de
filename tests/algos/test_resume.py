"""Resumable training: checkpointing changes nothing, and a run stopped at any step then resumed ends with
bitwise the same weights, losses and metrics rows as one never stopped (one thread, deterministic)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import pytest
import torch
from safetensors.torch import load_file

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.algos import train_state as ts
from ilkit.api import resume_train, train
from ilkit.errors import IlkitError
from ilkit.policies import load_policy

# Every RNG the loop uses: the sampler's generator (batches), torch's global one (flow's noise and times,
# obs_noise), AdamW's moments, the LR schedule and the EMA weights all have to come back.
CFG = TrainConfig(steps=23, batch_size=16, warmup_steps=5, ema=0.9, obs_noise=0.1, log_every=4, progress=False)
SHAPE = {"hidden": 16, "depth": 1, "chunk": 2}


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    yield
    torch.use_deterministic_algorithms(False)
    torch.set_num_threads(threads)


class Killed(Exception):
    """Stands in for a SIGKILL: raised from inside the loop at a chosen step."""


def _stop_at(monkeypatch, step: int) -> None:
    """Makes the ``step``-th call of ``compute_loss`` (0-based) raise, as a kill at that step would stop it."""
    from ilkit.policies.policy import Policy

    real, calls = Policy.compute_loss, [0]

    def compute_loss(self, *args, **kwargs):
        if calls[0] == step:
            raise Killed
        calls[0] += 1
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Policy, "compute_loss", compute_loss)


def _weights(run) -> dict[str, torch.Tensor]:
    return load_file(str(run / "model.safetensors"))


def _rows(run) -> list[dict[str, str]]:
    with open(run / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "samples_per_s"} for r in csv.DictReader(f)]


def _same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def reference(fork_dataset, tmp_path_factory):
    """A run never stopped, with checkpoints every 5 steps."""
    torch.set_num_threads(1)
    run = tmp_path_factory.mktemp("ref") / "run"
    _, res = train_on_dataset(fork_dataset, "flow", CFG.__class__(**{**CFG.__dict__, "checkpoint_every": 5}), run, **SHAPE)
    return run, res


def test_checkpointing_changes_nothing_and_a_finished_run_keeps_no_state(fork_dataset, tmp_path, reference):
    ref, ref_res = reference
    _, res = train_on_dataset(fork_dataset, "flow", CFG.__class__(**{**CFG.__dict__, "checkpoint_every": 0}), tmp_path / "off", **SHAPE)
    assert _same(_weights(ref), _weights(tmp_path / "off")) and res.losses == ref_res.losses
    assert _rows(ref) == _rows(tmp_path / "off")
    assert not ts.state_path(ref).exists() and not list(ref.glob(".*tmp"))


@pytest.mark.parametrize("kill_at", [0, 3, 5, 12, 22])  # before any checkpoint, between, right on one, in the last stretch
def test_a_run_stopped_at_any_step_resumes_to_the_same_weights(fork_dataset, tmp_path, monkeypatch, reference, kill_at):
    ref, ref_res = reference
    cfg = CFG.__class__(**{**CFG.__dict__, "checkpoint_every": 5})
    run = tmp_path / "run"
    with monkeypatch.context() as m:
        _stop_at(m, kill_at)
        with pytest.raises(Killed):
            train_on_dataset(fork_dataset, "flow", cfg, run, **SHAPE)
    state = ts.load_state(run)
    assert (state.step if state else 0) == kill_at // 5 * 5  # at most checkpoint_every steps are lost
    assert not (run / "config.json").exists()  # a killed run is never presented as a finished policy
    if state is not None:  # the metrics so far are on disk, up to the checkpoint
        assert [int(r["step"]) for r in _rows(run)] == [int(r["step"]) for r in _rows(ref) if int(r["step"]) < state.step]
    _, res = train_on_dataset(fork_dataset, "flow", cfg, run, resume=True, **SHAPE)
    assert _same(_weights(ref), _weights(run))
    assert res.losses == ref_res.losses and _rows(run) == _rows(ref)
    assert not ts.state_path(run).exists()


def test_resume_refuses_other_settings_or_data(fork_dataset, tmp_path, monkeypatch):
    cfg = CFG.__class__(**{**CFG.__dict__, "checkpoint_every": 5})
    run = tmp_path / "run"
    with monkeypatch.context() as m:
        _stop_at(m, 7)
        with pytest.raises(Killed):
            train_on_dataset(fork_dataset, "flow", cfg, run, **SHAPE)
    with pytest.raises(IlkitError, match=r"saved with other train settings \(lr: 0.001 then, 0.01 now"):
        train_on_dataset(fork_dataset, "flow", CFG.__class__(**{**cfg.__dict__, "lr": 0.01}), run, resume=True, **SHAPE)
    with pytest.raises(IlkitError, match="saved with other training windows"):
        train_on_dataset(fork_dataset, "flow", cfg, run, episodes=[0, 1], resume=True, **SHAPE)
    with pytest.raises(IlkitError, match="does not fit this policy"):
        train_on_dataset(fork_dataset, "flow", cfg, run, resume=True, **{**SHAPE, "hidden": 8})


def test_api_resume_of_a_killed_ensemble_and_its_one_line_errors(fork_dataset, tmp_path, monkeypatch):
    settings = dict(policy="mse", steps=12, batch_size=16, checkpoint_every=4, log_every=3, progress=False, hidden=8, depth=1)
    _, ref_res = train(fork_dataset, tmp_path / "ref", members=2, **settings)
    with monkeypatch.context() as m:
        _stop_at(m, 12 + 6)  # member 0 finished, member 1 killed after its step-4 checkpoint
        with pytest.raises(Killed):
            train(fork_dataset, tmp_path / "run", members=2, **settings)
    assert json.loads((tmp_path / "run" / "resume.json").read_text())["dataset"] == str(fork_dataset.root.resolve())
    with pytest.raises(IlkitError, match="continue it with --resume"):
        train(fork_dataset, tmp_path / "run", members=2, **settings)
    resume_train(tmp_path / "run")
    for member in ("member-0", "member-1"):
        assert _same(_weights(tmp_path / "ref" / member), _weights(tmp_path / "run" / member))
    assert load_policy(tmp_path / "run").config == load_policy(tmp_path / "ref").config
    with pytest.raises(IlkitError, match="the run has finished"):
        resume_train(tmp_path / "run")
    with pytest.raises(IlkitError, match="no train.json there"):
        resume_train(tmp_path)


def test_a_damaged_checkpoint_is_one_line(tmp_path):
    (tmp_path / ts.STATE).write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json")
    with pytest.raises(IlkitError, match="is not a readable checkpoint"):
        ts.load_state(tmp_path)


_FULL_DISK = r"""
import resource, signal, sys, torch
from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.data import Dataset
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit then fails with EFBIG instead of killing us
resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[3]), int(sys.argv[3])))
try:
    train_on_dataset(Dataset(sys.argv[1]), "mse", TrainConfig(steps=6, batch_size=8, checkpoint_every=2, progress=False),
                     sys.argv[2], hidden=int(sys.argv[4]), depth=1)
except Exception as e:
    print(type(e).__name__, e, file=sys.stderr)
    sys.exit(2)
"""


def test_a_checkpoint_that_does_not_fit_on_disk_is_a_one_line_error_and_nothing_half_written(fork_dataset, tmp_path):
    run = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    # hidden 256: a checkpoint (weights + two AdamW moments, ~1.7 MB) does not fit under the 1 MB limit
    p = subprocess.run([sys.executable, "-c", _FULL_DISK, str(fork_dataset.root), str(run), str(1 << 20), "256"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 2
    line = p.stderr.strip()
    assert "\n" not in line and line.startswith("IlkitError run ") and "cannot write the training checkpoint" in line
    assert "File too large" in line and "no checkpoint was kept" in line
    assert sorted(x.name for x in run.iterdir()) == []  # no temporary file, no state, no policy presented as finished


def test_cli_resume_from_another_directory_and_its_one_line_refusals(fork_dataset, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from ilkit.cli import app

    monkeypatch.chdir(fork_dataset.root.parent)  # the run names its dataset by a relative path
    args = ["train", fork_dataset.root.name, "--out", str(tmp_path / "run"), "--steps", "9", "--set", "train.checkpoint_every=4",
            "--set", "policy.hidden=8", "--set", "policy.depth=1", "--set", "train.batch_size=8", "--set", "train.progress=false"]
    with monkeypatch.context() as m:
        _stop_at(m, 6)
        with pytest.raises(Killed):
            CliRunner().invoke(app, args, catch_exceptions=False)
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["train", "--resume", "run", "--steps", "5"])
    assert isinstance(res.exception, IlkitError) and "drop --steps" in str(res.exception)
    res = CliRunner().invoke(app, ["train", "--resume", "run", "--json"], catch_exceptions=False)
    assert res.exit_code == 0 and json.loads(res.output.strip().splitlines()[-1])["steps"] == 9
    assert load_policy(tmp_path / "run").config.hidden == 8 and not ts.state_path(tmp_path / "run").exists()
