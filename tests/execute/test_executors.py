import numpy as np
import pytest

from ilkit.errors import IlkitError
from ilkit.execute import make_executor


def chunk(start: int, k: int = 4) -> np.ndarray:
    return np.arange(start, start + k, dtype=np.float32)[:, None]


def run(executor, chunks_at_query):
    """Feeds chunk(q*100) at the q-th query; returns (actions, query steps)."""
    out, queries = [], []
    for t in range(8):
        if executor.needs_query():
            queries.append(t)
            executor.push(chunk(100 * len(queries) + t))
        out.append(float(executor.pop()[0]))
    return out, queries


def test_open_loop_and_receding():
    acts, q = run(make_executor("open-loop", 4), None)
    assert q == [0, 4] and acts == [100, 101, 102, 103, 204, 205, 206, 207]
    acts, q = run(make_executor("receding:2", 4), None)
    assert q == [0, 2, 4, 6] and acts == [100, 101, 202, 203, 304, 305, 406, 407]


def test_reset_clears_queue():
    ex = make_executor("open-loop", 4)
    ex.push(chunk(0))
    ex.pop()
    ex.reset()
    assert ex.needs_query()


@pytest.mark.parametrize("spec", ["receding:0", "receding:5", "wobble", "ensemble:x", "blend:9"])
def test_bad_specs(spec):
    with pytest.raises(IlkitError):
        make_executor(spec, 4)
