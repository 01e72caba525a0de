"""ilkit: an imitation-learning toolkit.

Collect demonstrations, store them as crash-safe episode datasets, train behaviour-cloning policies whose
output distribution fits the data, execute action chunks, fight compounding error, evaluate honestly.

``import ilkit`` loads nothing but this module and ``ilkit.registration`` (no Gymnasium, no env, no torch):
import the part you use. It registers the Gymnasium ids ``ilkit/Fork-v0``, ``ilkit/ForkDiscrete-v0``,
``ilkit/Track-v0`` and the adapters' ``ilkit/PushT-v0``, ``ilkit/LunarLander-v0``, ``ilkit/MetaWorld-v0``
(``ilkit.registration``), so ``gymnasium.make("ilkit/Fork-v0")`` works after it.
"""

from ilkit import registration as _registration

__version__ = "0.1.0"

_registration.register_on_import()
