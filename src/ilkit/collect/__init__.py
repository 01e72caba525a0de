"""Recording demonstrations (scripted experts now; teleop devices and gates slot in here)."""

from ilkit.collect.recorder import CollectReport, collect, collected, dataset_info_for

__all__ = ["CollectReport", "collect", "collected", "dataset_info_for"]
