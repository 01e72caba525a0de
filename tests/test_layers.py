"""Import direction: a module of ilkit imports its own layer or lower ones, never a higher one.

Layers, bottom to top (``docs``: data flows one way)::

    ilkit (the root package: version, lazy API names), errors, registration (Gymnasium ids as strings)
    -> data, config -> envs -> execute -> policies -> rollout -> collect -> algos -> eval -> bench
    -> api, demo, cli, cli_data, cli_common, cli_bench, cli_interop

The root package's lazy API names (``ilkit.train``, ...; PEP 562) point up to ``ilkit.api`` by design: they
are looked up by name on first use (``importlib.import_module`` with a computed name, which the parser
below does not follow), never at ``import ilkit``.

Every module under ``src/ilkit`` is parsed with ``ast``: ``import``/``from ... import`` statements at any
depth (inside functions too, and under ``if TYPE_CHECKING``) and ``importlib.import_module("...")`` calls
with a literal name. ``ALLOWED`` lists the known exceptions, each with why it is still there; remove an
entry once its import is gone (``test_allow_list_has_no_stale_entries`` says when).
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

import ilkit

SRC = Path(ilkit.__file__).resolve().parent
LAYERS: tuple[tuple[str, ...], ...] = (
    ("ilkit", "errors", "registration"),
    ("data", "config"),
    ("envs",),
    ("execute",),
    ("policies",),
    ("rollout",),
    ("collect",),
    ("algos",),
    ("eval",),
    ("bench",),
    ("api", "demo", "cli", "cli_data", "cli_common", "cli_bench", "cli_interop"),
)
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}

ALLOWED: dict[tuple[str, str], str] = {
}
"""(importing module, imported module) -> why the upward import is still there."""


def module_name(path: Path) -> str:
    """``src/ilkit/envs/fork.py`` -> ``ilkit.envs.fork``; a package's ``__init__.py`` -> the package."""
    parts = ("ilkit",) + path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES: dict[str, Path] = {module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def component(module: str) -> str:
    """The layer component of an ``ilkit`` module: ``ilkit.envs.fork`` -> ``envs``; the root package -> ``ilkit``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "ilkit"


def imported_modules(module: str, tree: ast.AST) -> list[tuple[int, str]]:
    """(line, ilkit module) for every import of an ilkit module in ``tree``, relative imports resolved."""
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:  # ``from ilkit import envs`` imports the submodule ilkit.envs
                sub = f"{base}.{alias.name}"
                found.append((node.lineno, sub if sub in MODULES else base))
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            found.append((node.lineno, node.args[0].value))
    return [(line, name) for line, name in found if name == "ilkit" or name.startswith("ilkit.")]


def upward_imports() -> list[tuple[str, str, str]]:
    """(importing module, imported module, 'file:line ...' description) for every import that points up."""
    out: list[tuple[str, str, str]] = []
    for module, path in MODULES.items():
        here = LAYER[component(module)]
        for line, target in sorted(set(imported_modules(module, ast.parse(path.read_text(), str(path))))):
            there = LAYER.get(component(target))
            if there is not None and there > here:
                out.append((module, target, f"{path.relative_to(SRC.parent)}:{line}: {module} ({component(module)}) "
                                            f"imports {target} ({component(target)}), a higher layer"))
    return out


def test_every_package_component_has_a_layer():
    unknown = sorted({component(m) for m in MODULES} - set(LAYER))
    assert not unknown, f"add these to LAYERS in tests/test_layers.py: {unknown}"


def test_no_module_imports_a_higher_layer():
    bad = [desc for module, target, desc in upward_imports() if (module, target) not in ALLOWED]
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_allow_list_has_no_stale_entries():
    found = {(module, target) for module, target, _ in upward_imports()}
    stale = sorted(set(ALLOWED) - found)
    assert not stale, f"these upward imports are gone: remove them from ALLOWED: {stale}"


@pytest.mark.parametrize("source, expect", [
    ("from ilkit.bench import dagger\n", "ilkit.bench.dagger"),
    ("def f():\n    from ilkit.cli import app\n", "ilkit.cli"),
    ("from ..bench.dagger import x\n", "ilkit.bench.dagger"),
    ("import importlib\nimportlib.import_module('ilkit.eval.plots')\n", "ilkit.eval.plots"),
    ("from ilkit import demo\n", "ilkit.demo"),
])
def test_the_parser_sees_upward_imports_at_any_depth(source, expect):
    # as if written in ilkit/envs/fork.py (layer envs): each source names a higher layer
    found = [name for _, name in imported_modules("ilkit.envs.fork", ast.parse(source))]
    assert found == [expect]
    assert LAYER[component(expect)] > LAYER["envs"]


def fresh_modules(code: str) -> set[str]:
    """The top-level names in ``sys.modules`` after ``code`` runs in a fresh interpreter (this one's path)."""
    probe = code + "\nimport sys\nprint(' '.join(sorted(sys.modules)))\n"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    return set(out.stdout.split())


HEAVY = ("torch", "metaworld", "gym_pusht", "Box2D")


def test_import_ilkit_is_light():
    loaded = fresh_modules("import ilkit")
    assert not [m for m in loaded if m.split(".")[0] in HEAVY], "import ilkit loads an optional or heavy package"
    assert "ilkit.envs" not in loaded and "gymnasium" not in loaded, "import ilkit loads the envs (import ilkit.envs for them)"


def test_import_ilkit_envs_loads_no_optional_package():
    loaded = fresh_modules("import ilkit.envs")
    assert "ilkit.envs.registry" in loaded
    assert not [m for m in loaded if m.split(".")[0] in HEAVY]
