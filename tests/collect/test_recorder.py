"""Collection on a real adapter: successful episodes kept by default, failures kept and marked with --keep all."""

import json
from dataclasses import replace

import pytest
from typer.testing import CliRunner

from ilkit.cli import app
from ilkit.collect import collect
from ilkit.data import Dataset


def test_keep_success_retries_failures_and_counts_attempts(tmp_path):
    # The discrete heuristic lander fails (return < 200) on some seeds of 1000..1009 (asserted below).
    everything = collect("lunarlander", tmp_path / "all", 10, seed=1000, keep="all", num_envs=1)
    ds_all = Dataset(tmp_path / "all")
    failures = [m.seed for m in ds_all.episodes if not m.success]
    assert everything.kept == everything.attempts == 10 and failures and len(failures) == 10 - everything.successes
    kept = collect("lunarlander", tmp_path / "ok", 10, seed=1000, num_envs=1)
    ds_ok = Dataset(tmp_path / "ok")
    assert kept.kept == 10 and all(m.success for m in ds_ok.episodes)
    assert kept.attempts == kept.successes + (kept.attempts - kept.successes) and kept.successes >= 10
    assert kept.attempts >= 10 + len(failures) and not set(failures) & {m.seed for m in ds_ok.episodes}


def test_cli_collect_metaworld_reports_attempts(tmp_path):
    args = ["collect", "metaworld/drawer-close-v3", "--expert", "scripted", "--episodes", "2", "--out", str(tmp_path / "d"), "--json"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert out["kept"] == 2 and out["attempts"] == 2 and out["successes"] == 2
    ds = Dataset(tmp_path / "d")
    assert ds.info.env_id == "metaworld/drawer-close-v3" and ds.info.obs.shape == (39,) and ds.info.action.shape == (4,)
    assert all(m.success and m.source == "expert" for m in ds.episodes)


def test_parallel_collect_records_the_same_episodes(tmp_path):
    collect("lunarlander-continuous", tmp_path / "serial", 3, seed=7, keep="all", num_envs=1)
    collect("lunarlander-continuous", tmp_path / "vector", 3, seed=7, keep="all", num_envs=3, parallel=True)
    a, b = Dataset(tmp_path / "serial"), Dataset(tmp_path / "vector")
    assert [m.seed for m in a.episodes] == [m.seed for m in b.episodes] == [7, 8, 9]
    for ep, other in zip(a.iter_episodes(), b.iter_episodes()):
        assert (ep.obs == other.obs).all() and (ep.action == other.action).all() and ep.meta.success == other.meta.success


def test_episodes_are_written_in_seed_order_whatever_num_envs_or_count(tmp_path):
    # Fork's episodes differ in length, so with 8 lockstep envs they finish out of seed order; before,
    # they were written as they finished, and the spares dropped were the longest: a dataset's first n
    # episodes depended on num_envs and on how many were collected.
    collect("fork", tmp_path / "eight", 6, seed=0, num_envs=8)
    collect("fork", tmp_path / "one", 6, seed=0, num_envs=1)
    collect("fork", tmp_path / "two", 2, seed=0, num_envs=8)
    eight, one, two = (Dataset(tmp_path / n) for n in ("eight", "one", "two"))
    assert len({m.length for m in eight.episodes}) > 1  # the finishing order really differs from the seed order
    assert [m.seed for m in eight.episodes] == [m.seed for m in one.episodes] == list(range(6))
    assert [m.seed for m in two.episodes] == [0, 1]
    for ep, other in zip(two.iter_episodes(), eight.iter_episodes()):
        assert (ep.obs == other.obs).all() and (ep.action == other.action).all()


def test_dart_noise_moves_the_states_but_records_the_experts_clean_labels(tmp_path):
    import numpy as np
    import pytest

    from ilkit.envs.track import TrackExpert
    from ilkit.errors import IlkitError

    collect("track", tmp_path / "clean", 2, seed=0, env_kwargs={"horizon": 50}, num_envs=1)
    collect("track", tmp_path / "dart", 2, seed=0, env_kwargs={"horizon": 50}, num_envs=1, action_noise=0.5)
    collect("track", tmp_path / "again", 2, seed=0, env_kwargs={"horizon": 50}, num_envs=1, action_noise=0.5)
    clean, dart, again = (list(Dataset(tmp_path / n).iter_episodes()) for n in ("clean", "dart", "again"))
    expert = TrackExpert()
    for c, d, a in zip(clean, dart, again):
        lateral = d.obs[:, 0]
        assert np.abs(c.obs[:, 0]).max() < 1e-4 < np.abs(lateral).max()  # the noise pushed the car off the line
        labels = np.stack([expert.act(o) for o in d.obs])
        np.testing.assert_allclose(d.action, labels, atol=1e-6)  # ... and the labels are the expert's corrections
        assert np.array_equal(d.obs, a.obs) and d.meta.tags["action_noise"] == 0.5  # seeded, and recorded
    collect("track", tmp_path / "vec", 2, seed=0, env_kwargs={"horizon": 50}, num_envs=2, parallel=True, action_noise=0.5)
    for d, v in zip(dart, Dataset(tmp_path / "vec").iter_episodes()):  # worker processes: the same episodes
        assert np.array_equal(d.obs, v.obs) and np.array_equal(d.action, v.action)
    with pytest.raises(IlkitError, match="--action-noise"):
        collect("track", tmp_path / "bad", 1, action_noise=-1)


def test_dart_noise_on_discrete_actions_replaces_some_of_them(tmp_path):
    import numpy as np

    collect("fork-discrete", tmp_path / "d", 3, seed=0, keep="all", num_envs=1, action_noise=0.3)
    collect("fork-discrete", tmp_path / "c", 3, seed=0, keep="all", num_envs=1)
    d, c = (list(Dataset(tmp_path / n).iter_episodes()) for n in ("d", "c"))
    assert any(not np.array_equal(x.obs[:20], y.obs[:20]) for x, y in zip(d, c))


def test_appending_needs_the_same_env_and_env_options(tmp_path):
    from ilkit.errors import IlkitError

    collect("track", tmp_path / "d", 1, seed=0, env_kwargs={"horizon": 20})
    with pytest.raises(IlkitError, match="collected with env options {'horizon': 20}, not {'horizon': 30}"):
        collect("track", tmp_path / "d", 1, seed=5, env_kwargs={"horizon": 30})
    info = Dataset(tmp_path / "d").info
    with pytest.raises(IlkitError, match="holds env 'track', not 'other'"):  # same features, another env
        Dataset.create(tmp_path / "d", replace(info, env_id="other"), exist_ok=True)
    collect("track", tmp_path / "d", 1, seed=5, env_kwargs={"horizon": 20})  # the same options append
    assert len(Dataset(tmp_path / "d")) == 2
