"""Policies: backbones, heads and the policy contract."""

from ilkit.policies.checkpoint import load_policy, save_policy
from ilkit.policies.config import PolicyConfig, PolicySpec
from ilkit.policies.ensemble import Ensemble
from ilkit.policies.policy import Policy, build_policy
from ilkit.policies.registry import HEADS

__all__ = ["HEADS", "Ensemble", "Policy", "PolicyConfig", "PolicySpec", "build_policy", "load_policy", "save_policy"]
