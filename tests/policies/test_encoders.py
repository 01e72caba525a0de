"""Image encoders: shapes, the uint8/float contract, augmentation only in training, keypoints, learning."""

from __future__ import annotations

import pytest
import torch

from ilkit.errors import IlkitError
from ilkit.policies.augment import ColorJitter, RandomCrop
from ilkit.policies.encoders import (ENCODERS, ConvEncoder, ImageEncoder, MultiCameraEncoder, ResNet18Encoder,
                                     SpatialSoftmax, make_encoder)

KINDS = sorted(ENCODERS)


def images(B: int, H: int, W: int, C: int = 3, seed: int = 0, lead: tuple[int, ...] = ()) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (B, *lead, H, W, C), dtype=torch.uint8, generator=gen)


def first_conv(module: torch.nn.Module) -> torch.nn.Conv2d:
    return next(m for m in module.modules() if isinstance(m, torch.nn.Conv2d))


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("size", [96, 84])
def test_output_shape(kind, size):
    torch.manual_seed(0)
    enc = ImageEncoder((size, size, 3), 16, kind, crop=(size - 8, size - 8)).eval()
    out = enc(images(2, size, size))
    assert out.shape == (2, 16) and out.dtype == torch.float32
    assert torch.isfinite(out).all()


@pytest.mark.parametrize("kind", KINDS)
def test_history_encodes_each_frame(kind):
    torch.manual_seed(0)
    enc = ImageEncoder((40, 40, 3), 8, kind).eval()
    x = images(2, 40, 40, lead=(3,))  # (B, n_obs, H, W, C)
    out = enc(x)
    assert out.shape == (2, 3, 8)
    torch.testing.assert_close(out[:, 1], enc(x[:, 1]))
    multi = MultiCameraEncoder({"top": (40, 40, 3)}, state_dim=4, out_dim=12, kind=kind, n_obs=3, feature_dim=8).eval()
    assert multi({"top": x}, torch.randn(2, 3, 4)).shape == (2, 12)


@pytest.mark.parametrize("kind", KINDS)
def test_uint8_and_float_give_the_same_output(kind):
    torch.manual_seed(0)
    enc = make_encoder(kind, (40, 40, 3), 8, mean=(0.5, 0.4, 0.3), std=(0.2, 0.25, 0.3)).eval()
    x = images(3, 40, 40)
    torch.testing.assert_close(enc(x), enc(x.float() / 255), atol=1e-5, rtol=1e-5)


def test_augmentation_only_in_training():
    torch.manual_seed(0)
    enc = ImageEncoder((32, 32, 3), 8, "conv", crop=(24, 24), jitter=True)
    x = images(4, 32, 32)
    enc.eval()
    torch.testing.assert_close(enc(x), enc(x))
    enc.train()
    torch.manual_seed(1)
    a, b = enc(x), enc(x)
    assert not torch.allclose(a, b)
    torch.manual_seed(1)
    torch.testing.assert_close(enc(x), a)  # the global seed makes training draws repeatable
    jitter = ColorJitter(brightness=0.5, contrast=0.5).eval()
    torch.testing.assert_close(jitter(x), x.float() / 255)


@pytest.mark.parametrize("kind", KINDS)
def test_crop_keeps_the_shape_between_train_and_eval(kind):
    torch.manual_seed(0)
    enc = ImageEncoder((48, 44, 3), 8, kind, crop=(40, 40))
    x = images(2, 48, 44)
    assert enc.train()(x).shape == enc.eval()(x).shape == (2, 8)


def test_spatial_softmax_keypoints():
    torch.manual_seed(0)
    kp = SpatialSoftmax(4, num_kp=6)(torch.randn(2, 4, 7, 9) * 10)
    assert kp.shape == (2, 6, 2) and kp.abs().max() <= 1
    peak = torch.zeros(1, 1, 5, 9)
    peak[0, 0, 1, 6] = 100.0  # row 1 of 5, column 6 of 9
    kp = SpatialSoftmax(1, num_kp=None)(peak)
    torch.testing.assert_close(kp[0, 0], torch.tensor([-1 + 2 * 6 / 8, -1 + 2 * 1 / 4]))  # (x, y)


def test_learnable_temperature_learns():
    pool = SpatialSoftmax(2, num_kp=None, learnable_temperature=True)
    pool(torch.randn(1, 2, 4, 4)).sum().backward()
    assert pool.log_temperature.grad is not None and pool.log_temperature.grad != 0


def square_images(n: int, size: int = 32, side: int = 4) -> tuple[torch.Tensor, torch.Tensor]:
    """Black images with one white square each, and the square's centre as (x, y) in [-1, 1]."""
    gen = torch.Generator().manual_seed(0)
    corner = torch.randint(0, size - side + 1, (n, 2), generator=gen)  # (row, col)
    x = torch.zeros(n, size, size, 3, dtype=torch.uint8)
    for i, (r, c) in enumerate(corner.tolist()):
        x[i, r:r + side, c:c + side] = 255
    centre = (corner.flip(-1).float() + (side - 1) / 2) / (size - 1) * 2 - 1
    return x, centre


def test_a_tiny_regression_fits():
    torch.manual_seed(0)
    enc = ImageEncoder((32, 32, 3), 2, "conv", channels=(16, 16), strides=(2, 1)).train()
    x, target = square_images(16)
    opt = torch.optim.Adam(enc.parameters(), lr=3e-3)
    losses = []
    for _ in range(50):
        loss = (enc(x) - target).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert sum(losses[-5:]) / 5 < 0.1 * sum(losses[:5]) / 5, losses


@pytest.mark.parametrize("kind", KINDS)
def test_gradients_reach_the_first_conv(kind):
    torch.manual_seed(0)
    multi = MultiCameraEncoder({"left": (40, 40, 3), "right": (48, 36, 3)}, state_dim=3, out_dim=8, kind=kind)
    multi({"left": images(2, 40, 40), "right": images(2, 48, 36)}, torch.randn(2, 3)).pow(2).sum().backward()
    for enc in multi.encoders:
        grad = first_conv(enc).weight.grad
        assert grad is not None and grad.abs().sum() > 0


def test_multi_camera_reads_every_camera_and_the_state():
    torch.manual_seed(0)
    multi = MultiCameraEncoder({"observation.images.top": (32, 32, 3), "wrist": (24, 24, 3)}, state_dim=5,
                               out_dim=16, crop={"observation.images.top": (28, 28)}).eval()
    top, wrist, state = images(2, 32, 32), images(2, 24, 24), torch.randn(2, 5)
    out = multi({"wrist": wrist, "observation.images.top": top}, state)
    assert out.shape == (2, 16)
    for changed in ({"wrist": images(2, 24, 24, seed=1), "observation.images.top": top},
                    {"wrist": wrist, "observation.images.top": images(2, 32, 32, seed=1)}):
        assert not torch.allclose(multi(changed, state), out)
    assert not torch.allclose(multi({"wrist": wrist, "observation.images.top": top}, state + 1), out)
    with pytest.raises(IlkitError, match="cameras"):
        multi({"wrist": wrist}, state)
    with pytest.raises(IlkitError, match="state"):
        multi({"wrist": wrist, "observation.images.top": top}, None)
    with pytest.raises(IlkitError, match="n_obs=1"):
        multi({"wrist": wrist[:, None].expand(2, 2, 24, 24, 3), "observation.images.top": top}, state)


def one_line_error(fn, match: str) -> None:
    with pytest.raises(IlkitError, match=match) as info:
        fn()
    assert "\n" not in str(info.value)


def test_errors_are_one_line():
    one_line_error(lambda: make_encoder("vit", (32, 32, 3), 8), "unknown encoder 'vit': use one of conv, resnet18")
    one_line_error(lambda: ImageEncoder((32, 32, 3), 8, "transformer"), "unknown encoder")
    one_line_error(lambda: ImageEncoder((32, 32, 3), 8, crop=(40, 20)), r"crop \(40, 20\) is bigger than the images")
    one_line_error(lambda: RandomCrop((40, 20))(images(1, 32, 32)), "bigger than the images")
    one_line_error(lambda: make_encoder("conv", (32, 32, 3), 8, depth=3), "encoder 'conv': bad option")
    one_line_error(lambda: ConvEncoder((32, 32, 3), 8, norm="batch"), "unknown norm 'batch'")
    one_line_error(lambda: ResNet18Encoder((32, 32, 3), 8, pool="max"), "unknown pool")
    one_line_error(lambda: ConvEncoder((32, 32, 3), 8)(images(1, 3, 32, 32)), r"expects images \(B, 32, 32, 3\)")
    one_line_error(lambda: ConvEncoder((32, 32, 3), 8)(images(1, 32, 32).long()), "uint8 .* or float")
    one_line_error(lambda: ConvEncoder((32, 32, 3), 8, kernel=4), "kernel must be odd")
    one_line_error(lambda: ResNet18Encoder((32, 32, 3), 8), "leave a 1x1 feature map, too small for a spatial softmax")
    ResNet18Encoder((32, 32, 3), 8, pool="avg")  # a mean over one position is fine
    one_line_error(lambda: ImageEncoder((32, 32, 1), 8, jitter=True), "need RGB")
    one_line_error(lambda: MultiCameraEncoder({"a": (32, 32, 3)}, None, 8, crop={"b": (28, 28)}), "not among")
