"""Learning algorithms: behaviour cloning (and, built on it, DAgger)."""

from ilkit.algos.bc import TrainConfig, TrainResult, fit_normalizer, policy_config_for, train, train_ensemble, train_on_dataset

__all__ = ["TrainConfig", "TrainResult", "fit_normalizer", "policy_config_for", "train", "train_ensemble", "train_on_dataset"]
