"""ilkit: an imitation-learning toolkit.

Collect demonstrations, store them as crash-safe episode datasets, train behaviour-cloning policies whose
output distribution fits the data, execute action chunks, fight compounding error, evaluate honestly.
"""

__version__ = "0.1.0"

from ilkit import envs as _envs  # noqa: F401  (registers ilkit/Fork-v0 and friends with Gymnasium)
