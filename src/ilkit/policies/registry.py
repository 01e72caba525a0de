"""The one place that maps a head name to its class."""

from __future__ import annotations

from ilkit.policies.heads.ar import ARHead
from ilkit.policies.heads.base import Head
from ilkit.policies.heads.categorical import CategoricalHead
from ilkit.policies.heads.diffusion import DiffusionHead
from ilkit.policies.heads.flow import FlowHead
from ilkit.policies.heads.gaussian import GaussianHead
from ilkit.policies.heads.mdn import MDNHead
from ilkit.policies.heads.mse import MSEHead

HEADS: dict[str, type[Head]] = {
    "mse": MSEHead,
    "gaussian": GaussianHead,
    "mdn": MDNHead,
    "categorical": CategoricalHead,
    "ar": ARHead,
    "diffusion": DiffusionHead,
    "flow": FlowHead,
}
