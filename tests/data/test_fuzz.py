"""Fuzzing the loaders: a dataset's or a checkpoint's file, corrupted at random (truncated, bytes flipped, a
JSON field edited to a random value or removed, a parquet file rewritten with a wrong schema), either loads
with every value it returns equal to the original's, or raises ``IlkitError``: never another exception,
never wrong data returned as good.

CI runs a bounded, reproducible number of examples per target (50). The long run, random each time::

    ILKIT_FUZZ_EXAMPLES=2000 SDL_VIDEODRIVER=dummy PYTHONPATH=src python -m pytest -q tests/data/test_fuzz.py

Metadata that is free text to a person (an episode's source, success, seed and tags; the dataset's fps, env
id and env options; the run's recorded dataset and ilkit version) is not checked against anything: a hand
edit of it is an edit, not damage. Everything that makes up the arrays or the policy is.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ilkit.data import ACTION, OBS, Dataset, DatasetInfo, Feature
from ilkit.errors import IlkitError

EXAMPLES = int(os.environ.get("ILKIT_FUZZ_EXAMPLES", "50"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize="ILKIT_FUZZ_EXAMPLES" not in os.environ,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
IMAGE = "observation.image"


# ---- the originals ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def originals(tmp_path_factory) -> dict[str, Path]:
    """A state dataset (fork, 2 episodes), an image dataset (zstd frames, 2 episodes) and a run."""
    import ilkit
    from ilkit.collect import collect

    root = tmp_path_factory.mktemp("fuzz")
    collect("fork", root / "state", 2, seed=0)
    info = DatasetInfo(env_id="toy", fps=10, features={OBS: Feature("float32", (3,)), ACTION: Feature("int64", (1,), choices=3),
                                                       IMAGE: Feature("uint8", (6, 5, 3), codec="zstd")})
    ds = Dataset.create(root / "image", info)
    rng = np.random.default_rng(0)
    for n in (4, 3):
        ds.add_episode(rng.normal(size=(n, 3)).astype(np.float32), rng.integers(0, 3, size=(n, 1)),
                       rng.normal(size=n).astype(np.float32), extra={IMAGE: rng.integers(0, 256, size=(n, 6, 5, 3), dtype=np.uint8)},
                       seed=n, success=True)
    ilkit.train(root / "state", root / "run", steps=1, hidden=8, depth=1)
    for kind in ("state", "image"):  # the same datasets as an older ilkit wrote them: no checksums in episodes.jsonl
        shutil.copytree(root / kind, root / f"{kind}-unsummed")
        log = root / f"{kind}-unsummed" / "meta" / "episodes.jsonl"
        log.write_text("".join(json.dumps({k: v for k, v in json.loads(x).items() if k != "crc32"}) + "\n"
                               for x in log.read_text().splitlines()))
    return {k: root / k for k in ("state", "image", "run", "state-unsummed", "image-unsummed")}


def dataset_values(root: Path) -> list[dict[str, np.ndarray]]:
    """Every episode's arrays (the values a loader hands on), as read from ``root``."""
    ds = Dataset(root)
    out = []
    for i in range(len(ds)):
        ep = ds.load_episode(i)
        out.append({"obs": ep.obs, "action": ep.action, "reward": ep.reward, "terminated": ep.terminated,
                    "truncated": ep.truncated, "length": np.array(ep.meta.length), **ep.extra})
    steps = ds.load_steps() if len(ds) else None  # the training path: concatenated steps and the image cache
    if steps is not None:
        at = 0
        for i, ep in enumerate(out):
            n = len(ep["action"])
            out[i] = {**ep, "steps.obs": steps.obs[at:at + n], "steps.action": steps.action[at:at + n],
                      **{f"steps.{k}": v[at:at + n] for k, v in steps.images.items()}}
            at += n
    return out


def policy_values(root: Path) -> dict[str, Any]:
    """The loaded policy: its config, its normalizer and every weight."""
    import ilkit

    policy = ilkit.load_policy(root)
    values: dict[str, Any] = {"config": json.dumps(policy.config.to_json(), sort_keys=True),
                              "normalizer": json.dumps(policy.normalizer.to_json(), sort_keys=True)}
    values.update({k: v.detach().numpy().copy() for k, v in policy.state_dict().items()})
    return values


def same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape
                and a.tobytes() == b.tobytes())
    return a == b


# ---- corruptions -------------------------------------------------------------------------------------------------
JSON_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-2**70, max_value=2**70), st.sampled_from([0, -1, 1, 2**31, 10**18]),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8), st.sampled_from(["../x", "/etc/passwd", "float64"]),
    st.lists(st.integers(min_value=-3, max_value=10**6), max_size=4), st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


def json_paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path in ``obj`` (objects and lists), the root's children first."""
    out = []
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list) else []
    for k, v in items:
        out.append((*prefix, k))
        out += json_paths(v, (*prefix, k))
    return out


def edit_json(obj: Any, path: tuple, value: Any, delete: bool) -> Any:
    obj = json.loads(json.dumps(obj))
    parent = obj
    for k in path[:-1]:
        parent = parent[k]
    if delete:
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return obj


def truncate(data: bytes) -> st.SearchStrategy[bytes]:
    return st.integers(min_value=0, max_value=max(0, len(data) - 1)).map(lambda n: data[:n])


def flip(data: bytes) -> st.SearchStrategy[bytes]:
    def apply(flips: list[tuple[int, int]]) -> bytes:
        out = bytearray(data)
        for at, mask in flips:
            out[at % len(out)] ^= mask
        return bytes(out)

    return st.lists(st.tuples(st.integers(min_value=0, max_value=len(data) - 1), st.integers(min_value=1, max_value=255)),
                    min_size=1, max_size=8).map(apply)


def json_edit(data: bytes, lines: bool) -> st.SearchStrategy[bytes]:
    """One field of the JSON file (or of one line of a .jsonl file) set to a random value or removed."""
    docs = [json.loads(x) for x in data.decode().splitlines()] if lines else [json.loads(data)]

    @st.composite
    def edited(draw: Callable) -> bytes:
        i = draw(st.integers(min_value=0, max_value=len(docs) - 1))
        path = draw(st.sampled_from(json_paths(docs[i])))
        new = edit_json(docs[i], path, draw(JSON_VALUES), draw(st.booleans()))
        out = [*docs[:i], new, *docs[i + 1:]]
        text = "".join(json.dumps(d) + "\n" for d in out) if lines else json.dumps(out[0], indent=2)
        return text.encode()

    return edited()


def parquet_edit(data: bytes) -> st.SearchStrategy[bytes]:
    """The episode file rewritten with a wrong schema: a column dropped, renamed or cast to another type, or rows
    dropped or repeated."""
    table = pq.read_table(pa.BufferReader(data))
    names = table.column_names

    def write(t: pa.Table) -> bytes:
        sink = pa.BufferOutputStream()
        pq.write_table(t, sink)
        return sink.getvalue().to_pybytes()

    def cast(t: pa.Table, name: str, to: pa.DataType) -> bytes:
        at = t.column_names.index(name)
        try:
            col = t.column(at).cast(to, safe=False)
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError):
            col = pa.array([None] * t.num_rows, type=to)
        return write(t.set_column(at, pa.field(name, to), col))

    types = [pa.float64(), pa.float32(), pa.int32(), pa.int64(), pa.string(), pa.bool_(), pa.list_(pa.float64()),
             pa.list_(pa.float32(), 2), pa.binary(), pa.list_(pa.int64())]
    return st.one_of(
        st.sampled_from(names).map(lambda n: write(table.drop([n]))),
        st.sampled_from(names).map(lambda n: write(table.rename_columns([c + "x" if c == n else c for c in names]))),
        st.tuples(st.sampled_from(names), st.sampled_from(types)).map(lambda nt: cast(table, *nt)),
        st.integers(min_value=0, max_value=table.num_rows - 1).map(lambda n: write(table.slice(0, n))),
        st.integers(min_value=1, max_value=3).map(lambda k: write(pa.concat_tables([table] + [table.slice(0, 1)] * k))),
        st.permutations(list(range(table.num_rows))).map(lambda p: write(table.take(p))),
    )


def corruptions(path: Path, bytewise: bool = True) -> st.SearchStrategy[bytes]:
    """Every corruption that applies to ``path``'s kind of file (``bytewise=False``: only the edits that keep it a
    well-formed JSON or parquet file)."""
    data = path.read_bytes()
    kinds = [truncate(data), flip(data)] if bytewise else []
    if path.suffix in (".json", ".jsonl"):
        kinds.append(json_edit(data, lines=path.suffix == ".jsonl"))
    if path.suffix == ".parquet":
        kinds.append(parquet_edit(data))
    return st.one_of(kinds)


# ---- the properties ----------------------------------------------------------------------------------------------
def check_corrupted(original: Path, name: str, data: bytes, values: Callable[[Path], Any]) -> None:
    """Writes ``data`` over ``name`` in a copy of ``original``; loading the copy gives the original's values
    (all of them, or for a dataset those of the episodes it still returns) or raises IlkitError."""
    want = values(original)
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / original.name
        shutil.copytree(original, copy)
        (copy / name).write_bytes(data)
        try:
            got = values(copy)
        except IlkitError as e:
            assert "\n" not in str(e)
            return
    if isinstance(want, dict):  # a policy: all or nothing
        assert want.keys() == got.keys() and all(same(want[k], got[k]) for k in want), "a damaged checkpoint loaded as good"
        return
    assert len(got) <= len(want)  # (a torn last line of the log drops that episode, with a warning)
    for i, (g, w) in enumerate(zip(got, want)):
        bad = [k for k in w if k not in g or not same(g[k], w[k])] + [k for k in g if k not in w]
        assert not bad, f"episode {i} loaded with wrong {bad}"


DATASET_TARGETS = [("state", "meta/info.json"), ("state", "meta/episodes.jsonl"), ("state", "data/episode_000001.parquet"),
                   ("image", "meta/info.json"), ("image", "meta/episodes.jsonl"), ("image", "data/episode_000000.parquet")]


@pytest.mark.parametrize(("kind", "name"), DATASET_TARGETS, ids=[f"{k}:{n}" for k, n in DATASET_TARGETS])
def test_a_corrupted_dataset_loads_the_intact_episodes_or_raises_ilkit_error(originals, kind, name):
    @FUZZ
    @given(data=corruptions(originals[kind] / name))
    def check(data: bytes) -> None:
        check_corrupted(originals[kind], name, data, dataset_values)

    check()


@pytest.mark.parametrize("kind", ["state-unsummed", "image-unsummed"])
def test_without_checksums_a_wrong_parquet_schema_is_still_caught(originals, kind):
    """Episode files with no checksum to check (an older dataset) rewritten with a wrong schema or rows: the
    column, shape, dtype, row count and frame order checks catch each (a flipped value there is undetectable)."""
    name = "data/episode_000000.parquet"

    @FUZZ
    @given(data=corruptions(originals[kind] / name, bytewise=False))
    def check(data: bytes) -> None:
        check_corrupted(originals[kind], name, data, dataset_values)

    check()


@pytest.mark.parametrize("name", ["config.json", "model.safetensors"])
def test_a_corrupted_checkpoint_loads_unchanged_or_raises_ilkit_error(originals, name):
    @FUZZ
    @given(data=corruptions(originals["run"] / name))
    def check(data: bytes) -> None:
        check_corrupted(originals["run"], name, data, policy_values)

    check()


def test_the_property_fails_on_wrong_data(originals):
    """A loader that returned one wrong value for a damaged copy would fail the check (the fuzz tests can fail)."""
    def wrong(root: Path) -> list[dict[str, np.ndarray]]:
        values = dataset_values(root)
        if root != originals["state"]:
            values[1]["obs"] = values[1]["obs"] + np.float32(1e-3)
        return values

    intact = (originals["state"] / "meta" / "info.json").read_bytes()
    with pytest.raises(AssertionError, match=r"episode 1 loaded with wrong \['obs'\]"):
        check_corrupted(originals["state"], "meta/info.json", intact, wrong)


def test_a_feature_removed_from_info_json_is_refused_not_dropped(originals, tmp_path):
    """Found by the long run: with the image feature deleted from info.json, episodes loaded without their images."""
    copy = tmp_path / "image"
    shutil.copytree(originals["image"], copy)
    info = json.loads((copy / "meta" / "info.json").read_text())
    del info["features"][IMAGE]
    (copy / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(IlkitError, match=r"holds feature 'observation.image', which meta/info.json does not declare"):
        Dataset(copy).load_episode(0)
