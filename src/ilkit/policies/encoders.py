"""Image encoders shared by every head: camera images (and a state) in, features (B, out_dim) out.

Images arrive channels last, as datasets store them: (B, H, W, C) uint8 in 0..255 or float in [0, 1].
Each encoder converts them itself (to float NCHW, /255 for uint8, then an optional per-channel
``(x - mean) / std``), so callers never permute or rescale. The pieces, bottom to top::

    RandomCrop, ColorJitter          augmentation (``augment.py``): random in .train(), fixed in .eval()
    ConvEncoder, ResNet18Encoder     backbones ("conv", "resnet18" in ENCODERS): (B, H, W, C) -> (B, out_dim)
    ImageEncoder                     augmentation + one backbone, for one camera; any leading dims
    MultiCameraEncoder               one ImageEncoder per camera + the low-dim state, over an obs history

``ConvEncoder`` is robomimic's recipe (a few convs, then a spatial softmax that turns each feature map
into the expected (x, y) of its activation, a keypoint); ``ResNet18Encoder`` is diffusion_policy's
(ResNet-18 with GroupNorm instead of BatchNorm, no pretrained weights): diffusion_policy found BatchNorm
unstable with an EMA of the weights, and GroupNorm computes the same thing in training and eval.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import nn

from ilkit.errors import IlkitError
from ilkit.policies.augment import ColorJitter, RandomCrop, to_unit_float

ImageShape = tuple[int, int, int]
"""One image, channels last: (H, W, C)."""


# ---- input ----------------------------------------------------------------------------------------
class ImageInput(nn.Module):
    """(B, H, W, C) uint8 or [0, 1] float -> (B, C, H, W) float, optionally ``(x - mean) / std`` per channel.

    Raises a one-line ``IlkitError`` when the images' trailing shape is not ``image_shape``.
    """

    def __init__(self, image_shape: Sequence[int], owner: str, mean: Sequence[float] | None = None,
                 std: Sequence[float] | None = None) -> None:
        super().__init__()
        self.image_shape = check_image_shape(image_shape, owner)
        self.owner = owner
        C = self.image_shape[2]
        self.mean: torch.Tensor | None
        self.std: torch.Tensor | None
        if (mean is None) != (std is None):
            raise IlkitError(f"{owner}: give both mean and std for per-channel normalization, or neither")
        if mean is not None and std is not None:
            if len(mean) != C or len(std) != C or min(std) <= 0:
                raise IlkitError(f"{owner}: mean and std need {C} values each (one per channel), std > 0; "
                                 f"got mean={list(mean)}, std={list(std)}")
            self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32).view(1, C, 1, 1), persistent=False)
            self.register_buffer("std", torch.tensor(std, dtype=torch.float32).view(1, C, 1, 1), persistent=False)
        else:
            self.mean = self.std = None

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        H, W, C = self.image_shape
        if images.dim() != 4 or tuple(images.shape[1:]) != (H, W, C):
            raise IlkitError(f"{self.owner} expects images (B, {H}, {W}, {C}) channels last, got {tuple(images.shape)}")
        x = to_unit_float(images).permute(0, 3, 1, 2)  # (B, C, H, W)
        if self.mean is not None:
            x = (x - self.mean) / self.std
        return x


def check_image_shape(image_shape: Sequence[int], owner: str) -> ImageShape:
    """``(H, W, C)`` as ints, or a one-line ``IlkitError`` naming ``owner``."""
    shape = tuple(int(s) for s in image_shape)
    if len(shape) != 3 or min(shape) < 1:
        raise IlkitError(f"{owner}: image_shape must be (H, W, C) channels last, got {tuple(image_shape)}")
    return shape  # type: ignore[return-value]


# ---- backbones ------------------------------------------------------------------------------------
class SpatialSoftmax(nn.Module):
    """robomimic's spatial softmax: (N, C, H, W) -> keypoints (N, K, 2), each (x, y) in [-1, 1].

    An optional 1x1 conv maps C channels to ``num_kp`` = K (None keeps K = C). Each channel's map is a
    softmax over its H*W positions (divided by the temperature, learnable if asked); its keypoint is the
    expected position under it, x along W and y along H, -1 at the first pixel centre and +1 at the last.
    """

    def __init__(self, in_channels: int, num_kp: int | None = 32, temperature: float = 1.0,
                 learnable_temperature: bool = False) -> None:
        super().__init__()
        if num_kp is not None and num_kp < 1:
            raise IlkitError(f"num_kp must be >= 1 (or None for one keypoint per channel), got {num_kp}")
        if not temperature > 0:
            raise IlkitError(f"spatial softmax temperature must be > 0, got {temperature}")
        self.proj = nn.Conv2d(in_channels, num_kp, 1) if num_kp is not None else None
        self.num_kp = num_kp if num_kp is not None else in_channels
        log_t = torch.tensor(math.log(temperature))
        if learnable_temperature:
            self.log_temperature = nn.Parameter(log_t)  # log keeps the temperature positive
        else:
            self.register_buffer("log_temperature", log_t)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        if self.proj is not None:
            features = self.proj(features)
        N, K, H, W = features.shape
        # fp32 and elementwise: under bf16 autocast a matmul here would round the keypoints to bf16
        attention = torch.softmax(features.float().flatten(2) / self.log_temperature.exp(), dim=-1)
        attention = attention.view(N, K, H, W)
        xs = torch.linspace(-1, 1, W, device=features.device)
        ys = torch.linspace(-1, 1, H, device=features.device)
        x = (attention.sum(2) * xs).sum(-1)  # (N, K): expected column, marginal over rows
        y = (attention.sum(3) * ys).sum(-1)  # (N, K): expected row
        return torch.stack([x, y], -1)  # (N, K, 2)


def check_keypoint_map(owner: str, image_shape: ImageShape, map_hw: tuple[int, int], fix: str) -> None:
    """A one-line ``IlkitError`` when the map under a spatial softmax is 1 pixel tall or wide: the softmax
    over one position is constant, so that coordinate carries nothing and passes no gradient back."""
    if min(map_hw) < 2:
        raise IlkitError(f"{owner}: {image_shape[0]}x{image_shape[1]} images (after any crop) leave a "
                         f"{map_hw[0]}x{map_hw[1]} feature map, too small for a spatial softmax: {fix}")


NORMS = {"group": lambda c: nn.GroupNorm(group_count(c), c), "none": lambda c: nn.Identity()}
ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "gelu": nn.GELU}


def group_count(channels: int) -> int:
    """diffusion_policy's GroupNorm groups, channels // 16 (at least 1), lowered until it divides channels."""
    g = max(1, channels // 16)
    while channels % g:
        g -= 1
    return g


def choose(table: Mapping[str, Any], value: str, what: str) -> Any:
    """``table[value]``, or a one-line ``IlkitError`` listing the choices."""
    if value not in table:
        raise IlkitError(f"unknown {what} {value!r}: use one of {', '.join(table)}")
    return table[value]


class ConvEncoder(nn.Module):
    """A small conv net with a spatial softmax (robomimic-style): (B, H, W, C) -> (B, out_dim).

    ``channels[i]`` filters of ``kernel`` x ``kernel`` with stride ``strides[i]``, each followed by the
    norm (``group``: GroupNorm, channels // 16 groups; ``none``) and the activation (``relu``, ``gelu``),
    then ``SpatialSoftmax`` (``num_kp`` keypoints) and a Linear from the 2 * num_kp coordinates to out_dim.
    ``mean``/``std``: optional per-channel normalization of the [0, 1] images.
    """

    def __init__(self, image_shape: Sequence[int], out_dim: int, channels: Sequence[int] = (32, 64, 64),
                 strides: Sequence[int] = (2, 2, 1), kernel: int = 3, norm: str = "group", activation: str = "relu",
                 num_kp: int | None = 32, temperature: float = 1.0, learnable_temperature: bool = False,
                 mean: Sequence[float] | None = None, std: Sequence[float] | None = None) -> None:
        super().__init__()
        self.input = ImageInput(image_shape, "ConvEncoder", mean, std)
        if not channels or len(strides) != len(channels):
            raise IlkitError(f"ConvEncoder: give one stride per conv layer, got channels={list(channels)}, strides={list(strides)}")
        if kernel < 1 or kernel % 2 == 0:
            raise IlkitError(f"ConvEncoder: kernel must be odd (it pads kernel // 2 on each side), got {kernel}")
        make_norm, act = choose(NORMS, norm, "norm"), choose(ACTIVATIONS, activation, "activation")
        layers: list[nn.Module] = []
        in_c, (H, W, _) = self.input.image_shape[2], self.input.image_shape
        for c, s in zip(channels, strides):
            layers += [nn.Conv2d(in_c, c, kernel, stride=s, padding=kernel // 2), make_norm(c), act()]
            in_c, H, W = c, (H - 1) // s + 1, (W - 1) // s + 1
        self.convs = nn.Sequential(*layers)
        check_keypoint_map("ConvEncoder", self.input.image_shape, (H, W), "use smaller strides or bigger images")
        self.pool = SpatialSoftmax(in_c, num_kp, temperature, learnable_temperature)
        self.out = nn.Linear(2 * self.pool.num_kp, out_dim)
        self.out_dim = out_dim
        self.feature_map_shape = (in_c, H, W)
        """(C, H, W) of the last conv's output, the map the keypoints live on."""

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = self.convs(self.input(images))  # (B, C', H', W')
        return self.out(self.pool(x).flatten(1))  # (B, K, 2) -> (B, out_dim)


class BasicBlock(nn.Module):
    """ResNet's two 3x3 convs with a residual, GroupNorm in place of BatchNorm."""

    def __init__(self, in_c: int, out_c: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_c, out_c, 3, stride, 1, bias=False)
        self.norm1 = nn.GroupNorm(group_count(out_c), out_c)
        self.conv2 = nn.Conv2d(out_c, out_c, 3, 1, 1, bias=False)
        self.norm2 = nn.GroupNorm(group_count(out_c), out_c)
        self.down = None
        if stride != 1 or in_c != out_c:
            self.down = nn.Sequential(nn.Conv2d(in_c, out_c, 1, stride, bias=False), nn.GroupNorm(group_count(out_c), out_c))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.norm1(self.conv1(x)))
        h = self.norm2(self.conv2(h))
        return torch.relu(h + (x if self.down is None else self.down(x)))


class GlobalAvgPool(nn.Module):
    """(N, C, H, W) -> (N, C, 1): the mean over positions, shaped like keypoints for a common flatten."""

    def __init__(self, in_channels: int) -> None:
        super().__init__()
        self.num_features = in_channels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.mean(dim=(2, 3)).unsqueeze(-1)


class ResNet18Encoder(nn.Module):
    """ResNet-18 with GroupNorm (diffusion_policy's choice): (B, H, W, C) -> (B, out_dim). Random init.

    Stem (7x7/2 conv, GroupNorm, ReLU, 3x3/2 max-pool), BasicBlocks [2, 2, 2, 2] of 64-128-256-512
    channels (stride 32 overall), then ``pool`` (``spatial_softmax`` with ``num_kp`` keypoints, or
    ``avg``) and a Linear to out_dim. ``mean``/``std``: optional per-channel normalization.
    """

    def __init__(self, image_shape: Sequence[int], out_dim: int, pool: str = "spatial_softmax", num_kp: int | None = 32,
                 temperature: float = 1.0, learnable_temperature: bool = False,
                 mean: Sequence[float] | None = None, std: Sequence[float] | None = None) -> None:
        super().__init__()
        self.input = ImageInput(image_shape, "ResNet18Encoder", mean, std)
        choose({"spatial_softmax": None, "avg": None}, pool, "pool")
        self.stem = nn.Sequential(nn.Conv2d(self.input.image_shape[2], 64, 7, 2, 3, bias=False), nn.GroupNorm(group_count(64), 64),
                                  nn.ReLU(), nn.MaxPool2d(3, 2, 1))
        blocks: list[nn.Module] = []
        in_c = 64
        for c, stride in ((64, 1), (128, 2), (256, 2), (512, 2)):
            blocks += [BasicBlock(in_c, c, stride), BasicBlock(c, c, 1)]
            in_c = c
        self.blocks = nn.Sequential(*blocks)
        if pool == "spatial_softmax":
            H, W = self.input.image_shape[:2]
            for _ in range(5):  # stem conv, max-pool, three strided stages: each (n - 1) // 2 + 1
                H, W = (H - 1) // 2 + 1, (W - 1) // 2 + 1
            check_keypoint_map("ResNet18Encoder", self.input.image_shape, (H, W), "use images over 32 px or pool='avg'")
        self.pool = (SpatialSoftmax(512, num_kp, temperature, learnable_temperature) if pool == "spatial_softmax"
                     else GlobalAvgPool(512))
        n_out = 2 * self.pool.num_kp if pool == "spatial_softmax" else 512
        self.out = nn.Linear(n_out, out_dim)
        self.out_dim = out_dim
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")  # torchvision's init

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = self.blocks(self.stem(self.input(images)))  # (B, 512, H/32, W/32)
        return self.out(self.pool(x).flatten(1))  # (B, out_dim)


ENCODERS: dict[str, type[nn.Module]] = {"conv": ConvEncoder, "resnet18": ResNet18Encoder}
"""The one map from an encoder name to its class."""


def make_encoder(kind: str, image_shape: Sequence[int], out_dim: int, **options: Any) -> nn.Module:
    """The backbone ``ENCODERS[kind](image_shape, out_dim, **options)``; an unknown kind or option is a
    one-line ``IlkitError``."""
    cls = choose(ENCODERS, kind, "encoder")
    try:
        inspect.signature(cls).bind(image_shape, out_dim, **options)
    except TypeError as e:
        raise IlkitError(f"encoder {kind!r}: bad option ({e})") from None
    return cls(image_shape, out_dim, **options)


# ---- one camera, many cameras ---------------------------------------------------------------------
class ImageEncoder(nn.Module):
    """Augmentation + backbone for one camera: (*lead, H, W, C) -> (*lead, out_dim).

    Any leading dims (batch, observation history) are folded into one batch, so every frame is cropped
    and jittered independently. ``crop=(h, w)``: ``RandomCrop`` (the backbone sees (h, w) images in
    training and eval). ``jitter``: False, True (brightness, contrast, saturation 0.3, hue 0.05) or a
    dict of ``ColorJitter`` arguments. ``options`` go to the backbone (``make_encoder``). Errors: an
    unknown kind or option, a crop bigger than the image, jitter saturation/hue on non-RGB images.
    """

    def __init__(self, image_shape: Sequence[int], out_dim: int, kind: str = "conv", crop: Sequence[int] | None = None,
                 jitter: bool | Mapping[str, float] = False, **options: Any) -> None:
        super().__init__()
        H, W, C = self.image_shape = check_image_shape(image_shape, "ImageEncoder")
        self.crop = RandomCrop(crop) if crop is not None else None
        if self.crop is not None and (self.crop.crop_shape[0] > H or self.crop.crop_shape[1] > W):
            raise IlkitError(f"crop {self.crop.crop_shape} is bigger than the images ({H}, {W}): use a crop of at most ({H}, {W})")
        if jitter is True:
            jitter = {"brightness": 0.3, "contrast": 0.3, "saturation": 0.3, "hue": 0.05}
        self.jitter = ColorJitter(**jitter) if jitter else None
        if self.jitter is not None and self.jitter.needs_rgb and C != 3:
            raise IlkitError(f"jitter saturation/hue need RGB images (3 channels), got {C}: set them to 0")
        h, w = self.crop.crop_shape if self.crop is not None else (H, W)
        self.backbone = make_encoder(kind, (h, w, C), out_dim, **options)
        self.out_dim = out_dim

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        if images.dim() < 4 or tuple(images.shape[-3:]) != self.image_shape:
            raise IlkitError(f"ImageEncoder expects images (..., {', '.join(map(str, self.image_shape))}) channels last, "
                             f"got {tuple(images.shape)}")
        lead = images.shape[:-3]
        x = images.reshape(-1, *self.image_shape)  # (N, H, W, C)
        if self.crop is not None:
            x = self.crop(x)  # (N, h, w, C)
        if self.jitter is not None:
            x = self.jitter(x)
        return self.backbone(x).view(*lead, self.out_dim)


class MultiCameraEncoder(nn.Module):
    """One ``ImageEncoder`` per camera, their features joined with the state over an observation history.

    ``forward(images, state)``: ``images[name]`` is (B, n_obs, H, W, C) (or (B, H, W, C) when n_obs = 1)
    for every camera in ``cameras``; ``state`` is the already-normalized low-dim state (B, n_obs, d)
    (or (B, d)), or None when ``state_dim`` is None. Each frame of each camera is encoded to
    ``feature_dim`` numbers; per step they are joined in camera order, then the state; the steps are
    flattened oldest first, (B, n_obs * (cameras * feature_dim + d)), and an MLP (Linear, GELU, Linear,
    LayerNorm) projects them to (B, out_dim).

    ``crop`` is one (h, w) for every camera or a dict per camera name; ``kind``, ``jitter`` and
    ``options`` are shared (see ``ImageEncoder``). Missing or extra cameras, a missing or unexpected state
    and a history of the wrong length are one-line ``IlkitError``s.
    """

    def __init__(self, cameras: Mapping[str, Sequence[int]], state_dim: int | None, out_dim: int, kind: str = "conv",
                 n_obs: int = 1, feature_dim: int = 64, crop: Sequence[int] | Mapping[str, Sequence[int]] | None = None,
                 jitter: bool | Mapping[str, float] = False, **options: Any) -> None:
        super().__init__()
        if not cameras:
            raise IlkitError("MultiCameraEncoder needs at least one camera")
        if n_obs < 1 or (state_dim is not None and state_dim < 1):
            raise IlkitError(f"MultiCameraEncoder: n_obs must be >= 1 and state_dim >= 1 or None, got n_obs={n_obs}, state_dim={state_dim}")
        self.cameras = tuple(cameras)
        if isinstance(crop, Mapping):
            unknown = sorted(set(crop) - set(cameras))
            if unknown:
                raise IlkitError(f"crop names cameras {unknown} that are not among {list(cameras)}")
        crops = {name: crop.get(name) if isinstance(crop, Mapping) else crop for name in self.cameras}
        # a list, not a ModuleDict: camera names such as "observation.images.top" may hold dots
        self.encoders = nn.ModuleList(ImageEncoder(cameras[name], feature_dim, kind, crops[name], jitter, **options)
                                      for name in self.cameras)
        self.state_dim, self.n_obs, self.out_dim = state_dim, n_obs, out_dim
        step = len(self.cameras) * feature_dim + (state_dim or 0)
        self.proj = nn.Sequential(nn.Linear(n_obs * step, out_dim), nn.GELU(), nn.Linear(out_dim, out_dim), nn.LayerNorm(out_dim))

    def forward(self, images: Mapping[str, torch.Tensor], state: torch.Tensor | None = None) -> torch.Tensor:
        if set(images) != set(self.cameras):
            raise IlkitError(f"MultiCameraEncoder expects images from cameras {list(self.cameras)}, got {list(images)}")
        parts = [enc(self.history(images[name], 3, f"camera {name!r}")) for name, enc in zip(self.cameras, self.encoders)]
        if self.state_dim is None:
            if state is not None:
                raise IlkitError("MultiCameraEncoder was built without a state (state_dim=None) but got one")
        else:
            if state is None or state.shape[-1] != self.state_dim:
                got = None if state is None else tuple(state.shape)
                raise IlkitError(f"MultiCameraEncoder expects a state (B, {self.n_obs}, {self.state_dim}), got {got}")
            parts.append(self.history(state, 1, "state").to(parts[0].dtype))
        x = torch.cat(parts, dim=-1)  # (B, n_obs, cameras * feature_dim + d)
        return self.proj(x.flatten(1))  # (B, n_obs * step) -> (B, out_dim)

    def history(self, x: torch.Tensor, item_dims: int, what: str) -> torch.Tensor:
        """(B, *item) with n_obs = 1, or (B, n_obs, *item) -> (B, n_obs, *item)."""
        if x.dim() == item_dims + 1 and self.n_obs == 1:
            return x.unsqueeze(1)
        if x.dim() != item_dims + 2 or x.shape[1] != self.n_obs:
            raise IlkitError(f"{what}: expected a history of n_obs={self.n_obs} steps (B, {self.n_obs}, ...), got {tuple(x.shape)}")
        return x
