"""The flat, typed policy config stored in every checkpoint's config.json."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from ilkit.errors import IlkitError


@dataclass
class PolicyConfig:
    """Everything needed to rebuild a policy's modules (weights come from model.safetensors)."""

    head: str = "mse"
    """Output distribution: a name in ``ilkit.policies.registry.HEADS``."""
    obs_shape: tuple[int, ...] = (1,)
    """Shape of one observation step."""
    action_dim: int = 1
    """Action size per step (1 for discrete actions)."""
    action_choices: int | None = None
    """Number of discrete choices, or None for continuous actions."""
    chunk: int = 1
    """Actions predicted per query: pi(a_t..a_t+k-1 | o_t-n_obs+1..o_t)."""
    n_obs: int = 1
    """Observation history length the policy conditions on."""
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

    def __post_init__(self) -> None:
        self.obs_shape = tuple(int(s) for s in self.obs_shape)
        if self.chunk < 1:
            raise IlkitError(f"chunk must be >= 1, got {self.chunk}")
        if self.n_obs < 1:
            raise IlkitError(f"n_obs must be >= 1, got {self.n_obs}")
        if self.hidden < 1 or self.depth < 0:
            raise IlkitError(f"hidden must be >= 1 and depth >= 0, got hidden={self.hidden}, depth={self.depth}")
        if not 0.0 <= self.dropout < 1.0:
            raise IlkitError(f"dropout must be in [0, 1), got {self.dropout}")

    @property
    def discrete(self) -> bool:
        return self.action_choices is not None

    @property
    def obs_size(self) -> int:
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
