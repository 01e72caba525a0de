"""Minari datasets: exact round trips, what minari.load_dataset sees, datasets Minari wrote itself, checks."""

import json
import sys
import warnings

import numpy as np
import pytest

minari = pytest.importorskip("minari")
gym = pytest.importorskip("gymnasium")

from minari.data_collector import EpisodeBuffer  # noqa: E402

from ilkit.data import ACTION, Dataset  # noqa: E402
from ilkit.data.interop.minari import export_minari, import_minari, resolve  # noqa: E402
from ilkit.errors import IlkitError  # noqa: E402

from ._datasets import CAM, KINDS, assert_same, build  # noqa: E402


@pytest.fixture(autouse=True)
def datasets_path(tmp_path, monkeypatch):
    root = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root


@pytest.mark.parametrize("kind", KINDS)
def test_ilkit_to_minari_to_ilkit_gives_back_every_value(tmp_path, kind):
    src = build(tmp_path / "src", kind)
    rep = export_minari(src.root, f"ilkit/{kind}/expert-v0")
    assert (rep.episodes, rep.steps) == (3, 16)
    back = import_minari(f"ilkit/{kind}/expert-v0", tmp_path / "back")
    assert back.notes == []
    assert_same(src, Dataset(tmp_path / "back"))


def test_a_path_target_round_trips_too(tmp_path):
    src = build(tmp_path / "src", "image-discrete")
    export_minari(src.root, str(tmp_path / "elsewhere" / "fork-v3"))
    assert (tmp_path / "elsewhere" / "fork-v3" / "data" / "metadata.json").is_file()
    import_minari(str(tmp_path / "elsewhere" / "fork-v3"), tmp_path / "back")
    assert_same(src, Dataset(tmp_path / "back"))


def test_minari_load_dataset_reads_the_export(tmp_path):
    src = build(tmp_path / "src", "cameras-extras")
    export_minari(src.root, "ilkit/fork/expert-v0")
    md = minari.load_dataset("ilkit/fork/expert-v0")
    assert md.total_episodes == 3 and md.total_steps == 16
    assert isinstance(md.observation_space, gym.spaces.Dict)
    assert set(md.observation_space.spaces) == {"state", "image", "image.wrist"}  # ilkit's env convention
    assert md.observation_space["image"] == gym.spaces.Box(0, 255, (32, 32, 3), np.uint8)
    assert md.action_space == gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
    metas = list(md.storage.get_episode_metadata(md.episode_indices))
    for i, ep in enumerate(md.iterate_episodes()):
        want = src.load_episode(i)
        n = len(want)
        assert len(ep) == n and ep.observations["state"].shape == (n + 1, 3)
        assert np.array_equal(ep.observations["state"][:n], want.obs)
        assert np.array_equal(ep.observations["state"][n], want.obs[-1])  # the final observation repeats the last step's
        assert np.array_equal(ep.observations["image.wrist"][:n], want.extra[CAM])
        assert np.array_equal(ep.actions, want.action) and np.array_equal(ep.rewards, want.reward)
        assert np.array_equal(ep.terminations, want.terminated) and np.array_equal(ep.truncations, want.truncated)
        assert np.array_equal(ep.infos["action.expert"][:n], want.extra["action.expert"])
        meta = metas[i]
        assert (meta["source"], meta["interface"]) == (want.meta.source, want.meta.interface)
        assert json.loads(meta["tags"]) == want.meta.tags and meta.get("seed") == want.meta.seed
    assert md.storage.metadata["ilkit_final_observation"] == "repeated"
    state_only = build(tmp_path / "plain", "state")
    export_minari(state_only.root, "ilkit/fork/plain-v0")
    md = minari.load_dataset("ilkit/fork/plain-v0")
    assert md.observation_space == gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    disc = build(tmp_path / "disc", "image-discrete")
    export_minari(disc.root, "ilkit/fork/disc-v0")
    md = minari.load_dataset("ilkit/fork/disc-v0")
    assert md.action_space == gym.spaces.Discrete(3) and md[0].actions.shape == (4,)


def native(dataset_id, lengths=(4, 6), obs_len=1, obs=None, act_space=None, actions=None):
    """A dataset as Minari writes it with its own API: a goal-style Dict observation, n + 1 observations
    and infos an episode, seeds and options; no ilkit metadata."""
    rng = np.random.default_rng(1)
    obs_space = gym.spaces.Dict({"observation": gym.spaces.Box(-np.inf, np.inf, (4,), np.float64),
                                 "desired_goal": gym.spaces.Box(-np.inf, np.inf, (2,), np.float64)})
    act_space = act_space or gym.spaces.Box(-1, 1, (2,), np.float32)
    buffers = []
    for i, n in enumerate(lengths):
        o = obs(n) if obs else {"observation": rng.normal(size=(n + obs_len, 4)), "desired_goal": rng.normal(size=(n + obs_len, 2))}
        a = actions(n) if actions else rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        buffers.append(EpisodeBuffer(seed=100 + i, options={"level": i}, observations=o, actions=a,
                                     rewards=rng.normal(size=n), terminations=np.arange(n) == n - 1,
                                     truncations=np.zeros(n, bool), infos={"success": np.arange(n + 1) == n}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return minari.create_dataset_from_buffers(dataset_id, buffers, observation_space=obs_space, action_space=act_space,
                                                  jpeg_encoding=False)


def test_a_dataset_minari_wrote_imports_with_defaults_and_exports_back_to_its_keys(tmp_path):
    md = native("pointmaze/goal-v1")
    rep = import_minari("pointmaze/goal-v1", tmp_path / "maze", env="pointmaze")
    assert any("final observation" in n for n in rep.notes) and any("infos success skipped" in n for n in rep.notes)
    ds = Dataset(tmp_path / "maze")
    assert ds.info.env_id == "pointmaze" and ds.info.obs.shape == (6,) and ds.info.obs.dtype == "float64"
    assert ds.info.action.to_json() == {"dtype": "float32", "shape": [2]}
    assert [(m.source, m.interface, m.seed) for m in ds.episodes] == [("logged", "logged", 100), ("logged", "logged", 101)]
    assert ds.episodes[1].tags == {"minari_episode": 1, "minari_metadata": {"options": {"level": 1}}}
    for i, ep in enumerate(md.iterate_episodes()):
        got = ds.load_episode(i)
        n = len(ep)
        want = np.concatenate([ep.observations["desired_goal"][:n], ep.observations["observation"][:n]], axis=1)  # sorted keys
        assert np.array_equal(got.obs, want) and np.array_equal(got.action, ep.actions)
        assert np.array_equal(got.reward, ep.rewards.astype(np.float32)) and np.array_equal(got.terminated, ep.terminations)
    export_minari(ds.root, "pointmaze/goal-v2")
    again = minari.load_dataset("pointmaze/goal-v2")
    assert set(again.observation_space.spaces) == {"observation", "desired_goal"}
    assert np.array_equal(again[1].observations["observation"][:6], md[1].observations["observation"][:6])
    meta = list(again.storage.get_episode_metadata([1]))[0]
    assert (meta["source"], meta["interface"], meta["seed"]) == ("logged", "logged", 101)


def _nan_obs(n):
    o = {"observation": np.zeros((n + 1, 4)), "desired_goal": np.zeros((n + 1, 2))}
    o["observation"][2, 1] = np.nan
    return o


BAD = [
    ("nan", dict(obs=_nan_obs), r"Minari dataset bad-v0 episode 0: observations\['observation'\] has NaN or inf at step 2"),
    ("lengths", dict(obs_len=0), r"episode 0: observations\['desired_goal'\] has 4 steps, expected 5"),
    ("space", dict(act_space=gym.spaces.MultiDiscrete([2, 3]), actions=lambda n: np.zeros((n, 2), np.int64)),
     r"Minari dataset bad-v0: action space MultiDiscrete: ilkit reads Box or Discrete"),
    ("dtype", dict(act_space=gym.spaces.Box(0, 2**63, (2,), np.uint64), actions=lambda n: np.zeros((n, 2), np.uint64)),
     r"Minari dataset bad-v0: action has dtype uint64, which ilkit cannot store"),
]


@pytest.mark.parametrize("case, kwargs, message", BAD, ids=[b[0] for b in BAD])
def test_a_bad_dataset_is_a_one_line_error_and_writes_nothing(tmp_path, case, kwargs, message):
    native("bad-v0", **kwargs)
    with pytest.raises(IlkitError, match=message) as e:
        import_minari("bad-v0", tmp_path / "out")
    assert "\n" not in str(e.value)
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out*"))


def test_ids_and_paths_never_leave_their_folder(tmp_path, datasets_path):
    assert resolve("ilkit/fork/expert-v0") == (datasets_path, "ilkit/fork/expert-v0")
    assert resolve(str(tmp_path / "x" / "fork-v2")) == (tmp_path / "x", "fork-v2")
    for bad in ("ilkit/../../etc/passwd-v0", "..-v0", "ilkit//x-v0/..", "no-version", "a b-v0", str(tmp_path / "noversion")):
        with pytest.raises(IlkitError, match=r"expected an id namespace/name-vN") as e:
            resolve(bad)
        assert "\n" not in str(e.value)
    with pytest.raises(IlkitError, match=r"Minari dataset ilkit/absent-v0: not found under .*minari \(ilkit never downloads"):
        import_minari("ilkit/absent-v0", tmp_path / "out")
    (tmp_path / "empty").mkdir()
    with pytest.raises(IlkitError, match=r"empty: no metadata.json or data/metadata.json \(not a Minari dataset\)"):
        import_minari(str(tmp_path / "empty"), tmp_path / "out")
    build(tmp_path / "src")
    export_minari(tmp_path / "src", "ilkit/fork/expert-v0")
    with pytest.raises(IlkitError, match=r"Minari dataset ilkit/fork/expert-v0 already exists"):
        export_minari(tmp_path / "src", "ilkit/fork/expert-v0")
    meta = datasets_path / "ilkit/fork/expert-v0/data/metadata.json"
    raw = json.loads(meta.read_text())
    raw["ilkit_info"]["features"][ACTION]["dtype"] = "complex"
    meta.write_text(json.dumps(raw))
    with pytest.raises(IlkitError, match=r"metadata ilkit_info: feature 'action': feature dtype 'complex' is not one of"):
        import_minari("ilkit/fork/expert-v0", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_the_cli_exports_and_imports(tmp_path, monkeypatch, capsys):
    from typer.testing import CliRunner

    from ilkit.cli import app, main

    build(tmp_path / "src", "image-discrete")
    runner = CliRunner()
    res = runner.invoke(app, ["export", "minari", str(tmp_path / "src"), "--out", "ilkit/fork/expert-v0", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.strip().splitlines()[-1])["episodes"] == 3
    res = runner.invoke(app, ["import", "minari", "ilkit/fork/expert-v0", "--out", str(tmp_path / "back")])
    assert res.exit_code == 0, res.output
    assert res.output.startswith(f"imported 3 episodes (16 steps): {tmp_path / 'back'}")
    assert_same(Dataset(tmp_path / "src"), Dataset(tmp_path / "back"))
    monkeypatch.setattr(sys, "argv", ["ilkit", "export", "minari", str(tmp_path / "src"), "--out", "ilkit/../x-v0"])
    with pytest.raises(SystemExit) as e:
        main()
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1
    assert err.startswith("ilkit export minari: error: Minari dataset 'ilkit/../x-v0': expected an id")
