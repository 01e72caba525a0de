import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from ilkit.data import ACTION, OBS, Dataset, DatasetInfo, Feature
from ilkit.errors import IlkitError


def make_info(discrete: bool = False) -> DatasetInfo:
    action = Feature("int64", (1,), choices=3) if discrete else Feature("float32", (2,))
    return DatasetInfo(env_id="toy", fps=10, features={OBS: Feature("float32", (3,)), ACTION: action})


def episode(n: int, seed: int = 0, discrete: bool = False):
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, 3)).astype(np.float32)
    act = rng.integers(0, 3, size=(n, 1)) if discrete else rng.normal(size=(n, 2)).astype(np.float32)
    return obs, act


def test_round_trip(tmp_path):
    ds = Dataset.create(tmp_path / "d", make_info())
    written = [episode(n, seed=n) for n in (5, 7, 3)]
    for i, (o, a) in enumerate(written):
        ds.add_episode(o, a, reward=np.arange(len(a), dtype=np.float32), source="human", interface="keyboard",
                       success=i % 2 == 0, seed=i, tags={"note": "x"})
    again = Dataset(tmp_path / "d")
    assert len(again) == 3 and again.num_steps == 15 and again.problems == []
    for i, (o, a) in enumerate(written):
        ep = again.load_episode(i)
        np.testing.assert_array_equal(ep.obs, o)
        np.testing.assert_array_equal(ep.action, a)
        np.testing.assert_array_equal(ep.reward, np.arange(len(a)))
        assert ep.meta.source == "human" and ep.meta.interface == "keyboard" and ep.meta.seed == i
        assert ep.meta.success == (i % 2 == 0) and ep.meta.tags == {"note": "x"}
    steps = again.load_steps()
    assert steps.obs.shape == (15, 3) and list(steps.starts) == [0, 5, 12] and list(steps.ends) == [4, 11, 14]
    summary = again.summary()
    assert summary["sources"] == {"human": 3} and summary["interfaces"] == {"keyboard": 3}
    assert summary["success_rate"] == pytest.approx(2 / 3)


def test_parquet_is_readable_by_plain_pyarrow(tmp_path):
    import pyarrow.parquet as pq

    ds = Dataset.create(tmp_path / "d", make_info())
    o, a = episode(4)
    ds.add_episode(o, a)
    table = pq.read_table(tmp_path / "d" / "data" / "episode_000000.parquet")
    for col in (OBS, ACTION, "reward", "terminated", "truncated", "timestamp", "frame_index"):
        assert col in table.column_names
    assert table.column("frame_index").to_pylist() == [0, 1, 2, 3]
    assert table.column("timestamp").to_pylist() == pytest.approx([0.0, 0.1, 0.2, 0.3])
    info = json.loads((tmp_path / "d" / "meta" / "info.json").read_text())
    assert info["features"][ACTION] == {"dtype": "float32", "shape": [2]}


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda o, a: (o, a.astype(np.float32) * np.nan), "NaN or inf"),
        (lambda o, a: (o[:, :2], a), "shape"),
        (lambda o, a: (o[:0], a[:0]), "empty episode"),
        (lambda o, a: (o, (a > 0).astype(np.int64)), "dtype"),
    ],
)
def test_write_validation(tmp_path, mutate, message):
    ds = Dataset.create(tmp_path / "d", make_info())
    o, a = mutate(*episode(5))
    with pytest.raises(IlkitError, match=message) as err:
        ds.add_episode(o, a)
    assert "episode 0" in str(err.value) and "\n" not in str(err.value)
    assert len(Dataset(tmp_path / "d")) == 0


def test_discrete_action_out_of_range(tmp_path):
    ds = Dataset.create(tmp_path / "d", make_info(discrete=True))
    o, a = episode(5, discrete=True)
    ds.add_episode(o, a)
    a[2] = 3
    with pytest.raises(IlkitError, match=r"episode 1: action has value 3 outside 0..2"):
        ds.add_episode(o, a)


def test_load_validation_names_episode_and_field(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    ds = Dataset.create(tmp_path / "d", make_info())
    o, a = episode(5)
    ds.add_episode(o, a)
    path = tmp_path / "d" / "data" / "episode_000000.parquet"
    table = pq.read_table(path)
    bad = np.asarray(table.column(OBS).combine_chunks().flatten()).copy()
    bad[4] = np.inf
    table = table.set_column(table.column_names.index(OBS), OBS, pa.FixedSizeListArray.from_arrays(pa.array(bad), 3))
    pq.write_table(table, path)
    with pytest.raises(IlkitError, match=r"episode 0: cannot read data/episode_000000.parquet: it does not match its checksum"):
        Dataset(tmp_path / "d").load_episode(0)
    log = tmp_path / "d" / "meta" / "episodes.jsonl"  # without its checksum (as an older ilkit wrote), value by value
    log.write_text(json.dumps({k: v for k, v in json.loads(log.read_text()).items() if k != "crc32"}) + "\n")
    with pytest.raises(IlkitError, match=r"episode 0: observation.state has NaN or inf at step 1"):
        Dataset(tmp_path / "d").load_episode(0)


def test_every_committed_file_carries_its_checksum_and_an_edit_keeps_them_right(tmp_path):
    import zlib

    from ilkit.data.edit import delete_episodes

    ds = Dataset.create(tmp_path / "d", make_info())
    for n in (3, 4, 5):
        ds.add_episode(*episode(n))
    delete_episodes(tmp_path / "d", [0])  # episodes 1 and 2 are rewritten as 0 and 1
    again = Dataset(tmp_path / "d")
    assert [m.length for m in again.episodes] == [4, 5]
    for m in again.episodes:
        assert m.crc32 == zlib.crc32(again.episode_path(m.index).read_bytes())
        assert len(again.load_episode(m.index)) == m.length


def test_leftovers_of_a_crash_are_reported_and_ignored(tmp_path):
    ds = Dataset.create(tmp_path / "d", make_info())
    for i in range(2):
        ds.add_episode(*episode(4, seed=i))
    root = tmp_path / "d"
    # what a kill leaves behind: a half-written temp file, an uncommitted episode, a cut jsonl line
    (root / "data" / ".episode_000003.parquet.tmp").write_bytes(b"PAR1 half")
    (root / "data" / "episode_000002.parquet").write_bytes((root / "data" / "episode_000001.parquet").read_bytes())
    with open(root / "meta" / "episodes.jsonl", "ab") as f:
        f.write(b'{"index":2,"length":4,"sou')
    again = Dataset(root)
    assert len(again) == 2
    assert len(again.problems) == 3
    assert any("truncated last line" in p for p in again.problems)
    assert any(".episode_000003.parquet.tmp" in p for p in again.problems)
    assert any("episode_000002.parquet" in p and "not committed" in p for p in again.problems)
    # appending repairs the cut line and continues with index 2
    again.add_episode(*episode(6, seed=9))
    final = Dataset(root)
    assert len(final) == 3 and final.episodes[2].length == 6
    assert not any("truncated" in p for p in final.problems)
    np.testing.assert_array_equal(final.load_episode(2).obs, episode(6, seed=9)[0])


def test_corrupt_middle_line_is_an_error(tmp_path):
    ds = Dataset.create(tmp_path / "d", make_info())
    for i in range(3):
        ds.add_episode(*episode(4, seed=i))
    path = tmp_path / "d" / "meta" / "episodes.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    lines[1] = "garbage\n"
    path.write_text("".join(lines))
    with pytest.raises(IlkitError, match="line 2 is corrupt"):
        Dataset(tmp_path / "d")


@pytest.mark.parametrize("line, message", [
    ('{"index":2,"length":4,"source":"teleop","interface":"scripted"}', "source 'teleop'"),
    ('{"index":2}', "line 3 is corrupt"),
    ('{"index":"2","length":4}', "index = '2' is not an integer"),
    ('{"index":2,"length":"4"}', "length = '4' is not an integer"),
    ('{"index":2,"length":4,"success":"no"}', "success = 'no'"),
])
def test_a_complete_last_line_that_breaks_the_schema_is_an_error_not_a_torn_write(tmp_path, line, message):
    # a torn write leaves bytes that are not JSON; a whole, parsable line is data, and must never be
    # dropped (the next append would overwrite its episode file)
    ds = Dataset.create(tmp_path / "d", make_info())
    for i in range(3):
        ds.add_episode(*episode(4, seed=i))
    path = tmp_path / "d" / "meta" / "episodes.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    lines[2] = line + "\n"
    path.write_text("".join(lines))
    with pytest.raises(IlkitError, match=message):
        Dataset(tmp_path / "d")


def test_stored_dtype_must_match_the_declared_one(tmp_path):
    ds = Dataset.create(tmp_path / "d", make_info())
    ds.add_episode(*episode(4))
    info = tmp_path / "d" / "meta" / "info.json"
    raw = json.loads(info.read_text())
    raw["features"][OBS]["dtype"] = "int64"  # the parquet holds floats: reading must not truncate them
    info.write_text(json.dumps(raw))
    with pytest.raises(IlkitError, match="observation.state has dtype float32 but the dataset declares int64"):
        Dataset(tmp_path / "d").load_episode(0)


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.update(features=[]), "'features' must be a JSON object"),
    (lambda d: d.update(extra="x"), "'extra' must be a JSON object"),
    (lambda d: d["features"].update(reward={"dtype": "float32", "shape": [1]}), "'reward' are columns every episode has"),
    (lambda d: d["features"][OBS].update(shape=[6.7]), r"shape \[6.7\] is not a list of integers"),
])
def test_malformed_info_json_fields(tmp_path, mutate, message):
    Dataset.create(tmp_path / "d", make_info())
    info = tmp_path / "d" / "meta" / "info.json"
    raw = json.loads(info.read_text())
    mutate(raw)
    info.write_text(json.dumps(raw))
    with pytest.raises(IlkitError, match=message):
        Dataset(tmp_path / "d")


def test_create_refuses_a_directory_that_holds_other_files(tmp_path):
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("x")
    with pytest.raises(IlkitError, match="holds files but no dataset"):
        Dataset.create(tmp_path / "notes", make_info())
    (tmp_path / "empty").mkdir()
    assert len(Dataset.create(tmp_path / "empty", make_info())) == 0


def test_missing_directory_and_info(tmp_path):
    with pytest.raises(IlkitError, match="no such directory"):
        Dataset(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(IlkitError, match="missing meta/info.json"):
        Dataset(tmp_path / "empty")


WRITER = textwrap.dedent(
    """
    import sys, numpy as np
    from ilkit.data import Dataset, DatasetInfo, Feature, OBS, ACTION
    info = DatasetInfo(env_id="toy", fps=10, features={OBS: Feature("float32", (64,)), ACTION: Feature("float32", (8,))})
    ds = Dataset.create(sys.argv[1], info)
    i = 0
    while True:
        n = 2000
        ds.add_episode(np.full((n, 64), i, np.float32), np.full((n, 8), i, np.float32), seed=i)
        print(i, flush=True)
        i += 1
    """
)


def test_killed_writer_loses_at_most_the_episode_in_progress(tmp_path):
    root = tmp_path / "d"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(root)], stdout=subprocess.PIPE, text=True)
    committed = -1
    deadline = time.time() + 60
    while committed < 3 and time.time() < deadline:
        committed = int(proc.stdout.readline())
    time.sleep(0.013)  # land somewhere inside the next write
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    ds = Dataset(root)
    assert len(ds) >= committed + 1  # everything reported as committed is there
    for i in range(len(ds)):
        ep = ds.load_episode(i)
        assert ep.meta.seed == i and np.all(ep.obs == i) and len(ep) == 2000
    ds.add_episode(np.zeros((3, 64), np.float32), np.zeros((3, 8), np.float32))
    assert len(Dataset(root)) == len(ds)


def test_two_writer_objects_take_turns_without_sharing_an_index(tmp_path):
    first = Dataset.create(tmp_path / "d", make_info())
    second = Dataset(tmp_path / "d")  # opened before the first wrote anything
    for i in range(3):
        first.add_episode(*episode(4, seed=2 * i), seed=2 * i)
        second.add_episode(*episode(5, seed=2 * i + 1), seed=2 * i + 1)
    again = Dataset(tmp_path / "d")
    assert [m.index for m in again.episodes] == list(range(6)) and again.problems == []
    for i in range(6):
        np.testing.assert_array_equal(again.load_episode(i).obs, episode(4 + i % 2, seed=i)[0])


APPENDER = textwrap.dedent(
    """
    import sys, numpy as np
    from ilkit.data import Dataset
    ds = Dataset(sys.argv[1])
    me = int(sys.argv[2])
    print("ready", flush=True)
    sys.stdin.readline()  # both start appending together
    for i in range(25):
        ds.add_episode(np.full((50, 3), me, np.float32), np.full((50, 2), i, np.float32), seed=1000 * me + i)
    """
)


def test_two_processes_appending_at_once_keep_every_episode(tmp_path):
    Dataset.create(tmp_path / "d", make_info())
    procs = [subprocess.Popen([sys.executable, "-c", APPENDER, str(tmp_path / "d"), str(me)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True) for me in (1, 2)]
    assert [p.stdout.readline().strip() for p in procs] == ["ready", "ready"]  # both opened the empty dataset
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    ds = Dataset(tmp_path / "d")
    assert len(ds) == 50 and ds.problems == []
    for me in (1, 2):  # each writer's episodes, in its own order, with their own data
        mine = [m for m in ds.episodes if m.seed // 1000 == me]
        assert [m.seed % 1000 for m in mine] == list(range(25))
        for m in mine:
            ep = ds.load_episode(m.index)
            assert np.all(ep.obs == me) and np.all(ep.action == m.seed % 1000)
