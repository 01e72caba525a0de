"""Query rules' spellings: ``disagreement:Q`` and its deprecated old name ``ensemble:Q``."""

import re

import pytest

from ilkit.algos.dagger import queries
from ilkit.algos.dagger.queries import check_query
from ilkit.errors import IlkitError


@pytest.fixture
def fresh_warnings(monkeypatch):
    """Forget which deprecated spellings this process has already warned about."""
    monkeypatch.setattr(queries, "_warned", set())


def test_disagreement_is_the_rule_and_novelty_and_all_are_unchanged(caplog):
    with caplog.at_level("WARNING", logger="ilkit"):
        assert check_query("disagreement:0.1", 2, "none") == ("disagreement", 0.1)
        assert check_query("novelty:0.5", 1, "none") == ("novelty", 0.5)
        assert check_query("all", 1, "auto") is None
    assert not caplog.records, "the current spellings are silent"


def test_old_ensemble_query_gives_the_same_rule_and_warns_once(caplog, fresh_warnings):
    with caplog.at_level("WARNING", logger="ilkit"):
        old = check_query("ensemble:0.035", 2, "none")
        assert old == check_query("ensemble:0.035", 2, "none")
    assert old == check_query("disagreement:0.035", 2, "none") == ("disagreement", 0.035)
    assert [r.getMessage() for r in caplog.records] == \
        ["--query 'ensemble:0.035' is deprecated (it is removed in the next release): use 'disagreement:0.035'"]


@pytest.mark.parametrize("query, seeds, gate, message", [
    ("disagreement:0.1", 1, "none", "--query disagreement:0.1: needs --train-seeds >= 2"),
    ("ensemble:0.1", 1, "none", "--query ensemble:0.1: needs --train-seeds >= 2"),
    ("disagreement:0.1", 2, "auto", "needs --gate none"),
    ("disagreement:-1", 2, "none", "--query 'disagreement:-1': use all, disagreement:Q with Q >= 0 or novelty:R with R >= 0"),
    ("ensemble:x", 2, "none", "--query 'ensemble:x': use all, disagreement:Q"),
    ("disagree:0.1", 2, "none", "use all, disagreement:Q"),
])
def test_bad_queries_are_one_line_errors_in_either_spelling(query, seeds, gate, message, fresh_warnings):
    with pytest.raises(IlkitError, match=re.escape(message)) as e:
        check_query(query, seeds, gate)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("query", ["disagreement:0.1", "ensemble:0.1"])
def test_a_disagreement_query_cannot_start_from_an_init_policy(query, tmp_path, fresh_warnings):
    from ilkit.algos.dagger import DaggerConfig, DaggerRun
    from ilkit.algos.dagger.config import QueryConfig

    cfg = DaggerConfig(env="track", query=QueryConfig.parse(query), train_seeds=2, init_run=str(tmp_path / "init"),
                       env_kwargs={"horizon": 15})
    with pytest.raises(IlkitError, match="round 1 asks round 0's trained policies"):
        DaggerRun(cfg, tmp_path / "run")
