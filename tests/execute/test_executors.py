"""Executor arithmetic on hand-made chunks: which action comes out at each step."""

import numpy as np
import pytest

from ilkit.errors import IlkitError
from ilkit.execute import Blend, TemporalEnsemble, make_executor
from ilkit.execute.executors import weighted_vote


def chunk(start: float, k: int = 4) -> np.ndarray:
    return np.arange(start, start + k, dtype=np.float32)[:, None]


def run(executor, steps: int = 8, k: int = 4):
    """Pushes chunk(100*q + t) at the q-th query (t = step); returns (actions, query steps)."""
    out, queries = [], []
    for t in range(steps):
        if executor.needs_query():
            queries.append(t)
            executor.push(chunk(100 * len(queries) + t, k))
        out.append(float(executor.pop()[0]))
    return out, queries


def test_open_loop_and_receding():
    acts, q = run(make_executor("open-loop", 4))
    assert q == [0, 4] and acts == [100, 101, 102, 103, 204, 205, 206, 207]
    acts, q = run(make_executor("receding:2", 4))
    assert q == [0, 2, 4, 6] and acts == [100, 101, 202, 203, 304, 305, 406, 407]
    acts, q = run(make_executor("receding:1", 4))
    assert q == list(range(8)) and acts == [100 * (i + 1) + i for i in range(8)]


def test_k_over_2_and_k_resolve_per_chunk_length():
    assert make_executor("receding:k/2", 8).steps == 4
    assert make_executor("blend:k/2", 1).steps == 1
    assert make_executor("receding:k", 6).steps == 6
    assert make_executor("open-loop", 6).spec == "open-loop"


def test_temporal_ensemble_weights_sum_to_one_and_favour_the_oldest():
    ex = TemporalEnsemble(4, m=0.5)
    w = ex.weights(4)
    assert w.sum() == pytest.approx(1.0)
    assert np.allclose(w, np.exp(-0.5 * np.arange(4)) / np.exp(-0.5 * np.arange(4)).sum())
    assert np.all(np.diff(w) < 0)  # i = 0 is the oldest and weighs most
    assert np.allclose(TemporalEnsemble(4, m=0.0).weights(3), 1 / 3)


def test_temporal_ensemble_averages_every_prediction_covering_the_step():
    ex = make_executor("temporal:0.5", 3)
    w2, w3 = ex.weights(2), ex.weights(3)
    # chunk predicted at t covers t..t+2; the values make every mix distinguishable
    chunks = [np.array([[0.0], [1.0], [2.0]]), np.array([[10.0], [11.0], [12.0]]),
              np.array([[20.0], [21.0], [22.0]]), np.array([[30.0], [31.0], [32.0]])]
    got = []
    for c in chunks:
        ex.push(c)
        got.append(float(ex.pop()[0]))
    assert got[0] == 0.0  # first step of the episode: one prediction, weight 1
    assert got[1] == pytest.approx(w2[0] * 1.0 + w2[1] * 10.0)  # oldest (from t=0) first
    assert got[2] == pytest.approx(w3 @ [2.0, 11.0, 20.0])
    assert got[3] == pytest.approx(w3 @ [12.0, 21.0, 30.0])  # the t=0 chunk has expired
    assert len(ex.predictions) == 3


def test_temporal_ensemble_with_large_m_follows_the_oldest_prediction():
    ex = make_executor("temporal:50", 4)
    ex.push(chunk(0))
    ex.pop()
    ex.push(chunk(100))
    assert float(ex.pop()[0]) == pytest.approx(1.0)  # the t=0 chunk's action for t=1, not the new 100


def test_temporal_ensemble_reset_forgets_predictions():
    ex = make_executor("temporal:0.01", 4)
    for t in range(3):
        ex.push(chunk(100 * t))
        ex.pop()
    ex.reset()
    assert ex.t == 0 and not ex.predictions
    ex.push(chunk(7))
    assert float(ex.pop()[0]) == 7.0  # nothing from before the reset is mixed in
    with pytest.raises(IlkitError, match="no prediction covering step"):
        make_executor("temporal:0.01", 4).pop()


def test_blend_endpoints_equal_old_and_new_chunks():
    k, M = 8, 3  # overlap L = 5
    ex = Blend(k, M)
    old, new = chunk(0, k), chunk(100, k)
    ex.push(old)
    first = [float(ex.pop()[0]) for _ in range(M)]
    assert first == [0, 1, 2]  # no previous chunk: the first one runs as is
    assert ex.needs_query()
    ex.push(new)
    blended = [float(ex.pop()[0]) for _ in range(M)]
    L = k - M
    w = np.linspace(0, 1, L)
    expect = (1 - w) * old[M:, 0] + w * new[:L, 0]
    assert blended == pytest.approx(expect[:M].tolist())
    assert float(ex.current[0, 0]) == float(old[M, 0])  # overlap start = the old chunk's action
    assert float(ex.current[L - 1, 0]) == float(new[L - 1, 0])  # overlap end = the new chunk's action
    assert np.array_equal(ex.current[L:], new[L:])  # after the overlap: the new chunk alone


def test_blend_with_m_equal_k_is_open_loop():
    a, qa = run(make_executor("blend:4", 4))
    b, qb = run(make_executor("open-loop", 4))
    assert (a, qa) == (b, qb)


def test_discrete_temporal_ensemble_is_a_weighted_vote():
    actions = np.array([[2], [1], [1]])
    assert weighted_vote(actions, np.array([0.5, 0.3, 0.2])).tolist() == [1]  # 0.5 < 0.3 + 0.2
    assert weighted_vote(actions, np.array([0.6, 0.2, 0.2])).tolist() == [2]
    assert weighted_vote(np.array([[0], [3]]), np.array([0.5, 0.5])).tolist() == [3]  # tie: newest wins
    chunks = ([[0], [4], [1]], [[1], [1], [1]], [[2], [1], [2]])
    for spec, expect in (("temporal:0", [0, 1, 1]), ("temporal:5", [0, 4, 1])):
        ex, got = make_executor(spec, 3, discrete=True), []
        for c in chunks:
            ex.push(np.array(c, dtype=np.int64))
            a = ex.pop()
            assert a.dtype == np.int64
            got.append(int(a[0]))
        # step 1: 4 (oldest) vs 1 -> tie goes to the newest under m = 0, the oldest outweighs under m = 5
        assert got == expect, spec


def test_discrete_blend_switches_at_mid_overlap():
    ex = make_executor("blend:1", 5, discrete=True)  # overlap 4, ramp 0, 1/3, 2/3, 1
    ex.push(np.zeros((5, 1), np.int64))
    ex.pop()
    ex.push(np.full((5, 1), 3, np.int64))
    assert ex.current[:, 0].tolist() == [0, 0, 3, 3, 3]


def test_double_push_in_one_step_is_an_error():
    ex = make_executor("temporal:0.01", 4)
    ex.push(chunk(0))
    with pytest.raises(IlkitError, match="already pushed at step 0"):
        ex.push(chunk(1))


def test_wrong_chunk_shape_is_one_line():
    with pytest.raises(IlkitError, match=r"expected a chunk of shape \(4, Da\), got \(3, 1\)"):
        make_executor("open-loop", 4).push(chunk(0, 3))


def test_reset_clears_queue():
    for spec in ("open-loop", "receding:2", "blend:2"):
        ex = make_executor(spec, 4)
        ex.push(chunk(0))
        ex.pop()
        ex.reset()
        assert ex.needs_query() and ex.t == 0, spec


@pytest.mark.parametrize("spec", ["receding:0", "receding:5", "wobble", "temporal:x", "temporal:-1", "temporal:nan",
                                  "blend:9", "receding:1.5", "open-loop:2"])
def test_bad_specs(spec):
    with pytest.raises(IlkitError):
        make_executor(spec, 4)


@pytest.fixture
def fresh_warnings(monkeypatch):
    """Forget which deprecated spellings this process has already warned about."""
    from ilkit.execute import executors

    monkeypatch.setattr(executors, "_warned", set())


@pytest.mark.parametrize("old, new", [("ensemble:0.5", "temporal:0.5"), ("ensemble", "temporal"), ("ensemble:0", "temporal:0")])
def test_old_ensemble_spec_still_works_warns_once_and_matches_temporal(old, new, caplog, fresh_warnings):
    with caplog.at_level("WARNING", logger="ilkit"):
        assert not caplog.records and make_executor(new, 4)  # the new spelling is silent
        assert not caplog.records
        ex, same = make_executor(old, 4), make_executor(new, 4)
        make_executor(old, 4)
    assert [r.getMessage() for r in caplog.records] == [f"executor {old!r} is deprecated (it is removed in the next release): use {new!r}"]
    assert type(ex) is type(same) is TemporalEnsemble and ex.m == same.m and ex.spec == same.spec
    assert run(ex) == run(same), "the same actions at the same steps"
    with pytest.raises(IlkitError, match="use open-loop, receding:M, temporal:m or blend:M"):
        make_executor("ensembles:1", 4)


def test_old_class_name_still_imports_with_a_warning(caplog):
    import ilkit.execute

    with caplog.at_level("WARNING", logger="ilkit"):
        assert ilkit.execute.Ensemble is TemporalEnsemble
    assert "use ilkit.execute.TemporalEnsemble" in caplog.text
    with pytest.raises(AttributeError):
        ilkit.execute.Ensembles  # noqa: B018
