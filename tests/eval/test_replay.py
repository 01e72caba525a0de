from pathlib import Path

import numpy as np
import pytest

from ilkit.collect import collect
from ilkit.data import Dataset, DatasetInfo, Feature
from ilkit.errors import IlkitError
from ilkit.eval.replay import replay_episode


@pytest.fixture(scope="module")
def demos(tmp_path_factory) -> Dataset:
    root = tmp_path_factory.mktemp("replay") / "fork"
    collect("fork", root, 4, seed=0)
    return Dataset(root)


def rewrite(src: Dataset, root, index: int = 1, *, obs=None, action=None, extra=None, seed="same", tags=None,
            features=None) -> Dataset:
    """A one-episode copy of ``src``'s episode ``index`` with some of its fields replaced."""
    ep = src.load_episode(index)
    info = DatasetInfo(src.info.env_id, src.info.fps, {**src.info.features, **(features or {})}, extra=src.info.extra)
    ds = Dataset.create(root, info)
    obs = ep.obs if obs is None else obs
    action = ep.action if action is None else action
    ds.add_episode(obs, action, success=ep.meta.success, seed=ep.meta.seed if seed == "same" else seed,
                   tags={**ep.meta.tags, **(tags or {})}, extra=extra)
    return ds


def test_a_collected_episode_replays_without_divergence(demos):
    rep = replay_episode(demos.root, 2)
    length = demos.episodes[2].length
    assert rep.replayable and rep.actions == "action" and rep.seed == 2
    assert rep.first_divergence is None and rep.max_abs_diff == 0.0 and rep.divergence_dims == {}
    assert rep.steps_replayed == rep.steps_recorded == length
    assert rep.recorded_success is True and rep.replayed_success is True and rep.env_end == "same"


def test_tampered_observations_diverge_at_that_step(demos, tmp_path):
    obs = demos.load_episode(1).obs.copy()
    obs[5, 1] += 0.5
    rewrite(demos, tmp_path / "t", obs=obs)
    rep = replay_episode(tmp_path / "t", 0)
    assert rep.first_divergence == 5 and list(rep.divergence_dims) == [1]
    assert rep.divergence_dims[1] == pytest.approx(0.5, abs=1e-5) and rep.max_abs_diff == pytest.approx(0.5, abs=1e-5)
    assert rep.replayed_success is True and rep.env_end == "same"  # the actions were untouched
    assert rep.to_json()["divergence_dims"] == {"1": rep.divergence_dims[1]}


def test_the_recording_ending_before_or_after_the_env(demos, tmp_path):
    ep = demos.load_episode(1)
    rewrite(demos, tmp_path / "short", obs=ep.obs[:40], action=ep.action[:40])
    short = replay_episode(tmp_path / "short", 0)
    assert short.env_end == "later" and short.steps_replayed == 40 and short.replayed_success is False
    longer = np.concatenate([ep.action, ep.action[-5:]])
    rewrite(demos, tmp_path / "long", obs=np.concatenate([ep.obs, ep.obs[-5:]]), action=longer)
    long = replay_episode(tmp_path / "long", 0)
    assert long.env_end == "earlier" and long.steps_replayed == len(ep) and long.steps_recorded == len(ep) + 5
    assert long.first_divergence is None and long.replayed_success is True


def test_an_episode_without_a_seed_is_a_one_line_error(demos, tmp_path):
    rewrite(demos, tmp_path / "n", seed=None)
    with pytest.raises(IlkitError, match=r"episode 0 has no seed, so it cannot be replayed") as e:
        replay_episode(tmp_path / "n", 0)
    assert "\n" not in str(e.value)


def test_a_dart_episode_is_reported_not_replayable(tmp_path):
    collect("fork", tmp_path / "dart", 1, seed=0, action_noise=0.3)
    rep = replay_episode(tmp_path / "dart", 0)
    assert not rep.replayable and "action_noise 0.3 (DART)" in rep.reason
    assert rep.steps_replayed == 0 and rep.first_divergence is None and rep.env_end is None


def test_action_executed_is_replayed_where_the_episode_has_it(demos, tmp_path):
    ep = demos.load_episode(1)
    labels = np.zeros_like(ep.action)  # what a DAgger correction stores as ``action``: not what ran
    rewrite(demos, tmp_path / "c", action=labels, extra={"action.executed": ep.action}, tags={"action_noise": 0.3},
            features={"action.executed": demos.info.action})
    rep = replay_episode(tmp_path / "c", 0)
    assert rep.replayable and rep.actions == "action.executed" and rep.first_divergence is None and rep.env_end == "same"


def test_a_correction_segment_that_starts_late_is_not_replayable(demos, tmp_path):
    rewrite(demos, tmp_path / "s", tags={"intervention_start": 12, "intervention_end": 40})
    rep = replay_episode(tmp_path / "s", 0)
    assert not rep.replayable and "starts at step 12 of its rollout" in rep.reason


def test_the_video_holds_every_replayed_frame(demos, tmp_path, monkeypatch):
    import imageio.v2 as imageio

    import ilkit.eval.video as video

    rep = replay_episode(demos.root, 3, video=tmp_path / "ep.gif")
    assert rep.video == str(tmp_path / "ep.gif") and len(imageio.mimread(tmp_path / "ep.gif")) > 50
    saved = []
    monkeypatch.setattr(video, "save_video", lambda episodes, path, fps: saved.append((episodes, fps)) or Path(path))
    replay_episode(demos.root, 3, video=tmp_path / "again.mp4")
    [([frames], fps)] = saved
    assert len(frames) == demos.episodes[3].length + 1 and fps == 10  # after the reset, then after each step
    assert frames[0].ndim == 3 and frames[0].dtype == np.uint8 and not np.array_equal(frames[0], frames[-1])
    with pytest.raises(IlkitError, match=r"--video .*ep.avi: use a .mp4 or .gif path"):
        replay_episode(demos.root, 3, video=tmp_path / "ep.avi")
