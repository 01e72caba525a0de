"""Episodes, storage, training windows and normalizers."""

from ilkit.data.dataset import Dataset, Episode, StepArrays
from ilkit.data.normalizer import Normalizer
from ilkit.data.schema import ACTION, ACTION_IS_PAD, INTERFACES, OBS, SOURCES, DatasetInfo, EpisodeMeta, Feature
from ilkit.data.windows import Windows

__all__ = ["ACTION", "ACTION_IS_PAD", "INTERFACES", "OBS", "SOURCES", "Dataset", "DatasetInfo", "Episode",
           "EpisodeMeta", "Feature", "Normalizer", "StepArrays", "Windows"]
