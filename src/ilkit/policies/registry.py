"""The one place that maps a head name to its class."""

from __future__ import annotations

from ilkit.policies.heads.base import Head
from ilkit.policies.heads.mse import MSEHead

HEADS: dict[str, type[Head]] = {
    "mse": MSEHead,
}
