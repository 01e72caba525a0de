"""Collection on a real adapter: successful episodes kept by default, failures kept and marked with --keep all."""

import json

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
    by_seed = {e.meta.seed: e for e in b.iter_episodes()}
    # Which 3 of the batch finish first may differ with 3 slots; episodes of the same seed must be equal.
    common = [ep for ep in a.iter_episodes() if ep.meta.seed in by_seed]
    assert len(common) >= 2
    for ep in common:
        other = by_seed[ep.meta.seed]
        assert (ep.obs == other.obs).all() and (ep.action == other.action).all() and ep.meta.success == other.meta.success
