"""Learning algorithms: behaviour cloning (and, built on it, DAgger)."""

from ilkit.algos.bc import TrainConfig, TrainResult, fit_normalizer, fit_policy, train, train_ensemble, train_on_dataset

__all__ = ["TrainConfig", "TrainResult", "fit_normalizer", "fit_policy", "train", "train_ensemble", "train_on_dataset"]
