"""Policy configs: ``PolicySpec`` (what a user chooses) and ``PolicyConfig`` (plus the data's shapes), the
latter stored in every checkpoint's config.json."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from ilkit.errors import IlkitError


@dataclass
class PolicySpec:
    """What a user chooses about a policy; the data supplies the rest (``PolicyConfig``). The ``policy``
    part of every training config (``--set policy.chunk=8``)."""

    head: str = "mse"
    """Output distribution: a name in ``ilkit.policies.registry.HEADS``."""
    chunk: int = 1
    """Actions predicted per query: pi(a_t..a_t+k-1 | o_t-n_obs+1..o_t)."""
    n_obs: int = 1
    """Observation history length the policy conditions on."""
    obs_dims: list[int] | None = None
    """Indices of the observation vector the policy reads (after normalization); None reads all."""
    hidden: int = 256
    """Width of the shared MLP backbone."""
    depth: int = 3
    """Residual blocks in the backbone."""
    dropout: float = 0.0
    """Dropout inside backbone blocks."""
    execute: str = "open-loop"
    """Default executor for ``select_action`` (``ilkit eval --execute`` overrides it)."""
    head_kwargs: dict[str, Any] = field(default_factory=dict)
    """Head-specific options, e.g. ``{"components": 5}`` for mdn; see each head's docstring."""
    encoder: str = "conv"
    """Image encoder, one per camera, where the observation has images: ``conv`` (spatial softmax) or
    ``resnet18`` (GroupNorm); see ``ilkit.policies.encoders``."""
    image_features: int = 64
    """Features each camera's encoder gives per frame."""
    crop: list[int] | None = None
    """Random-crop augmentation in training, (h, w) pixels (a centre crop in evaluation); None: no crop."""

    def __post_init__(self) -> None:
        if self.crop is not None:
            if len(self.crop) != 2 or min(int(c) for c in self.crop) < 1:
                raise IlkitError(f"policy.crop must be [h, w] in pixels, got {self.crop}")
            self.crop = [int(c) for c in self.crop]
        if self.image_features < 1:
            raise IlkitError(f"policy.image_features must be >= 1, got {self.image_features}")
        if self.chunk < 1:
            raise IlkitError(f"policy.chunk must be >= 1, got {self.chunk}")
        if self.n_obs < 1:
            raise IlkitError(f"policy.n_obs must be >= 1, got {self.n_obs}")
        if self.hidden < 1 or self.depth < 0:
            raise IlkitError(f"policy.hidden must be >= 1 and policy.depth >= 0, got hidden={self.hidden}, depth={self.depth}")
        if not 0.0 <= self.dropout < 1.0:
            raise IlkitError(f"policy.dropout must be in [0, 1), got {self.dropout}")


@dataclass
class PolicyConfig(PolicySpec):
    """Everything needed to rebuild a policy's modules (weights come from model.safetensors): the user's
    ``PolicySpec`` plus the shapes of the data it was fitted on."""

    obs_shape: tuple[int, ...] = (1,)
    """Shape of one observation step."""
    action_dim: int = 1
    """Action size per step (1 for discrete actions)."""
    action_choices: int | None = None
    """Number of discrete choices, or None for continuous actions."""
    images: dict[str, list[int]] = field(default_factory=dict)
    """Camera feature name -> image shape (H, W, C) of the observation's images (empty: a state-only policy)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.obs_shape = tuple(int(s) for s in self.obs_shape)
        self.images = {str(k): [int(s) for s in v] for k, v in self.images.items()}
        if self.obs_dims is not None:
            self.obs_dims = [int(i) for i in self.obs_dims]
            if len(self.obs_shape) != 1:
                raise IlkitError(f"obs_dims selects from a vector observation; this one has shape {self.obs_shape}")
            bad = [i for i in self.obs_dims if not 0 <= i < self.obs_shape[0]]
            if not self.obs_dims or bad or len(set(self.obs_dims)) != len(self.obs_dims):
                raise IlkitError(f"obs_dims {self.obs_dims}: need distinct indices in [0, {self.obs_shape[0]}) "
                                 f"(the observation has {self.obs_shape[0]} dimensions)")

    @classmethod
    def for_data(cls, spec: PolicySpec, obs_shape: tuple[int, ...], action_dim: int, action_choices: int | None,
                 images: dict[str, tuple[int, ...]] | None = None) -> "PolicyConfig":
        """``spec`` completed with the data's shapes (``images``: camera feature -> (H, W, C))."""
        return cls(**asdict(spec), obs_shape=obs_shape, action_dim=action_dim, action_choices=action_choices,
                   images={k: list(v) for k, v in (images or {}).items()})

    @property
    def spec(self) -> PolicySpec:
        """The user's part of this config."""
        return PolicySpec(**{f.name: getattr(self, f.name) for f in fields(PolicySpec)})

    @property
    def discrete(self) -> bool:
        return self.action_choices is not None

    @property
    def obs_size(self) -> int:
        """Numbers the backbone reads per observation step (len(obs_dims) when set)."""
        if self.obs_dims is not None:
            return len(self.obs_dims)
        n = 1
        for s in self.obs_shape:
            n *= s
        return n

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["obs_shape"] = list(self.obs_shape)
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "PolicyConfig":
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise IlkitError(f"config.json policy has unknown fields {sorted(unknown)} (written by a newer ilkit?)")
        return cls(**d)


def parse_obs_dims(text: str | None) -> list[int] | None:
    """``"3,7:11,39:48"`` -> [3, 7, 8, 9, 10, 39, ..., 47]: indices and half-open ``a:b`` ranges (None: all)."""
    if text is None:
        return None
    dims: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if ":" in part:
                a, b = part.split(":")
                dims.extend(range(int(a), int(b)))
            else:
                dims.append(int(part))
        except ValueError:
            raise IlkitError(f"--obs-dims {text!r}: {part!r} is not an index or an a:b range") from None
    return dims
