"""``ilkit eval RUN --execute SPEC`` works for every executor (the CLI entry point, in process, on a tiny run)."""

import json
import sys

import pytest

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.cli import main


@pytest.fixture(scope="module")
def run_dir(fork_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "k4"
    train_on_dataset(fork_dataset, "mse", TrainConfig(steps=5, batch_size=16, progress=False), out, chunk=4, hidden=16, depth=1)
    return out


def ilkit(monkeypatch, capsys, *args):
    """Runs ``ilkit ARGS`` through the console entry point; returns (exit code, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["ilkit", *args])
    with pytest.raises(SystemExit) as e:
        main()
    out = capsys.readouterr()
    return e.value.code, out.out, out.err


@pytest.mark.parametrize("spec, queries_per_step", [("open-loop", 1 / 4), ("receding:1", 1.0), ("receding:2", 1 / 2),
                                                    ("temporal:0.01", 1.0), ("blend:2", 1 / 2), ("blend:k/2", 1 / 2)])
def test_eval_execute_every_executor(run_dir, monkeypatch, capsys, spec, queries_per_step):
    code, out, err = ilkit(monkeypatch, capsys, "eval", str(run_dir), "--episodes", "2", "--seed", "3", "--execute", spec,
                           "--num-envs", "2", "--json")
    assert code in (0, None), err
    row = json.loads(out.strip().splitlines()[-1])
    assert row["execute"] == spec and row["episodes"] == 2
    # queries per episode = ceil(T / M) for each episode: within one query of T * queries_per_step
    assert abs(row["queries_per_episode"] - row["mean_length"] * queries_per_step) <= 1.0


def test_eval_bad_executor_is_one_line(run_dir, monkeypatch, capsys):
    code, _, err = ilkit(monkeypatch, capsys, "eval", str(run_dir), "--episodes", "1", "--execute", "receding:9")
    assert code == 2
    assert err.strip() == "ilkit eval: error: receding:9 needs 1 <= M <= chunk (4)"
