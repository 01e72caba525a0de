"""robomimic HDF5 files: exact round trips, files robomimic wrote itself (filter keys), and every check on import."""

import json
import sys

import numpy as np
import pytest

h5py = pytest.importorskip("h5py")

from ilkit.data import ACTION, OBS, Dataset  # noqa: E402
from ilkit.data.interop.robomimic import ENV_STATE, export_robomimic, import_robomimic  # noqa: E402
from ilkit.errors import IlkitError  # noqa: E402

from ._datasets import IMAGE, KINDS, assert_same, build  # noqa: E402


@pytest.mark.parametrize("kind", KINDS)
def test_ilkit_to_robomimic_to_ilkit_gives_back_every_value(tmp_path, kind):
    src = build(tmp_path / "src", kind)
    rep = export_robomimic(src.root, tmp_path / "demo.hdf5", compress=kind == "cameras-extras")
    assert (rep.episodes, rep.steps) == (3, 16)
    back = import_robomimic(tmp_path / "demo.hdf5", tmp_path / "back")
    assert back.notes == []
    assert_same(src, Dataset(tmp_path / "back"))


def test_the_export_reads_the_way_robomimics_sequence_dataset_reads_it(tmp_path):
    src = build(tmp_path / "src", "cameras-extras")
    export_robomimic(src.root, tmp_path / "demo.hdf5", masks={"valid": [2], "train": [0, 1]})
    with h5py.File(tmp_path / "demo.hdf5", "r") as f:  # as robomimic.utils.dataset.SequenceDataset.load_demo_info
        demos = list(f["data"].keys())
        demos = [demos[i] for i in np.argsort([int(d[5:]) for d in demos])]
        assert demos == ["demo_0", "demo_1", "demo_2"]
        assert [e.decode("utf-8") for e in np.array(f["mask/valid"][:])] == ["demo_2"]
        assert [e.decode("utf-8") for e in np.array(f["mask/train"][:])] == ["demo_0", "demo_1"]
        env_meta = json.loads(f["data"].attrs["env_args"])  # FileUtils.get_env_metadata_from_dataset
        assert env_meta == {"env_name": "fork", "type": 2, "env_kwargs": {"perturb": 0.5}}
        assert f["data"].attrs["total"] == sum(f[f"data/{d}"].attrs["num_samples"] for d in demos) == 16
        assert f["data/demo_0/actions"].shape[1] == 2  # FileUtils.get_shape_metadata_from_dataset: ac_dim
        for i, ep in enumerate(demos):  # load_dataset_in_memory
            n = f[f"data/{ep}"].attrs["num_samples"]
            want = src.load_episode(i)
            obs = {k: f[f"data/{ep}/obs/{k}"][()] for k in ("state", "image", "wrist_image")}
            nxt = {k: f[f"data/{ep}/next_obs/{k}"][()] for k in obs}
            assert np.array_equal(obs["state"], want.obs) and np.array_equal(obs["image"], want.extra[IMAGE])
            assert obs["image"].dtype == np.uint8 and obs["image"].shape == (n, 32, 32, 3)  # uint8 HWC
            assert obs["wrist_image"].shape == (n, 32, 40, 1)
            for k in obs:
                assert np.array_equal(nxt[k][:-1], obs[k][1:]) and np.array_equal(nxt[k][-1], obs[k][-1])
            for k, ours in (("actions", want.action), ("rewards", want.reward), ("dones", want.terminated)):
                assert np.array_equal(f[f"data/{ep}/{k}"][()].astype("float32"), ours.astype("float32"))
            assert np.array_equal(f[f"data/{ep}/action.expert"][()], want.extra["action.expert"])
            attrs = f[f"data/{ep}"].attrs
            assert (attrs["source"], attrs["interface"]) == (want.meta.source, want.meta.interface)
            assert json.loads(attrs["tags"]) == want.meta.tags


def robomimic_file(path, lengths=(5, 3, 4, 6), mutate=None):
    """A file as robomimic's own scripts write it: robosuite env_args, float64 obs keys and an image,
    next_obs, states, model_file, demos numbered past 9, mask/train and mask/valid; no ilkit attributes."""
    rng = np.random.default_rng(0)
    names = ["demo_0", "demo_1", "demo_2", "demo_10"][:len(lengths)]
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = json.dumps({"env_name": "Lift", "type": 1, "env_kwargs": {"control_freq": 20, "robots": ["Panda"]}})
        data.attrs["total"] = sum(lengths)
        for name, n in zip(names, lengths):
            g = data.create_group(name)
            g.attrs["num_samples"] = n
            g.attrs["model_file"] = f"<mujoco model='{name}'/>"
            for group in ("obs", "next_obs"):
                g[f"{group}/robot0_eef_pos"] = rng.normal(size=(n, 3))
                g[f"{group}/object"] = rng.normal(size=(n, 10))
                g[f"{group}/agentview_image"] = rng.integers(0, 256, (n, 32, 32, 3), dtype=np.uint8)
            g["actions"] = rng.uniform(-1, 1, size=(n, 7))
            g["rewards"] = (np.arange(n) == n - 1).astype(np.float64)
            g["dones"] = (np.arange(n) == n - 1).astype(np.int64)
            g["states"] = rng.normal(size=(n, 9))
        f["mask/train"] = np.array(["demo_0", "demo_2", "demo_10"][:len(lengths) - 1], dtype="S")
        f["mask/valid"] = np.array(["demo_1"], dtype="S")
        if mutate is not None:
            mutate(f)
    return path


def test_a_file_robomimic_wrote_imports_with_its_keys_and_defaults(tmp_path):
    path = robomimic_file(tmp_path / "lift.hdf5")
    rep = import_robomimic(path, tmp_path / "lift")
    assert any("next_obs" in n for n in rep.notes)
    ds = Dataset(tmp_path / "lift")
    assert ds.info.env_id == "Lift" and ds.info.fps == 20.0
    assert {k: f.to_json() for k, f in ds.info.features.items()} == {
        OBS: {"dtype": "float64", "shape": [13]}, ACTION: {"dtype": "float64", "shape": [7]},
        IMAGE: {"dtype": "uint8", "shape": [32, 32, 3], "codec": "zstd"}, ENV_STATE: {"dtype": "float64", "shape": [9]}}
    assert [m.tags["robomimic_demo"] for m in ds.episodes] == ["demo_0", "demo_1", "demo_2", "demo_10"]  # by number
    assert [m.tags["robomimic_masks"] for m in ds.episodes] == [["train"], ["valid"], ["train"], ["train"]]
    assert {(m.source, m.interface, m.success, m.seed) for m in ds.episodes} == {("logged", "logged", None, None)}
    assert ds.episodes[3].tags["robomimic_attrs"] == {"model_file": "<mujoco model='demo_10'/>"}
    with h5py.File(path, "r") as f:
        g = f["data/demo_10"]
        ep = ds.load_episode(3)
        assert np.array_equal(ep.obs, np.concatenate([g["obs/object"][()], g["obs/robot0_eef_pos"][()]], axis=1))  # sorted keys
        assert np.array_equal(ep.extra[IMAGE], g["obs/agentview_image"][()]) and np.array_equal(ep.extra[ENV_STATE], g["states"][()])
        assert np.array_equal(ep.action, g["actions"][()]) and ep.terminated.tolist() == [False] * 5 + [True]
        assert ep.reward.tolist() == g["rewards"][()].tolist()


def test_a_filter_key_imports_only_its_demos_and_the_export_writes_the_masks_back(tmp_path):
    path = robomimic_file(tmp_path / "lift.hdf5")
    import_robomimic(path, tmp_path / "train", filter_key="train")
    ds = Dataset(tmp_path / "train")
    assert [m.tags["robomimic_demo"] for m in ds.episodes] == ["demo_0", "demo_2", "demo_10"]
    import_robomimic(path, tmp_path / "all", obs_keys=["robot0_eef_pos"])
    assert Dataset(tmp_path / "all").info.obs.shape == (3,)
    import_robomimic(path, tmp_path / "full")
    export_robomimic(tmp_path / "full", tmp_path / "again.hdf5")
    with h5py.File(path, "r") as old, h5py.File(tmp_path / "again.hdf5", "r") as new:
        assert [d.decode() for d in new["mask/train"][()]] == ["demo_0", "demo_2", "demo_3"]  # renumbered demo_10
        assert [d.decode() for d in new["mask/valid"][()]] == ["demo_1"]
        assert json.loads(new["data"].attrs["env_args"]) == json.loads(old["data"].attrs["env_args"])
        for a, b in (("demo_10", "demo_3"), ("demo_1", "demo_1")):
            assert set(new[f"data/{b}/obs"]) == {"object", "robot0_eef_pos", "agentview_image"}  # robomimic's own keys
            for key in ("obs/object", "obs/agentview_image", "actions", "states"):
                assert np.array_equal(new[f"data/{b}/{key}"][()], old[f"data/{a}/{key}"][()])
            assert new[f"data/{b}"].attrs["model_file"] == old[f"data/{a}"].attrs["model_file"]


def _set(path, value):
    def mutate(f):
        del f[path]
        f[path] = value
    return mutate


def _attr(group, key, value):
    def mutate(f):
        f[group].attrs[key] = value
    return mutate


BAD = [
    ("no-data", lambda f: f.move("data", "trajectories"), r"lift.hdf5: no 'data' group \(not a robomimic dataset file\)"),
    ("no-actions", lambda f: f["data/demo_1"].pop("actions"), r"lift.hdf5 data/demo_1: actions is missing"),
    ("short-obs", _set("data/demo_2/obs/object", np.zeros((3, 10))), r"lift.hdf5 data/demo_2: obs/object has 3 steps, expected 4"),
    ("num-samples", _attr("data/demo_0", "num_samples", 6), r"data/demo_0: obs/object has 5 steps, expected 6"),
    ("no-num-samples", lambda f: f["data/demo_0"].attrs.pop("num_samples"), r"data/demo_0: attribute num_samples is missing"),
    ("nan-action", _set("data/demo_1/actions", np.where(np.arange(21).reshape(3, 7) == 9, np.nan, 0.0)),
     r"data/demo_1: actions has NaN or inf at step 1"),
    ("nan-reward", _set("data/demo_0/rewards", np.array([0, 0, np.inf, 0, 1.0])), r"data/demo_0: rewards has NaN or inf at step 2"),
    ("dtype", _set("data/demo_0/obs/object", np.zeros((5, 10), np.complex64)),
     r"data/demo_0: obs/object has dtype complex64, which ilkit cannot store"),
    ("string-dtype", _set("data/demo_2/actions", np.array([b"up"] * 4)), r"data/demo_2: actions has dtype \|S2, which ilkit cannot store"),
    ("dones", _set("data/demo_0/dones", np.array([0, 0, 2, 0, 1])), r"data/demo_0: dones must be 5 values of 0 or 1"),
    ("mask-escape", _set("mask/valid", np.array(["/data/demo_0/obs"], dtype="S")),
     r"lift.hdf5: mask/valid lists '/data/demo_0/obs', which is not a demo in data/"),
    ("demo-name", lambda f: f.move("data/demo_2", "data/traj_2"), r"data/traj_2 is not named demo_<N>"),
    ("source", _attr("data/demo_1", "source", "robot"), r"data/demo_1: source 'robot' is not one of expert, human"),
    ("tags", _attr("data/demo_1", "tags", "[1, 2]"), r"data/demo_1: tags is not a JSON object, got list"),
    ("env-args", _attr("data", "env_args", "{not json"), r"lift.hdf5: data attribute env_args is not JSON"),
    ("float-image", _set("data/demo_0/obs/agentview_image", np.zeros((5, 32, 32, 3))),
     r"data/demo_0: obs/agentview_image has shape \(5, 32, 32, 3\): expected \(N, D\), or uint8"),
]


@pytest.mark.parametrize("case, mutate, message", BAD, ids=[b[0] for b in BAD])
def test_a_bad_file_is_a_one_line_error_and_writes_nothing(tmp_path, case, mutate, message):
    path = robomimic_file(tmp_path / "lift.hdf5", mutate=mutate)
    with pytest.raises(IlkitError, match=message) as e:
        import_robomimic(path, tmp_path / "out")
    assert "\n" not in str(e.value)
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out*"))


def test_a_bad_ilkit_attribute_and_wrong_inputs_are_one_line_errors(tmp_path):
    build(tmp_path / "src")
    export_robomimic(tmp_path / "src", tmp_path / "demo.hdf5")
    with h5py.File(tmp_path / "demo.hdf5", "a") as f:
        f["data"].attrs["ilkit_info"] = json.dumps({"env_id": "fork", "fps": 10, "features": {OBS: {"dtype": "float16", "shape": [3]}}})
    with pytest.raises(IlkitError, match=r"demo.hdf5: data attribute ilkit_info: feature 'observation.state': feature dtype 'float16'"):
        import_robomimic(tmp_path / "demo.hdf5", tmp_path / "out")
    (tmp_path / "text.hdf5").write_text("not hdf5")
    with pytest.raises(IlkitError, match=r"text.hdf5: not an HDF5 file"):
        import_robomimic(tmp_path / "text.hdf5", tmp_path / "out")
    with pytest.raises(IlkitError, match=r"lift.hdf5: no filter key mask/test \(it has train, valid\)"):
        import_robomimic(robomimic_file(tmp_path / "lift.hdf5"), tmp_path / "out", filter_key="test")
    with pytest.raises(IlkitError, match=r"demo.hdf5 already exists"):
        export_robomimic(tmp_path / "src", tmp_path / "demo.hdf5")
    with pytest.raises(IlkitError, match=r"filter key 'a/b': use letters"):
        export_robomimic(tmp_path / "src", tmp_path / "m.hdf5", masks={"a/b": [0]})
    with pytest.raises(IlkitError, match=r"--mask valid: no episode 3 \(the dataset has 3\)"):
        export_robomimic(tmp_path / "src", tmp_path / "m.hdf5", masks={"valid": [3]})
    assert not (tmp_path / "m.hdf5").exists() and not (tmp_path / "out").exists()


def test_the_cli_exports_and_imports_with_filter_keys(tmp_path):
    from typer.testing import CliRunner

    from ilkit.cli import app

    build(tmp_path / "src")
    runner = CliRunner()
    res = runner.invoke(app, ["export", "robomimic", str(tmp_path / "src"), "--out", str(tmp_path / "d.hdf5"),
                              "--mask", "valid=2", "--mask", "train=0,1", "--compress", "--json"])
    assert res.exit_code == 0, res.output
    with h5py.File(tmp_path / "d.hdf5", "r") as f:
        assert f["data/demo_0/obs/state"].compression == "gzip" and f["data/demo_0/actions"].compression is None
    assert json.loads(res.output.strip().splitlines()[-1]) == {"path": str(tmp_path / "d.hdf5"), "episodes": 3, "steps": 16, "notes": []}
    res = runner.invoke(app, ["import", "robomimic", str(tmp_path / "d.hdf5"), "--out", str(tmp_path / "valid"),
                              "--filter-key", "valid", "--env", "fork-v2"])
    assert res.exit_code == 0, res.output
    assert res.output.startswith(f"imported 1 episodes (5 steps): {tmp_path / 'valid'}")
    ds = Dataset(tmp_path / "valid")
    assert ds.info.env_id == "fork-v2" and ds.episodes[0].tags["robomimic_masks"] == ["valid"]


def test_a_cli_error_is_one_line_and_exit_code_2(tmp_path, monkeypatch, capsys):
    from ilkit.cli import main

    monkeypatch.setattr(sys, "argv", ["ilkit", "import", "robomimic", str(tmp_path / "missing.hdf5"), "--out", str(tmp_path / "o")])
    with pytest.raises(SystemExit) as e:
        main()
    assert e.value.code == 2
    assert capsys.readouterr().err == f"ilkit import robomimic: error: {tmp_path / 'missing.hdf5'}: no such file\n"


def test_keys_from_metadata_cannot_point_elsewhere_in_the_file(tmp_path):
    import_robomimic(robomimic_file(tmp_path / "lift.hdf5"), tmp_path / "lift")
    info = tmp_path / "lift" / "meta" / "info.json"
    raw = json.loads(info.read_text())
    raw["extra"]["robomimic"]["obs_keys"][0][0] = "../../data/demo_0/actions"
    info.write_text(json.dumps(raw))
    with pytest.raises(IlkitError, match=r"feature 'observation.state' maps to robomimic key '../../data/demo_0/actions': use a plain name"):
        export_robomimic(tmp_path / "lift", tmp_path / "out.hdf5")
    assert not (tmp_path / "out.hdf5").exists()


def test_robomimics_own_sequence_dataset_reads_the_export(tmp_path):
    """Runs where robomimic is installed (``pip install --no-deps robomimic termcolor`` beside a CPU torch)."""
    pytest.importorskip("termcolor")
    obs_utils = pytest.importorskip("robomimic.utils.obs_utils")
    from robomimic.utils.dataset import SequenceDataset

    src = build(tmp_path / "src", "cameras-extras")
    export_robomimic(src.root, tmp_path / "d.hdf5", masks={"train": [0, 1]})
    obs_utils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": ["state"], "rgb": ["image", "wrist_image"]}})
    ds = SequenceDataset(hdf5_path=str(tmp_path / "d.hdf5"), obs_keys=("state", "image", "wrist_image"),
                         dataset_keys=("actions", "rewards", "dones"), seq_length=3, hdf5_cache_mode=None,
                         filter_by_attribute="train")
    assert ds.n_demos == 2 and len(ds) == 4 + 7
    item, ep = ds[4 + 1], src.load_episode(1)  # demo_1 from its step 1
    assert np.array_equal(item["obs"]["state"], ep.obs[1:4]) and np.array_equal(item["next_obs"]["state"], ep.obs[2:5])
    assert np.array_equal(item["actions"], ep.action[1:4]) and item["obs"]["image"].dtype == np.uint8
