"""Image columns: codecs round-trip byte for byte, are recorded in info.json, and old datasets still read."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from ilkit.data import ACTION, OBS, Dataset, DatasetInfo, Feature
from ilkit.data.edit import delete_episodes
from ilkit.errors import IlkitError

IMAGE = "observation.image"
CODECS = [None, "zstd"]  # every lossless codec, and the default list column


def make_info(codec):
    return DatasetInfo(env_id="toy", fps=10, features={OBS: Feature("float32", (3,)), ACTION: Feature("float32", (2,)),
                                                       IMAGE: Feature("uint8", (32, 32, 3), codec=codec)})


def frames(n, seed):
    """Frames like a rendered scene: a flat background, a moving square, and low-bit noise so no two match."""
    rng = np.random.default_rng(seed)
    img = np.full((n, 32, 32, 3), 240, dtype=np.uint8)
    for t in range(n):
        img[t, t:t + 8, 2 * t % 24:2 * t % 24 + 8] = (60, 90, 200)
    return img ^ rng.integers(0, 4, size=img.shape, dtype=np.uint8)


def write(root, codec, lengths=(10, 10)):
    ds = Dataset.create(root, make_info(codec))
    written = [frames(n, seed=i) for i, n in enumerate(lengths)]
    for img in written:
        n = len(img)
        ds.add_episode(np.zeros((n, 3), np.float32), np.zeros((n, 2), np.float32), extra={IMAGE: img})
    return ds, written


@pytest.mark.parametrize("codec", CODECS)
def test_an_image_episode_round_trips_byte_for_byte(tmp_path, codec):
    _, written = write(tmp_path / "d", codec)
    again = Dataset(tmp_path / "d")
    for i, img in enumerate(written):
        back = again.load_episode(i).extra[IMAGE]
        assert back.dtype == np.uint8 and back.shape == img.shape and back.tobytes() == img.tobytes()


def test_the_codec_is_recorded_in_info_json_and_used_in_the_file(tmp_path):
    ds, _ = write(tmp_path / "d", "zstd")
    info = json.loads((tmp_path / "d" / "meta" / "info.json").read_text())
    assert info["features"][IMAGE] == {"dtype": "uint8", "shape": [32, 32, 3], "codec": "zstd"}
    assert "codec" not in info["features"][OBS]
    meta = pq.read_metadata(ds.episode_path(0)).row_group(0)
    by_path = {meta.column(i).path_in_schema: meta.column(i) for i in range(meta.num_columns)}
    assert by_path[IMAGE].compression == "ZSTD" and "RLE_DICTIONARY" not in by_path[IMAGE].encodings
    assert not by_path[IMAGE].is_stats_set  # (min/max would hold two whole frames)
    # the other columns are written as before codecs existed
    assert by_path[f"{OBS}.list.element"].compression == "SNAPPY" and "RLE_DICTIONARY" in by_path["reward"].encodings
    assert pq.read_schema(ds.episode_path(0)).field(IMAGE).type.byte_width == 32 * 32 * 3


@pytest.mark.parametrize("bad, message", [("webp", "feature codec 'webp' is not one of zstd"),
                                          ("zstd-float", "feature codec 'zstd' is for uint8 features")])
def test_an_unknown_or_misplaced_codec_is_a_one_line_error(bad, message):
    with pytest.raises(IlkitError, match=message) as e:
        Feature("float32", (3,), codec="zstd") if bad == "zstd-float" else Feature("uint8", (4, 4, 3), codec=bad)
    assert "\n" not in str(e.value)


def test_an_unknown_codec_in_info_json_is_a_one_line_error(tmp_path):
    write(tmp_path / "d", "zstd")
    path = tmp_path / "d" / "meta" / "info.json"
    path.write_text(path.read_text().replace('"zstd"', '"h265"'))
    with pytest.raises(IlkitError, match=r"meta/info.json: .*feature codec 'h265' is not one of zstd") as e:
        Dataset(tmp_path / "d")
    assert "\n" not in str(e.value)


def test_an_old_dataset_without_the_field_still_loads(tmp_path):
    _, written = write(tmp_path / "d", None)
    info = json.loads((tmp_path / "d" / "meta" / "info.json").read_text())
    assert "codec" not in info["features"][IMAGE]
    ds = Dataset(tmp_path / "d")
    assert ds.info.features[IMAGE].codec is None
    assert ds.load_episode(1).extra[IMAGE].tobytes() == written[1].tobytes()
    assert pq.read_schema(ds.episode_path(0)).field(IMAGE).type.value_type == "uint8"  # still a list of uint8


def test_appending_with_a_codec_to_an_old_dataset_keeps_its_codec(tmp_path):
    write(tmp_path / "d", None, lengths=(10,))
    ds = Dataset.create(tmp_path / "d", make_info("zstd"), exist_ok=True)  # e.g. the recorder's --resume
    assert ds.info.features[IMAGE].codec is None
    img = frames(6, seed=9)
    ds.add_episode(np.zeros((6, 3), np.float32), np.zeros((6, 2), np.float32), extra={IMAGE: img})
    assert Dataset(tmp_path / "d").load_episode(1).extra[IMAGE].tobytes() == img.tobytes()


@pytest.mark.parametrize("codec", CODECS)
def test_load_column_returns_frames_in_step_order(tmp_path, codec):
    ds, written = write(tmp_path / "d", codec, lengths=(10, 7, 4))
    np.testing.assert_array_equal(ds.load_column(IMAGE), np.concatenate(written))
    picked = ds.load_column(IMAGE, [2, 0])
    assert picked.dtype == np.uint8 and picked.flags.writeable
    np.testing.assert_array_equal(picked, np.concatenate([written[2], written[0]]))
    steps = ds.load_steps([2, 0])  # same rows as the step arrays a window sampler indexes
    assert len(steps.obs) == len(picked) and list(steps.starts) == [0, 4]
    np.testing.assert_array_equal(ds.load_column(OBS, [2, 0]), steps.obs)


def test_load_column_names_an_unknown_feature_or_episode(tmp_path):
    ds, _ = write(tmp_path / "d", "zstd")
    with pytest.raises(IlkitError, match="no feature 'observation.depth'"):
        ds.load_column("observation.depth")
    with pytest.raises(IlkitError, match="no episode 5 \\(it has 2\\)"):
        ds.load_column(IMAGE, [0, 5])


def test_a_frame_size_that_disagrees_with_the_schema_is_an_error(tmp_path):
    ds, _ = write(tmp_path / "d", "zstd")
    info = json.loads((tmp_path / "d" / "meta" / "info.json").read_text())
    info["features"][IMAGE]["shape"] = [16, 32, 3]
    (tmp_path / "d" / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(IlkitError, match="episode 0: observation.image does not match its declared shape"):
        Dataset(tmp_path / "d").load_episode(0)


def test_an_edit_keeps_the_codec_of_the_rewritten_files(tmp_path):
    ds, written = write(tmp_path / "d", "zstd", lengths=(10, 10, 10))
    delete_episodes(tmp_path / "d", [0])
    again = Dataset(tmp_path / "d")
    assert again.load_column(IMAGE).tobytes() == np.concatenate(written[1:]).tobytes()
    meta = pq.read_metadata(again.episode_path(0)).row_group(0)
    assert [meta.column(i).compression for i in range(meta.num_columns) if meta.column(i).path_in_schema == IMAGE] == ["ZSTD"]
