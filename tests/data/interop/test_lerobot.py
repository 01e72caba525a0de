"""LeRobot export and import: exact round trips in both layouts, the files LeRobot expects, one-line errors for
corrupted folders, and the ``ilkit export lerobot`` / ``ilkit import lerobot`` commands."""

import json
import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from ilkit.data import ACTION, OBS, Dataset, DatasetInfo, Feature
from ilkit.data.interop.lerobot import export_lerobot, import_lerobot
from ilkit.errors import IlkitError

IMAGE = "observation.images.top"
VERSIONS = ["v2.1", "v3.0"]


def make_dataset(root, *, images=False, discrete=False, lengths=(5, 7)):
    """A tiny dataset with every kind of value: random floats, terminal and time-limit ends, tags."""
    action = Feature("int64", (1,), choices=3) if discrete else Feature("float32", (2,))
    features = {OBS: Feature("float32", (3,)), ACTION: action, "observation.velocity": Feature("float64", (2,))}
    if images:
        features[IMAGE] = Feature("uint8", (6, 8, 3), codec="zstd")
    ds = Dataset.create(root, DatasetInfo(env_id="fork-discrete" if discrete else "fork", fps=20, features=features,
                                          extra={"env_kwargs": {"perturb": 0.5}}))
    rng = np.random.default_rng(len(lengths))
    for i, n in enumerate(lengths):
        act = rng.integers(0, 3, size=(n, 1)) if discrete else rng.normal(size=(n, 2)).astype(np.float32)
        extra = {"observation.velocity": rng.normal(size=(n, 2))}
        if images:
            extra[IMAGE] = rng.integers(0, 256, size=(n, 6, 8, 3), dtype=np.uint8)
        ends = np.arange(n) == n - 1
        ds.add_episode(rng.normal(size=(n, 3)).astype(np.float32), act, rng.normal(size=n).astype(np.float32),
                       ends & (i % 2 == 0), ends & (i % 2 == 1), source=("human", "expert")[i % 2],
                       interface=("keyboard", "scripted")[i % 2], success=(True, None)[i % 2], seed=(7, None)[i % 2],
                       tags={"operator": "ana", "take": [i, 2.5]} if i % 2 == 0 else {}, extra=extra)
    return ds


def assert_same(a: Dataset, b: Dataset) -> None:
    assert b.info.to_json() == a.info.to_json()
    assert b.episodes == a.episodes  # index, length, source, interface, success, seed, tags
    for i in range(len(a)):
        x, y = a.load_episode(i), b.load_episode(i)
        for key in ("obs", "action", "reward", "terminated", "truncated"):
            u, v = getattr(x, key), getattr(y, key)
            assert u.dtype == v.dtype and u.shape == v.shape and u.tobytes() == v.tobytes(), (i, key)
        assert x.extra.keys() == y.extra.keys()
        for key in x.extra:
            assert x.extra[key].dtype == y.extra[key].dtype and x.extra[key].tobytes() == y.extra[key].tobytes(), (i, key)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("images, discrete", [(False, False), (True, True)])
def test_a_round_trip_through_lerobot_keeps_every_value(tmp_path, version, images, discrete):
    src = make_dataset(tmp_path / "src", images=images, discrete=discrete)
    rep = export_lerobot(src.root, tmp_path / "lr", version=version)
    assert (rep.version, rep.episodes, rep.frames) == (version, 2, 12)
    back = import_lerobot(tmp_path / "lr", tmp_path / "back")
    assert (back.version, back.episodes, back.frames) == (version, 2, 12)
    assert_same(src, Dataset(tmp_path / "back"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["back", "lr", "src"]  # no staging folder left


def test_v21_layout_is_lerobots(tmp_path):
    src = make_dataset(tmp_path / "src", images=True)
    export_lerobot(src.root, tmp_path / "lr", version="v2.1")
    info = json.loads((tmp_path / "lr/meta/info.json").read_text())
    assert {k: info[k] for k in ("codebase_version", "fps", "total_episodes", "total_frames", "total_tasks", "total_chunks",
                                 "chunks_size", "splits", "video_path")} == {
        "codebase_version": "v2.1", "fps": 20, "total_episodes": 2, "total_frames": 12, "total_tasks": 1, "total_chunks": 1,
        "chunks_size": 1000, "splits": {"train": "0:2"}, "video_path": None}
    assert info["data_path"] == "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
    assert info["features"][IMAGE] == {"dtype": "image", "shape": [6, 8, 3], "names": ["height", "width", "channels"]}
    assert info["features"]["next.reward"] == {"dtype": "float32", "shape": [1], "names": None}
    lines = [json.loads(x) for x in (tmp_path / "lr/meta/episodes.jsonl").read_text().splitlines()]
    assert [(e["episode_index"], e["tasks"], e["length"]) for e in lines] == [(0, ["fork"], 5), (1, ["fork"], 7)]
    assert (tmp_path / "lr/meta/tasks.jsonl").read_text() == '{"task_index": 0, "task": "fork"}\n'
    stats = [json.loads(x) for x in (tmp_path / "lr/meta/episodes_stats.jsonl").read_text().splitlines()]
    image = np.asarray(src.load_episode(1).extra[IMAGE], np.float64)
    for key, exact in (("mean", image.mean((0, 1, 2))), ("std", image.std((0, 1, 2))), ("min", image.min((0, 1, 2))),
                       ("max", image.max((0, 1, 2)))):
        assert np.allclose(np.array(stats[1]["stats"][IMAGE][key]).reshape(3), exact / 255), key
    assert stats[1]["stats"][IMAGE]["count"] == [7] and np.array(stats[1]["stats"][IMAGE]["max"]).shape == (3, 1, 1)
    table = pq.read_table(tmp_path / "lr/data/chunk-000/episode_000001.parquet")
    assert table.column_names == list(info["features"])  # one column per feature, in order
    assert table.column("index").to_pylist() == list(range(5, 12)) and table.column("task_index").to_pylist() == [0] * 7
    assert table.column("next.done").to_pylist() == [False] * 6 + [True]  # a time-limit end is done too
    assert table.column("next.terminated").to_pylist() == [False] * 7 and table.column("next.truncated").to_pylist()[-1]
    assert b'"_type": "Image"' in table.schema.metadata[b"huggingface"]


def test_v30_layout_is_lerobots(tmp_path):
    src = make_dataset(tmp_path / "src", lengths=(5, 7, 3))
    export_lerobot(src.root, tmp_path / "lr", version="v3.0")
    info = json.loads((tmp_path / "lr/meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert (info["total_episodes"], info["total_frames"], info["splits"]) == (3, 15, {"train": "0:3"})
    data = pq.read_table(tmp_path / "lr/data/chunk-000/file-000.parquet")  # every episode in one file
    assert data.column("episode_index").to_pylist() == [0] * 5 + [1] * 7 + [2] * 3
    eps = pq.read_table(tmp_path / "lr/meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(e["dataset_from_index"], e["dataset_to_index"], e["data/file_index"]) for e in eps] == [(0, 5, 0), (5, 12, 0), (12, 15, 0)]
    assert eps[1]["stats/action/count"] == [7] and json.loads(eps[0]["ilkit"])["tags"] == {"operator": "ana", "take": [0, 2.5]}
    obs = src.load_steps().obs.astype(np.float64)
    stats = json.loads((tmp_path / "lr/meta/stats.json").read_text())
    assert np.allclose(stats[OBS]["mean"], obs.mean(0)) and np.allclose(stats[OBS]["std"], obs.std(0))
    assert stats[OBS]["count"] == [15] and np.allclose(stats[OBS]["min"], obs.min(0))
    tasks = pq.read_table(tmp_path / "lr/meta/tasks.parquet")
    assert tasks.to_pylist() == [{"task_index": 0, "__index_level_0__": "fork"}]  # pandas reads it indexed by task
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["__index_level_0__"]


def test_v30_starts_a_new_data_file_past_the_size_limit(tmp_path, monkeypatch):
    import ilkit.data.interop.lerobot as lerobot

    monkeypatch.setattr(lerobot, "DATA_FILE_MB", 1e-4)  # ~100 bytes: one episode a file
    src = make_dataset(tmp_path / "src", lengths=(4, 4, 4))
    export_lerobot(src.root, tmp_path / "lr", version="v3.0")
    assert sorted(p.name for p in (tmp_path / "lr/data/chunk-000").iterdir()) == ["file-000.parquet", "file-001.parquet", "file-002.parquet"]
    import_lerobot(tmp_path / "lr", tmp_path / "back")
    assert_same(src, Dataset(tmp_path / "back"))


def strip_ilkit(root, version):
    """The export as another tool would have written it: no "ilkit" keys, no next.terminated/next.truncated."""
    info = json.loads((root / "meta/info.json").read_text())
    del info["ilkit"], info["features"]["next.terminated"], info["features"]["next.truncated"]
    (root / "meta/info.json").write_text(json.dumps(info))
    data = sorted((root / "data").glob("*/*.parquet"))
    for f in data:
        pq.write_table(pq.read_table(f).drop_columns(["next.terminated", "next.truncated"]), f)
    if version == "v2.1":
        lines = [json.loads(x) for x in (root / "meta/episodes.jsonl").read_text().splitlines()]
        (root / "meta/episodes.jsonl").write_text("".join(json.dumps({k: v for k, v in e.items() if k != "ilkit"}) + "\n" for e in lines))
    else:
        f = root / "meta/episodes/chunk-000/file-000.parquet"
        pq.write_table(pq.read_table(f).drop_columns(["ilkit"]), f)


@pytest.mark.parametrize("version", VERSIONS)
def test_a_dataset_without_ilkit_metadata_imports_as_logged_data(tmp_path, version):
    src = make_dataset(tmp_path / "src", images=True, discrete=True)
    export_lerobot(src.root, tmp_path / "lr", version=version)
    strip_ilkit(tmp_path / "lr", version)
    import_lerobot(tmp_path / "lr", tmp_path / "back")
    back = Dataset(tmp_path / "back")
    assert back.info.env_id == "lerobot" and back.info.action == Feature("int64", (1,))  # (no choices recorded)
    assert back.info.features[IMAGE] == Feature("uint8", (6, 8, 3), codec="zstd")
    assert [(m.source, m.interface, m.tags) for m in back.episodes] == [("logged", "logged", {"lerobot_tasks": ["fork-discrete"]})] * 2
    for i in range(2):
        x, y = src.load_episode(i), back.load_episode(i)
        assert np.array_equal(x.obs, y.obs) and np.array_equal(x.action, y.action) and np.array_equal(x.extra[IMAGE], y.extra[IMAGE])
        assert np.array_equal(y.terminated, x.terminated | x.truncated) and not y.truncated.any()  # next.done: the end


def test_export_refuses_what_lerobot_cannot_hold(tmp_path):
    ds = Dataset.create(tmp_path / "grid", DatasetInfo(env_id="toy", fps=10, features={
        OBS: Feature("float32", (2, 2)), ACTION: Feature("float32", (1,))}))
    ds.add_episode(np.zeros((3, 2, 2), np.float32), np.zeros((3, 1), np.float32))
    with pytest.raises(IlkitError, match=r"feature 'observation.state' has shape \(2, 2\); LeRobot export takes 1-D"):
        export_lerobot(ds.root, tmp_path / "lr")
    with pytest.raises(IlkitError, match=r"^--version 'v2.0': use v2.1 \(LeRobot <= 0.3\) or v3.0"):
        export_lerobot(ds.root, tmp_path / "lr", version="v2.0")
    assert not (tmp_path / "lr").exists()
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "x").write_text("")
    src = make_dataset(tmp_path / "src")
    with pytest.raises(IlkitError, match="--out .*taken already exists"):
        export_lerobot(src.root, tmp_path / "taken")


# ---- corrupted imports: one line naming the file and field, nothing written ------------------------------------
def corrupt_info(root, **changes):
    info = json.loads((root / "meta/info.json").read_text())
    info.update(changes)
    (root / "meta/info.json").write_text(json.dumps(info))


@pytest.fixture(params=VERSIONS)
def exported(request, tmp_path):
    src = make_dataset(tmp_path / "src")
    export_lerobot(src.root, tmp_path / "lr", version=request.param)
    return tmp_path / "lr"


def expect_error(exported, pattern):
    out = exported.parent / "back"
    with pytest.raises(IlkitError, match=pattern) as e:
        import_lerobot(exported, out)
    assert "\n" not in str(e.value)
    assert not out.exists() and not [p for p in exported.parent.iterdir() if p.name.startswith(".back")]


def test_import_without_info_json_fails_in_one_line(exported):
    (exported / "meta/info.json").unlink()
    expect_error(exported, r"LeRobot dataset .*lr: missing meta/info.json \(not a LeRobot dataset\?\)")


def test_import_of_an_unknown_codebase_version_fails(exported):
    corrupt_info(exported, codebase_version="v1.6")
    expect_error(exported, r"meta/info.json: codebase_version 'v1.6' is not one ilkit reads \(v2.0, v2.1, v3.0\)")


@pytest.mark.parametrize("bad", ["../outside/{episode_index}.parquet", "/etc/{episode_index}.parquet"])
def test_a_data_path_that_escapes_the_folder_is_refused(exported, bad):
    outside = exported.parent / "outside"
    outside.mkdir()
    for f in sorted((exported / "data").glob("*/*.parquet")):  # a readable file is there: the path alone is refused
        (outside / f.name).write_bytes(f.read_bytes())
    fields = "{chunk_index}{file_index}" if "v3" in (exported / "meta/info.json").read_text() else "{episode_chunk}"
    corrupt_info(exported, data_path=bad.replace("{episode_index}", fields))
    expect_error(exported, r"meta/info.json data_path: path '.*' leaves the dataset folder")


def test_a_data_file_linked_out_of_the_folder_is_refused(exported):
    data = sorted((exported / "data").glob("*/*.parquet"))[0]
    outside = exported.parent / "elsewhere.parquet"
    data.rename(outside)
    os.symlink(outside, data)
    expect_error(exported, r"path 'data/chunk-000/.*\.parquet' is a link that leads out of the dataset folder")


def test_a_data_path_with_lookups_is_refused(exported):
    corrupt_info(exported, data_path="data/{episode_index.__class__}.parquet")
    expect_error(exported, r"meta/info.json: data_path '.*' uses \{episode_index.__class__\}")


def test_missing_columns_and_wrong_counts_are_named(exported):
    f = sorted((exported / "data").glob("*/*.parquet"))[0]
    pq.write_table(pq.read_table(f).drop_columns(["observation.velocity"]), f)
    expect_error(exported, r"data/chunk-000/.*\.parquet: no column 'observation.velocity' \(a feature in meta/info.json\)")
    corrupt_info(exported, total_frames=13)
    expect_error(exported, r"meta/info.json: total_frames is 13 but the episodes' lengths sum to 12")


def test_bad_episode_metadata_is_named(exported):
    if (exported / "meta/episodes.jsonl").exists():
        lines = (exported / "meta/episodes.jsonl").read_text().splitlines()
        row = json.loads(lines[1])
        row["ilkit"]["interface"] = "telepathy"
        (exported / "meta/episodes.jsonl").write_text(lines[0] + "\n" + json.dumps(row) + "\n")
        expect_error(exported, r"meta/episodes.jsonl line 2: ilkit: episode interface 'telepathy' is not one of")
    else:
        f = exported / "meta/episodes/chunk-000/file-000.parquet"
        table = pq.read_table(f)
        i = table.column_names.index("dataset_to_index")
        pq.write_table(table.set_column(i, "dataset_to_index", pa.array([5, 11])), f)
        expect_error(exported, r"meta/episodes/chunk-000/file-000.parquet episode 1: dataset_from_index..dataset_to_index spans 6")


def test_a_bad_frame_found_late_leaves_nothing(exported):
    f = sorted((exported / "data").glob("*/*.parquet"))[-1]
    table = pq.read_table(f)
    i = table.column_names.index("frame_index")
    frames = table.column(i).to_numpy().copy()
    frames[-1] = 99
    pq.write_table(table.set_column(i, "frame_index", pa.array(frames)), f)
    expect_error(exported, r"episode 1: column frame_index is not 0..6 in order")


# ---- the commands -------------------------------------------------------------------------------------------
def test_the_export_and_import_commands(tmp_path):
    from ilkit.cli import app

    src = make_dataset(tmp_path / "src", discrete=True)
    res = CliRunner().invoke(app, ["export", "lerobot", str(src.root), "--out", str(tmp_path / "lr"), "--version", "2.1", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.splitlines()[-1]) == {"path": str(tmp_path / "lr"), "version": "v2.1", "episodes": 2, "frames": 12}
    res = CliRunner().invoke(app, ["import", "lerobot", str(tmp_path / "lr"), "--out", str(tmp_path / "back")])
    assert res.exit_code == 0 and res.output.startswith("imported 2 episodes (12 frames) from LeRobot v2.1 into")
    assert_same(src, Dataset(tmp_path / "back"))
    res = CliRunner().invoke(app, ["import", "lerobot", str(tmp_path / "nothing"), "--out", str(tmp_path / "b2")])
    assert isinstance(res.exception, IlkitError) and "no such folder" in str(res.exception)


@pytest.mark.parametrize("dtype, message", [("video", "is stored as video; ilkit imports LeRobot image features, not videos"),
                                            ("string", "feature dtype 'string' is not one of")])
def test_features_ilkit_cannot_hold_are_named(exported, dtype, message):
    info = json.loads((exported / "meta/info.json").read_text())
    info["features"]["observation.images.side"] = {"dtype": dtype, "shape": [6, 8, 3] if dtype == "video" else [1], "names": None}
    (exported / "meta/info.json").write_text(json.dumps(info))
    expect_error(exported, rf"meta/info.json: feature 'observation.images.side'.*{message}")
