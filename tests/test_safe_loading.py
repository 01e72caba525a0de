"""Safe loading: checkpoints and datasets are safetensors, parquet and JSON only, so a pickle planted under
one of their names is refused in one line without running it; no module unpickles; and no path written in
a dataset's or a run's metadata (or a link) leads out of its folder.

(The importers' own checks, that LeRobot, robomimic and Minari files are validated in full before anything
is written, and that their paths stay inside, are in tests/data/interop.)
"""

from __future__ import annotations

import json
import os
import pickle
import re
import shutil
from pathlib import Path

import pytest
import torch

import ilkit
from ilkit.collect import collect
from ilkit.errors import IlkitError

SRC = Path(ilkit.__file__).parent


class Marker:
    """Unpickling this creates the file at ``path`` (what a malicious file could do)."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self):
        return (Path.touch, (self.path,))


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("safe")
    collect("fork", root / "data", 2, seed=0)
    ilkit.train(root / "data", root / "run", steps=1, hidden=8, depth=1)
    return {"data": root / "data", "run": root / "run"}


def planted(tmp_path: Path, good: dict[str, Path], what: str, name: str, how: str) -> tuple[Path, Path]:
    """A copy of the good dataset or run with the file ``name`` replaced by a pickle (``how``: ``pickle``,
    a payload whose unpickling creates the marker, or ``torch``, a torch.save file holding it); returns the
    copy and the marker path."""
    copy, marker = tmp_path / what, tmp_path / "unpickled"
    shutil.copytree(good[what], copy)
    if how == "pickle":
        (copy / name).write_bytes(pickle.dumps({"weight": Marker(marker)}))
    else:
        torch.save({"weight": torch.zeros(2), "marker": Marker(marker)}, copy / name)
    return copy, marker


@pytest.mark.parametrize("how", ["pickle", "torch"])
@pytest.mark.parametrize(("what", "name", "message"), [
    ("run", "model.safetensors", "model.safetensors is not a readable safetensors file"),
    ("run", "config.json", "config.json is not"),
    ("data", "data/episode_000000.parquet", "episode 0: cannot read data/episode_000000.parquet"),
    ("data", "meta/info.json", "meta/info.json is not"),
    ("data", "meta/episodes.jsonl", "meta/episodes.jsonl line 1 is corrupt"),
])
def test_a_pickle_under_a_checkpoint_or_dataset_name_is_refused_unrun(tmp_path, good, what, name, message, how):
    copy, marker = planted(tmp_path, good, what, name, how)
    with pytest.raises(IlkitError) as e:
        if what == "run":
            ilkit.load_policy(copy)
        else:
            ds = ilkit.Dataset(copy)
            for i in range(len(ds)):
                ds.load_episode(i)
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)
    assert not marker.exists(), "the payload ran"


def test_the_cli_refuses_a_pickled_checkpoint_in_one_line(tmp_path, good, monkeypatch, capsys):
    import sys

    from ilkit import cli

    copy, marker = planted(tmp_path, good, "run", "model.safetensors", "torch")
    monkeypatch.setattr(sys, "argv", ["ilkit", "eval", str(copy), "--episodes", "1"])
    with pytest.raises(SystemExit) as e:
        cli.main()
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1 and "never unpickles" in err[0]
    assert not marker.exists()


# ---- no module can unpickle --------------------------------------------------------------------------------
UNSAFE = [
    (re.compile(r"\bpickle\.loads?\b|\bcPickle\b|\bdill\b|\bjoblib\.load\b|\bread_pickle\b|\bshelve\b"), "unpickles"),
    (re.compile(r"\bnp\.load\s*\([^)]*allow_pickle\s*=\s*True"), "np.load with allow_pickle=True"),
    (re.compile(r"\btorch\.load\s*\("), "torch.load"),
]
"""Calls that can run code from a file. ``torch.load`` is allowed only with ``weights_only=True`` and a
comment on its line saying why safetensors will not do."""


def test_no_module_under_src_calls_an_unpickler():
    found = []
    for path in sorted(SRC.rglob("*.py")):
        for n, line in enumerate(path.read_text().splitlines(), start=1):
            code = line.split("#", 1)[0]
            for pattern, what in UNSAFE:
                if not pattern.search(code):
                    continue
                if what == "torch.load" and "weights_only=True" in code and "#" in line:
                    continue
                found.append(f"{path.relative_to(SRC)}:{n}: {what}: {line.strip()}")
    assert not found, "\n".join(found)


def test_the_unpickler_check_can_fail(tmp_path):
    """The patterns catch the calls they name (so the test above is not vacuous)."""
    for text in ("x = pickle.load(f)", "pickle.loads(b)", "np.load(p, allow_pickle=True)", "torch.load(p)"):
        assert any(p.search(text) for p, _ in UNSAFE), text
    assert not any(p.search("safetensors.torch.load_file(p)") for p, _ in UNSAFE)


# ---- paths from metadata stay inside --------------------------------------------------------------------------
def edit_line(root: Path, **changes) -> None:
    path = root / "meta" / "episodes.jsonl"
    lines = path.read_text().splitlines()
    lines[0] = json.dumps({**json.loads(lines[0]), **changes})
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("index", ["../../outside", "/etc/passwd", -1, 1.5, "0"])
def test_an_episode_index_that_is_not_a_plain_number_is_refused(tmp_path, good, index):
    shutil.copytree(good["data"], tmp_path / "d")
    edit_line(tmp_path / "d", index=index)
    with pytest.raises(IlkitError, match=r"meta/episodes.jsonl line 1 is corrupt \(episode field index"):
        ilkit.Dataset(tmp_path / "d")


@pytest.mark.parametrize("name", ["data/episode_000000.parquet", "meta/info.json", "meta/episodes.jsonl", "data"])
def test_a_dataset_file_linked_out_of_the_folder_is_refused(tmp_path, good, name):
    """A link that leads out of the dataset (to a file elsewhere, possibly someone else's) is never followed."""
    root, outside = tmp_path / "d", tmp_path / "elsewhere"
    shutil.copytree(good["data"], root)
    outside.mkdir()
    target = outside / Path(name).name
    shutil.move(root / name, target)
    os.symlink(target, root / name)
    with pytest.raises(IlkitError, match=r"links to .*elsewhere.*, outside the dataset folder"):
        ilkit.Dataset(root)


def test_a_link_inside_the_folder_and_a_linked_dataset_folder_still_load(tmp_path, good):
    root = tmp_path / "d"
    shutil.copytree(good["data"], root)
    os.symlink(root, tmp_path / "link")  # the whole dataset under another name
    assert len(ilkit.Dataset(tmp_path / "link")) == 2
    (root / "data" / "episode_000001.parquet").unlink()
    os.symlink(root / "data" / "episode_000000.parquet", root / "data" / "episode_000001.parquet")
    ds = ilkit.Dataset(root)  # (inside: allowed; the length check then catches the wrong file if lengths differ)
    assert len(ds) == 2


@pytest.mark.parametrize("members", [["../run"], ["/tmp"], ["."], ["member/../.."]])
def test_ensemble_members_outside_the_run_are_refused(tmp_path, good, members):
    run = tmp_path / "ens"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"ensemble": {"members": members, "combine": "mean"}}))
    with pytest.raises(IlkitError, match=r"'ensemble.members' .* must name subdirectories of the run"):
        ilkit.load_policy(run)


def test_an_ensemble_member_linked_out_of_the_run_is_refused(tmp_path, good):
    run = tmp_path / "ens"
    run.mkdir()
    os.symlink(good["run"], run / "member-0")
    (run / "config.json").write_text(json.dumps({"ensemble": {"members": ["member-0"], "combine": "mean"}}))
    with pytest.raises(IlkitError, match=r"must name subdirectories of the run"):
        ilkit.load_policy(run)
