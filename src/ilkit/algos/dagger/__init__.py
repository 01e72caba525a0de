"""DAgger and human-gated DAgger: config, the round loop, agents, gates, queries and correction buffers."""

from ilkit.algos.dagger.config import DaggerConfig
from ilkit.algos.dagger.loop import DaggerRun

__all__ = ["DaggerConfig", "DaggerRun"]
