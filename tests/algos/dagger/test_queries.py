"""Query rules' spellings: ``disagreement:Q`` and its deprecated old name ``ensemble:Q`` (``QueryConfig``)."""

import re

import pytest

from ilkit.algos.dagger.config import DaggerConfig, GateConfig, QueryConfig
from ilkit.errors import IlkitError

OLD_NAME = "query kind 'ensemble' is now 'disagreement' (the old name goes in the next release)"


def test_disagreement_is_the_rule_and_novelty_and_all_are_unchanged(caplog):
    with caplog.at_level("WARNING", logger="ilkit"):
        assert QueryConfig.parse("disagreement:0.1") == QueryConfig("disagreement", 0.1)
        assert QueryConfig.parse("novelty:0.5") == QueryConfig("novelty", 0.5)
        assert QueryConfig.parse("all") is None and QueryConfig.parse(None) is None
    assert not caplog.records, "the current spellings are silent"


def test_old_ensemble_query_gives_the_same_rule_and_warns(caplog):
    with caplog.at_level("WARNING", logger="ilkit"):
        old = QueryConfig.parse("ensemble:0.035")
        direct = QueryConfig("ensemble", 0.035)
    assert old == direct == QueryConfig.parse("disagreement:0.035") == QueryConfig("disagreement", 0.035)
    assert old.kind == "disagreement"
    assert [r.getMessage() for r in caplog.records] == [OLD_NAME, OLD_NAME]


@pytest.mark.parametrize("query, seeds, gate, message", [
    ("disagreement:0.1", 1, None, "query disagreement needs train_seeds >= 2"),
    ("ensemble:0.1", 1, None, "query disagreement needs train_seeds >= 2"),
    ("disagreement:0.1", 2, GateConfig(), "query needs plain DAgger (no gate)"),
    ("disagreement:-1", 2, None, "query.threshold must be >= 0, got -1.0"),
    ("ensemble:x", 2, None, "query 'ensemble:x': use all, disagreement:Q or novelty:R"),
    ("disagree:0.1", 2, None, "query.kind 'disagree': use disagreement or novelty"),
])
def test_bad_queries_are_one_line_errors_in_either_spelling(query, seeds, gate, message):
    with pytest.raises(IlkitError, match=re.escape(message)) as e:
        DaggerConfig(env="track", query=QueryConfig.parse(query), train_seeds=seeds, gate=gate)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("query", ["disagreement:0.1", "ensemble:0.1"])
def test_a_disagreement_query_cannot_start_from_an_init_policy(query, tmp_path):
    from ilkit.algos.dagger import DaggerRun

    cfg = DaggerConfig(env="track", query=QueryConfig.parse(query), train_seeds=2, init_run=str(tmp_path / "init"),
                       env_kwargs={"horizon": 15})
    with pytest.raises(IlkitError, match="round 1 asks round 0's trained policies"):
        DaggerRun(cfg, tmp_path / "run")
