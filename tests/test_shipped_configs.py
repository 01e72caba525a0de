"""Every config under configs/ loads into the config of the command it names (a figure is one command)."""

from pathlib import Path

import pytest

from ilkit.algos.dagger.config import DaggerConfig
from ilkit.bench.chunking import ChunkingConfig
from ilkit.bench.compounding import CompoundingConfig
from ilkit.bench.dagger import BenchConfig
from ilkit.bench.delay import DelayConfig
from ilkit.bench.interfaces import InterfacesConfig
from ilkit.bench.multimodal import MultimodalConfig
from ilkit.bench.recorder import RecorderConfig
from ilkit.bench.storage import StorageConfig
from ilkit.bench.speed import SpeedConfig
from ilkit.bench.steps import StepsConfig
from ilkit.bench.training import TrainingBenchConfig
from ilkit.bench.suite import SuiteConfig
from ilkit.bench.visuomotor import VisuomotorConfig
from ilkit.cli import DemoConfig
from ilkit.config import from_dict, read_file

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
CLASSES = {"demo": DemoConfig, "dagger": DaggerConfig, "bench/chunking": ChunkingConfig, "bench/compounding": CompoundingConfig, "bench/multimodal": MultimodalConfig,
           "bench/suite": SuiteConfig, "bench/suite-relative": SuiteConfig, **{f"bench/{n}": SuiteConfig for n in (
               "metaworld-50", "metaworld-50-full", "metaworld-50-flow", "metaworld-pixels")}, "bench/dagger": BenchConfig,
           "bench/interfaces": InterfacesConfig, "bench/recorder": RecorderConfig,
           "bench/storage": StorageConfig, "bench/delay": DelayConfig, "bench/speed": SpeedConfig, "bench/steps": StepsConfig,
           "bench/training": TrainingBenchConfig,
           **{f"bench/{n}": VisuomotorConfig for n in ("pusht", "fork-pixels", "person-in-view")}}


def config_class(path: Path) -> type:
    rel = path.relative_to(CONFIGS).with_suffix("").as_posix()
    return CLASSES.get(rel) or CLASSES[rel.rsplit("/", 1)[0]]


@pytest.mark.parametrize("path", sorted(CONFIGS.rglob("*.yaml")), ids=lambda p: p.name)
def test_a_shipped_config_loads(path):
    data = read_file(path)
    data.pop("envs", None) if config_class(path) is BenchConfig else None  # bench dagger takes its envs beside its config
    cfg = from_dict(config_class(path), data, str(path))
    assert all(getattr(cfg, k) == (tuple(v) if isinstance(v, list) and isinstance(getattr(cfg, k), tuple) else v)
               for k, v in data.items() if not isinstance(v, dict) and not (isinstance(v, list) and v and isinstance(v[0], dict)))


def test_every_figure_in_results_names_a_shipped_config():
    results = (CONFIGS.parent / "docs" / "results.md").read_text()
    named = {part.split()[0].rstrip("`") for part in results.split("--config ")[1:]}
    assert named and all((CONFIGS.parent / n).is_file() for n in named), sorted(n for n in named if not (CONFIGS.parent / n).is_file())
