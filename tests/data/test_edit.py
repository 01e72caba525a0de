import json
import os
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import ilkit.data.edit as edit
from ilkit.data import ACTION, OBS, Dataset, DatasetInfo, Feature
from ilkit.data.dataset import edit_backup_path
from ilkit.data.edit import delete_episodes
from ilkit.errors import IlkitError

LENGTHS = (5, 6, 7, 8, 9)


def make_dataset(root: Path) -> Dataset:
    """Five episodes (seeds 10..14, obs filled with the episode's number), an unknown jsonl key on
    episode 3, and files the dataset does not know about."""
    info = DatasetInfo(env_id="toy", fps=10, features={OBS: Feature("float32", (3,)), ACTION: Feature("float32", (2,))},
                       extra={"env_kwargs": {"a": 1}})
    ds = Dataset.create(root, info)
    for i, n in enumerate(LENGTHS):
        ds.add_episode(np.full((n, 3), i, np.float32), np.full((n, 2), -i, np.float32), success=i % 2 == 0, seed=10 + i,
                       source="human", interface="keyboard", tags={"n": i, "nested": {"x": [i, 0.1]}})
    jsonl = root / "meta" / "episodes.jsonl"
    lines = jsonl.read_text().splitlines()
    lines[3] = lines[3][:-1] + ',"operator":"ann"}'
    jsonl.write_text("\n".join(lines) + "\n")
    (root / "notes.txt").write_text("kept as is\n")
    (root / "meta" / "stats.json").write_text("{}\n")
    (root / "media").mkdir()
    (root / "media" / "clip.bin").write_bytes(b"\x00\x01")
    return Dataset(root)


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (relative path -> bytes)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def siblings(root: Path) -> list[str]:
    return sorted(os.listdir(root.parent))


def test_delete_renumbers_and_keeps_everything_else(tmp_path):
    root = tmp_path / "d"
    make_dataset(root)
    before = snapshot(root)
    rep = delete_episodes(root, [3, 1])
    assert (rep.kept, rep.deleted, rep.steps_before, rep.steps_after) == (3, [1, 3], 35, 5 + 7 + 9)
    assert rep.path == str(root) and rep.swap == "exchange"
    ds = Dataset(root)
    assert ds.problems == [] and len(ds) == 3 and ds.num_steps == 21
    for new, old in enumerate((0, 2, 4)):
        m = ds.episodes[new]
        assert (m.index, m.length, m.seed, m.success, m.source, m.interface) == (new, LENGTHS[old], 10 + old, old % 2 == 0,
                                                                                "human", "keyboard")
        assert m.tags == {"n": old, "nested": {"x": [old, 0.1]}}
        ep = ds.load_episode(new)
        assert np.all(ep.obs == old) and np.all(ep.action == -old)
        assert pq.read_table(ds.episode_path(new)).column("episode_index").to_pylist() == [new] * LENGTHS[old]
    after = snapshot(root)
    assert sorted(after) == sorted(k for k in before if k not in ("data/episode_000003.parquet", "data/episode_000004.parquet"))
    for name in ("meta/info.json", "meta/stats.json", "notes.txt", "media/clip.bin", "data/episode_000000.parquet"):
        assert after[name] == before[name]
    old_lines, new_lines = before["meta/episodes.jsonl"].splitlines(), after["meta/episodes.jsonl"].splitlines()
    assert new_lines[0] == old_lines[0]  # an episode that keeps its index keeps its line byte for byte
    moved = [json.loads(x) for x in new_lines[1:]]  # the line as it was but for its index, and the rewritten file's checksum
    assert moved == [{**json.loads(old_lines[i]), "index": new, "crc32": moved[new - 1]["crc32"]} for new, i in ((1, 2), (2, 4))]
    assert [m["crc32"] for m in moved] == [zlib.crc32((root / "data" / f"episode_00000{n}.parquet").read_bytes()) for n in (1, 2)]
    assert siblings(root) == ["d"], "no staging copy or backup is left"
    assert delete_episodes(root, [1]).kept == 2 and Dataset(root).episodes[1].seed == 14


def test_an_unknown_jsonl_key_is_kept(tmp_path):
    root = tmp_path / "d"
    make_dataset(root)
    delete_episodes(root, [0])
    lines = [json.loads(x) for x in (root / "meta" / "episodes.jsonl").read_text().splitlines()]
    assert lines[2] == {**lines[2], "index": 2, "seed": 13, "operator": "ann"}


@pytest.mark.parametrize("indices, message", [
    ([], "no episodes to delete were given"),
    ([2, 2], "episode 2 is listed twice"),
    ([1, 5], "no episode 5 (it has 5: 0..4); nothing was deleted"),
    ([-1], "no episode -1 (it has 5"),
    ([0, 1, 2, 3, 4], "deleting all 5 episodes would leave no dataset; remove the directory instead"),
])
def test_a_wrong_index_is_one_line_and_deletes_nothing(tmp_path, indices, message):
    root = tmp_path / "d"
    make_dataset(root)
    before = snapshot(root)
    with pytest.raises(IlkitError) as e:
        delete_episodes(root, indices)
    assert message in str(e.value) and f"dataset {root}" in str(e.value) and "\n" not in str(e.value)
    assert snapshot(root) == before and siblings(root) == ["d"]


def test_a_dataset_with_load_problems_is_refused(tmp_path):
    root = tmp_path / "d"
    make_dataset(root)
    (root / "data" / ".episode_000005.parquet.tmp").write_bytes(b"half")
    before = snapshot(root)
    with pytest.raises(IlkitError, match=r"fix this before editing \(nothing was deleted\): data/.episode_000005.parquet.tmp"):
        delete_episodes(root, [0])
    assert snapshot(root) == before and siblings(root) == ["d"]


def test_a_left_backup_is_refused(tmp_path):
    root = tmp_path / "d"
    make_dataset(root)
    edit_backup_path(root).mkdir()
    with pytest.raises(IlkitError, match="left by an interrupted edit"):
        delete_episodes(root, [0])
    assert len(Dataset(root)) == 5


def test_the_two_rename_fallback(tmp_path, monkeypatch):
    monkeypatch.setattr(edit, "_exchange", lambda a, b: False)
    root = tmp_path / "d"
    make_dataset(root)
    rep = delete_episodes(root, [4])
    assert rep.swap == "rename" and [m.seed for m in Dataset(root).episodes] == [10, 11, 12, 13]
    assert siblings(root) == ["d"]


def test_a_symlinked_dataset_is_edited_where_it_lives(tmp_path):
    real = tmp_path / "real"
    make_dataset(real)
    (tmp_path / "link").symlink_to(real)
    assert delete_episodes(tmp_path / "link", [0]).path == str(tmp_path / "link")
    assert (tmp_path / "link").is_symlink() and len(Dataset(real)) == 4 and sorted(os.listdir(tmp_path)) == ["link", "real"]


@pytest.mark.parametrize("fail", ["build", "verify", "exchange", "second rename"])
def test_an_error_at_any_stage_leaves_the_original_as_it_was(tmp_path, monkeypatch, fail):
    root = tmp_path / "d"
    make_dataset(root)
    before = snapshot(root)

    def boom(*args, **kwargs):
        raise OSError(28, "No space left on device")

    if fail == "build":
        monkeypatch.setattr(edit.pq, "write_table", boom)
    elif fail == "verify":
        monkeypatch.setattr(edit, "_verify", lambda *a: (_ for _ in ()).throw(IlkitError("the edited copy failed its check")))
    elif fail == "exchange":
        monkeypatch.setattr(edit, "_exchange", boom)
    else:
        real_rename, calls = os.rename, []
        monkeypatch.setattr(edit, "_exchange", lambda a, b: False)

        def rename(src, dst):
            calls.append(src)
            if len(calls) == 2:
                boom()
            real_rename(src, dst)

        monkeypatch.setattr(edit.os, "rename", rename)
    with pytest.raises((OSError, IlkitError)):
        delete_episodes(root, [1])
    assert snapshot(root) == before and siblings(root) == ["d"]


KILLED = textwrap.dedent(
    """
    import os, sys
    import ilkit.data.edit as edit
    stage = sys.argv[2]
    die = lambda *a, **k: os._exit(9)
    if stage == "build":  # halfway through writing the copy
        edit.pq.write_table = die
    elif stage == "after exchange":  # swapped, the old copy not yet removed
        edit.shutil.rmtree = die
    else:  # between the fallback's two renames
        edit._exchange = lambda a, b: False
        rename = os.rename
        def once(src, dst):
            rename(src, dst)
            os._exit(9)
        edit.os.rename = once
    edit.delete_episodes(sys.argv[1], [1, 3])
    """
)


@pytest.mark.parametrize("stage", ["build", "after exchange", "between renames"])
def test_a_kill_at_any_stage_leaves_the_original_or_the_complete_edit(tmp_path, stage):
    root = tmp_path / "d"
    make_dataset(root)
    before = snapshot(root)
    proc = subprocess.run([sys.executable, "-c", KILLED, str(root), stage], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 9, proc.stderr
    leftovers = [tmp_path / n for n in siblings(root) if n not in ("d", ".d.edit-backup")]
    assert len(leftovers) == 1 and leftovers[0].name.startswith(".d.edit-")
    if stage == "build":
        assert snapshot(root) == before
    elif stage == "after exchange":
        assert [m.seed for m in Dataset(root).episodes] == [10, 12, 14] and Dataset(root).problems == []
        assert snapshot(leftovers[0]) == before  # the old copy, whole
    else:
        assert not root.exists() and snapshot(edit_backup_path(root)) == before
        with pytest.raises(IlkitError, match=rf"an edit was interrupted: the original is at {edit_backup_path(root)}"):
            Dataset(root)
        assert [m.seed for m in Dataset(leftovers[0]).episodes] == [10, 12, 14]  # the edited copy is complete too
        edit_backup_path(root).rename(root)
    if stage != "after exchange":
        assert snapshot(root) == before
    delete_episodes(root, [0])  # a later edit is not blocked by a stale staging copy
    assert len(Dataset(root)) == (2 if stage == "after exchange" else 4)


APPENDER = textwrap.dedent(
    """
    import sys, numpy as np
    from ilkit.data import Dataset
    ds = Dataset(sys.argv[1])
    for i in range(40):
        ds.add_episode(np.full((20, 3), 99, np.float32), np.zeros((20, 2), np.float32), seed=1000 + i)
        print(i, flush=True)
    """
)


def test_a_concurrent_writer_appends_after_the_kept_episodes(tmp_path):
    root = tmp_path / "d"
    make_dataset(root)
    proc = subprocess.Popen([sys.executable, "-c", APPENDER, str(root)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "0"  # appending
    for _ in range(3):  # each edit renumbers under the writer, which holds a Dataset opened before them all
        delete_episodes(root, [0])
    proc.stdout.read()
    assert proc.wait(timeout=120) == 0
    ds = Dataset(root)
    assert ds.problems == [] and [m.index for m in ds.episodes] == list(range(len(ds)))
    assert [m.seed for m in ds.episodes] == [13, 14] + [1000 + i for i in range(40)]
    assert all(np.all(ds.load_episode(i).obs == 99) for i in range(2, len(ds)))


def test_an_edit_queued_behind_another_is_refused(tmp_path):
    import shutil
    import threading
    import time

    from ilkit.data.lock import lock_file

    root = tmp_path / "d"
    make_dataset(root)
    jsonl = root / "meta" / "episodes.jsonl"
    errors: list[Exception] = []
    with open(jsonl, "ab") as held:
        lock_file(held)  # as an edit in progress holds it
        waiting = threading.Thread(target=lambda: _catch(errors, delete_episodes, root, [0]))
        waiting.start()
        time.sleep(0.5)  # the second edit is now waiting for the lock on this file
        shutil.copy(jsonl, jsonl.with_suffix(".new"))
        os.replace(jsonl.with_suffix(".new"), jsonl)  # the first edit swaps in a new episodes.jsonl
    waiting.join(timeout=30)
    assert len(errors) == 1 and "was edited by another process while this edit waited" in str(errors[0])
    assert len(Dataset(root)) == 5


def _catch(errors: list, fn, *args) -> None:
    try:
        fn(*args)
    except Exception as e:  # noqa: BLE001 - handed to the test thread
        errors.append(e)
