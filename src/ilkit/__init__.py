"""ilkit: an imitation-learning toolkit.

Collect demonstrations, store them as crash-safe episode datasets, train behaviour-cloning policies whose
output distribution fits the data, execute action chunks, fight compounding error, evaluate honestly.

``import ilkit`` loads nothing but this module (no env, no torch): import the part you use. The built-in
Gymnasium ids (``ilkit/Fork-v0``, ``ilkit/ForkDiscrete-v0``, ``ilkit/Track-v0``) are registered by
``import ilkit.envs`` (which ``make_env`` and every command imports), or on demand by
``gym.make("ilkit.envs:ilkit/Fork-v0")``.
"""

__version__ = "0.1.0"
