"""Augmentation: random crops and colour jitter in training, a centre crop and nothing in eval."""

from __future__ import annotations

import pytest
import torch

from ilkit.errors import IlkitError
from ilkit.policies.augment import ColorJitter, RandomCrop


def test_random_crop_is_a_window_and_eval_is_the_centre():
    H, W, h, w = 10, 12, 6, 5
    x = torch.arange(4 * H * W).view(4, H, W, 1) % (H * W)  # each pixel holds its own index
    crop = RandomCrop((h, w)).train()
    torch.manual_seed(0)
    out = crop(x)
    assert out.shape == (4, h, w, 1)
    tops = [int(o[0, 0, 0]) // W for o in out]
    lefts = [int(o[0, 0, 0]) % W for o in out]
    for n in range(4):
        assert torch.equal(out[n], x[n, tops[n]:tops[n] + h, lefts[n]:lefts[n] + w])
    assert len(set(zip(tops, lefts))) > 1  # independent per image
    centre = crop.eval()(x)
    assert centre.shape == out.shape
    assert torch.equal(centre, x[:, 2:8, 3:8])


def test_jitter_keeps_gray_images_under_saturation_and_hue():
    jitter = ColorJitter(saturation=0.8, hue=0.5).train()
    gray = torch.rand(3, 8, 8, 1).expand(3, 8, 8, 3)
    torch.testing.assert_close(jitter(gray), gray, atol=1e-5, rtol=0)
    colour = torch.rand(3, 8, 8, 3)
    assert not torch.allclose(jitter(colour), colour)


def test_jitter_factors_vary_per_image_and_stay_in_range():
    jitter = ColorJitter(brightness=0.5, contrast=0.5).train()
    x = torch.full((6, 4, 4, 2), 128, dtype=torch.uint8)
    torch.manual_seed(0)
    out = jitter(x)
    assert out.dtype == torch.float32 and 0 <= out.min() and out.max() <= 1
    assert len(set(out[:, 0, 0, 0].tolist())) == 6  # one brightness factor per image
    torch.testing.assert_close(jitter.eval()(x), x.float() / 255)


@pytest.mark.parametrize("kwargs, match", [({"brightness": 1.5}, "brightness"), ({"hue": 0.6}, "hue"),
                                           ({"contrast": -0.1}, "contrast")])
def test_bad_jitter_is_one_line_error(kwargs, match):
    with pytest.raises(IlkitError, match=match) as info:
        ColorJitter(**kwargs)
    assert "\n" not in str(info.value)
