"""``ilkit.eval.diagnose``: merging components into modes, the persistence test, and the verdict on real demos."""

import json

import numpy as np
import pytest

from ilkit.errors import IlkitError
from ilkit.eval.diagnose import DiagnoseConfig, diagnose_dataset, merge_modes, state_modes

CFG = DiagnoseConfig()


def comps(*means, scale=0.05, k=8):
    """Components with constant mean chunks (K, k, 1) and one scale."""
    mean = np.array([np.full((k, 1), m) if np.isscalar(m) else np.asarray(m, float).reshape(k, 1) for m in means])
    return mean, np.full_like(mean, scale)


def test_two_separated_persistent_modes_are_multimodal():
    mean, scale = comps(-1.0, 1.0, -0.98)
    w = np.array([0.3, 0.45, 0.25])
    weights, means = merge_modes(w, mean, scale, CFG)
    assert np.allclose(sorted(weights), [0.45, 0.55])  # the two left components are one mode
    modes, kept = state_modes(w, mean, scale, CFG, point=np.zeros((8, 1)))  # the average: between the modes
    assert modes == pytest.approx(np.exp(-(0.45 * np.log(0.45) + 0.55 * np.log(0.55)))) and sorted(kept) == [0.45, 0.55]


@pytest.mark.parametrize("case", ["close", "light", "brief", "follows"])
def test_unimodal_cases(case):
    if case == "close":  # two components closer than min_gap: one mode
        mean, scale = comps(0.0, 0.3)
        w = np.array([0.5, 0.5])
    elif case == "light":  # a second mode under min_weight does not count
        mean, scale = comps(-1.0, 1.0)
        w = np.array([0.9, 0.1])
    elif case == "brief":  # apart on 2 of 8 steps only: one switch seen at two moments, not two ways of acting
        mean, scale = comps([0, 0, 1, 1, 1, 1, 1, 1], [1] * 8)
        w = np.array([0.5, 0.5])
    else:  # two modes, but the point estimate follows one of them: the state tells which
        mean, scale = comps(-1.0, 1.0)
        w = np.array([0.5, 0.5])
    point = np.full((8, 1), 0.95 if case == "follows" else 0.0)
    modes, _ = state_modes(w, mean, scale, CFG, point)
    assert modes == 1.0


def test_config_errors_are_one_line():
    for kwargs in ({"min_weight": 0.7}, {"persistence": 0.0}, {"chunk": 0}):
        with pytest.raises(IlkitError) as e:
            DiagnoseConfig(**kwargs)
        assert "\n" not in str(e.value)


@pytest.mark.parametrize("env, n, multimodal", [("fork", 40, True), ("metaworld/reach-v3", 5, False), ("lunarlander", 5, False)])
def test_verdict_on_built_in_demos(tmp_path, env, n, multimodal):
    """The issue's three cases: fork's demos need an expressive head; Meta-World's and LunarLander's do not."""
    pytest.importorskip({"fork": "numpy", "metaworld/reach-v3": "metaworld", "lunarlander": "Box2D"}[env])
    from ilkit.collect import ensure_demos

    ds = ensure_demos(env, tmp_path / "demos", n)
    d = diagnose_dataset(ds, DiagnoseConfig(steps=1000, queries=600))
    assert (d.multimodal_fraction >= CFG.flag_fraction) == multimodal, d
    if env == "fork":
        assert "use flow, diffusion, mdn or ar" in d.recommendation and d.top and d.top[0]["modes"] > 1.5
    elif env == "lunarlander":
        assert d.discrete and "categorical" in d.recommendation
    else:
        assert "mse or gaussian fits this data" in d.recommendation


def test_cli_json_and_plot(tmp_path):
    from typer.testing import CliRunner

    from ilkit.cli import app
    from ilkit.collect import ensure_demos

    ensure_demos("fork", tmp_path / "demos", 4)
    plot = tmp_path / "modes.png"
    res = CliRunner().invoke(app, ["diagnose", str(tmp_path / "demos"), "--plot", str(plot), "--set", "steps=50",
                                   "--set", "queries=50", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output.strip().splitlines()[-1])
    assert {"multimodal_fraction", "modes_quantiles", "recommendation"} <= set(out) and plot.stat().st_size > 0
