"""summarize: the report's rates and the seeds of the lost episodes; the eval table's failed-seeds line."""

import numpy as np

from ilkit.eval.evaluate import summarize
from ilkit.eval.report import failed_line
from ilkit.rollout.runner import EpisodeResult


def episode(index: int, seed: int, won: bool, length: int = 3) -> EpisodeResult:
    return EpisodeResult(index=index, seed=seed, obs=np.zeros((length + 1, 2), np.float32), actions=np.zeros((length, 1), np.float32),
                         rewards=np.full(length, 1.0, np.float32), terminated=np.zeros(length, bool),
                         truncated=np.zeros(length, bool), info={"is_success": won})


def test_summarize_names_the_lost_episodes_seeds_in_order():
    results = [episode(0, 1002, False), episode(1, 1000, True), episode(2, 1001, False, length=5), episode(3, 1003, True)]
    report = summarize(results, "fork", "policy:mse", 1000)
    assert report.success_rate == 0.5 and report.mean_length == 3.5 and report.mean_return == 3.5
    assert report.failed_seeds == [1001, 1002]
    assert report.to_json()["failed_seeds"] == [1001, 1002]
    assert summarize(results[1::2], "fork", "policy:mse", 1000).failed_seeds == []


def test_failed_line_is_empty_when_nothing_was_lost_and_cut_after_the_limit():
    assert failed_line([], 40) == ""
    assert failed_line([1001, 1034], 40) == "\nfailed seeds (2 of 40): 1001, 1034"
    assert failed_line(list(range(5)), 10, limit=3) == "\nfailed seeds (5 of 10): 0, 1, 2, ..."
