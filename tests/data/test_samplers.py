"""Samplers: proportions of sources in batches, and spec errors."""

import numpy as np
import pytest
import torch

from ilkit.data.samplers import make_sampler, split_specs
from ilkit.errors import IlkitError

SOURCES = np.array(["expert"] * 900 + ["policy"] * 100)


def draw(spec, sources=SOURCES, n=200, b=128):
    s = make_sampler(spec, sources)
    g = torch.Generator().manual_seed(0)
    return torch.cat([s(b, g) for _ in range(n)]).numpy()


def test_uniform_keeps_the_pooled_proportion():
    idx = draw("uniform")
    assert abs(np.mean(SOURCES[idx] == "policy") - 0.1) < 0.01


@pytest.mark.parametrize("p", [0.25, 0.5, 0.9])
def test_balanced_draws_p_from_corrections_in_every_batch(p):
    s = make_sampler(f"balanced:{p}", SOURCES)
    g = torch.Generator().manual_seed(1)
    for _ in range(20):
        idx = s(100, g).numpy()
        assert np.sum(SOURCES[idx] == "policy") == round(100 * p)
    assert set(SOURCES[draw(f"balanced:{p}")]) == {"expert", "policy"}


def test_balanced_without_corrections_draws_demos_only():
    idx = draw("balanced:0.5", np.array(["expert"] * 50), n=5)
    assert idx.max() < 50 and len(np.unique(idx)) > 30


def test_iwr_gives_interventions_half_the_mass():
    src = np.array(["expert"] * 800 + ["policy"] * 150 + ["intervention"] * 50)
    idx = draw("iwr", src)
    assert abs(np.mean(src[idx] == "intervention") - 0.5) < 0.02
    # the non-intervention half is spread evenly over its steps: policy keeps 150/950 of it
    assert abs(np.mean(src[idx] == "policy") - 0.5 * 150 / 950) < 0.02


def test_source_weights_scale_sampling_probability():
    idx = draw("weights:policy=9")  # 100 * 9 vs 900 * 1: half and half
    assert abs(np.mean(SOURCES[idx] == "policy") - 0.5) < 0.02


def test_a_list_of_specs_keeps_each_weights_table_whole():
    assert split_specs("uniform, weights:expert=1,policy=3,iwr,balanced:0.5") == ["uniform", "weights:expert=1,policy=3", "iwr", "balanced:0.5"]
    assert split_specs("policy=3,iwr") == ["policy=3", "iwr"]  # no weights: before it: left for make_sampler to reject


@pytest.mark.parametrize("spec", ["balanced", "balanced:1.5", "weights:robot=2", "weights:policy=x", "mixed", "iwr:3"])
def test_bad_specs_are_one_line_errors(spec):
    with pytest.raises(IlkitError, match="sampler"):
        make_sampler(spec, SOURCES)
