"""Recording demonstrations (scripted experts now; teleop devices and gates slot in here)."""

from ilkit.collect.recorder import CollectConfig, CollectReport, collect, dataset_info_for, ensure_demos

__all__ = ["CollectConfig", "CollectReport", "collect", "dataset_info_for", "ensure_demos"]
