"""Bad input, one table: every command given a wrong path, a dataset that disagrees with the env or the
policy, NaN, an empty dataset, an out-of-range discrete action, an unknown name, contradictory options, a
checkpoint from another version or env, or a config file with unknown keys answers with one line on
stderr naming the thing and what to do, and exit code 2 (no traceback). A second table does the same for
the Python API (``IlkitError`` with its message).

The commands run in this process through ``ilkit.cli.main`` (what the console script runs), so a case
costs milliseconds; every case fails before any real work starts. The inputs are built once per module
(``Places``) from two tiny datasets and one tiny run.
"""

from __future__ import annotations

import json
import logging
import shutil
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ilkit import cli
from ilkit.errors import IlkitError


# ---- inputs ------------------------------------------------------------------------------------------------
class Places:
    """Named inputs for the tables, each made on first use under one temporary folder: ``{name}`` in a
    case's argv is replaced by the path ``get(name)`` returns."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._made: dict[str, Path] = {}

    def get(self, name: str) -> Path:
        if name not in self._made:
            self._made[name] = getattr(self, f"_{name.replace('-', '_')}")()
        return self._made[name]

    def fill(self, argv: list[str]) -> tuple[list[str], Path]:
        """``argv`` with its ``{name}``s replaced, and the case's fresh ``{new}`` path."""
        self._made.pop("new", None)
        out = []
        for arg in argv:
            while "{" in arg:
                start, end = arg.index("{"), arg.index("}")
                arg = arg[:start] + str(self.get(arg[start + 1:end])) + arg[end + 1:]
            out.append(arg)
        return out, self.get("new")

    # the building blocks
    def _missing(self) -> Path:
        return self.root / "does-not-exist"

    def _file(self) -> Path:
        (p := self.root / "a-file.txt").write_text("not a dataset\n")
        return p

    def _empty_dir(self) -> Path:
        (p := self.root / "empty-dir").mkdir()
        return p

    def _new(self) -> Path:
        self._count = getattr(self, "_count", 0) + 1
        return self.root / f"new-{self._count}"  # a fresh name per case (``fill``): a failed command must not create it

    def _dataset(self) -> Path:
        from ilkit.collect import collect

        collect("fork", self.root / "fork", 2, seed=0)
        return self.root / "fork"

    def _discrete_dataset(self) -> Path:
        from ilkit.collect import collect

        collect("fork-discrete", self.root / "fork-discrete", 1, seed=0)
        return self.root / "fork-discrete"

    def _run(self) -> Path:
        from ilkit.api import train

        train(self.get("dataset"), self.root / "run", steps=2, hidden=8, depth=1, batch_size=8)
        return self.root / "run"

    def _copy(self, name: str, of: str) -> Path:
        shutil.copytree(self.get(of), self.root / name)
        return self.root / name

    def _rewrite_episode(self, root: Path, index: int, edit: Callable[[pa.Table], pa.Table]) -> None:
        """Rewrites an episode's file, and drops its checksum from meta/episodes.jsonl (as an older ilkit wrote
        it) so that the values themselves are checked."""
        path = root / "data" / f"episode_{index:06d}.parquet"
        pq.write_table(edit(pq.read_table(path)), path)
        log = root / "meta" / "episodes.jsonl"
        lines = [json.loads(x) for x in log.read_text().splitlines()]
        lines[index].pop("crc32")
        log.write_text("".join(json.dumps(x) + "\n" for x in lines))

    def _edit_json(self, path: Path, edit: Callable[[dict], Any]) -> None:
        obj = json.loads(path.read_text())
        edit(obj)
        path.write_text(json.dumps(obj))

    # datasets that are wrong in one way
    def _empty_dataset(self) -> Path:
        root = self._copy("empty", "dataset")
        shutil.rmtree(root / "data")
        (root / "data").mkdir()
        (root / "meta" / "episodes.jsonl").write_text("")
        return root

    def _nan_dataset(self) -> Path:
        root = self._copy("nan", "dataset")

        def nan(table: pa.Table) -> pa.Table:
            col = table.column("observation.state").combine_chunks()
            values = col.flatten().to_numpy().copy()
            values[5] = np.nan
            at = table.column_names.index("observation.state")
            return table.set_column(at, table.field(at), pa.FixedSizeListArray.from_arrays(pa.array(values), col.type.list_size))

        self._rewrite_episode(root, 0, nan)
        return root

    def _out_of_range_dataset(self) -> Path:
        root = self._copy("out-of-range", "discrete_dataset")

        def seven(table: pa.Table) -> pa.Table:
            col = table.column("action").combine_chunks()
            values = col.flatten().to_numpy().copy()
            values[3] = 7  # fork-discrete has 3 choices
            at = table.column_names.index("action")
            return table.set_column(at, table.field(at), pa.FixedSizeListArray.from_arrays(pa.array(values), col.type.list_size))

        self._rewrite_episode(root, 0, seven)
        return root

    def _wrong_shape_dataset(self) -> Path:
        """info.json declares a 3-number state where the env (and the files) have more."""
        root = self._copy("wrong-shape", "dataset")
        self._edit_json(root / "meta" / "info.json", lambda d: d["features"]["observation.state"].update(shape=[3]))
        return root

    def _other_env_dataset(self) -> Path:
        """A consistent dataset that says it was recorded on track, whose observations are not fork's."""
        from ilkit.collect import collect

        collect("track", self.root / "track", 1, seed=0, env_kwargs={"horizon": 5})
        return self.root / "track"

    def _relabeled_dataset(self) -> Path:
        """track's episodes under info.json's env_id 'fork': consistent files, the wrong env."""
        root = self._copy("relabeled", "other_env_dataset")
        self._edit_json(root / "meta" / "info.json", lambda d: d.update(env_id="fork", extra={}))
        return root

    def _unknown_env_dataset(self) -> Path:
        root = self._copy("unknown-env", "dataset")
        self._edit_json(root / "meta" / "info.json", lambda d: d.update(env_id="nope-v0"))
        return root

    def _corrupt_info_dataset(self) -> Path:
        root = self._copy("corrupt-info", "dataset")
        (root / "meta" / "info.json").write_text("{not json")
        return root

    def _newer_dataset(self) -> Path:
        root = self._copy("newer", "dataset")
        self._edit_json(root / "meta" / "info.json", lambda d: d.update(format_version=99))
        return root

    # runs that are wrong in one way
    def _newer_run(self) -> Path:
        root = self._copy("newer-run", "run")
        self._edit_json(root / "config.json", lambda d: d.update(format_version=99))
        return root

    def _other_env_run(self) -> Path:
        """A run trained on fork whose config says its dataset came from track (observations differ)."""
        root = self._copy("other-env-run", "run")
        self._edit_json(root / "config.json", lambda d: d["dataset"].update(env_id="track", env_kwargs={}))
        return root

    def _pickle_run(self) -> Path:
        """A run whose model.safetensors is a pickle that would create ``pickle-ran`` when unpickled."""
        root = self._copy("pickle-run", "run")
        (root / "model.safetensors").write_bytes(pickle_payload(self.root / "pickle-ran"))
        return root

    def _no_weights_run(self) -> Path:
        root = self._copy("no-weights-run", "run")
        (root / "model.safetensors").unlink()
        return root

    # settings files
    def _unknown_key_config(self) -> Path:
        (p := self.root / "unknown-key.yaml").write_text("bogus_key: 1\n")
        return p

    def _unknown_nested_config(self) -> Path:
        (p := self.root / "unknown-nested.json").write_text(json.dumps({"train": {"stepz": 5}}))
        return p

    def _not_yaml_config(self) -> Path:
        (p := self.root / "settings.yaml").write_text("a: [1, 2\n")
        return p

    def _txt_config(self) -> Path:
        (p := self.root / "settings.txt").write_text("steps = 5\n")
        return p

    # files of other tools
    def _not_hdf5(self) -> Path:
        (p := self.root / "demo.hdf5").write_text("not an HDF5 file\n")
        return p

    def _not_lerobot(self) -> Path:
        (p := self.root / "not-lerobot" / "meta").mkdir(parents=True)
        (p / "info.json").write_text(json.dumps({"codebase_version": "v9.9"}))
        return p.parent


class _Marker:
    """Unpickling this creates the file at ``path`` (what a malicious checkpoint could do)."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


def pickle_payload(marker: Path) -> bytes:
    import pickle

    return pickle.dumps({"weights": _Marker(marker)})


@pytest.fixture(scope="module")
def places(tmp_path_factory) -> Places:
    return Places(tmp_path_factory.mktemp("bad-input"))


def run_main(argv: list[str], monkeypatch, capsys) -> tuple[int, str, str]:
    """``ilkit ARGV`` in this process: (exit code, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["ilkit", *argv])
    monkeypatch.setattr(logging.getLogger(), "handlers", [])  # main() adds its stderr handler afresh
    with pytest.raises(SystemExit) as e:
        cli.main()
    out = capsys.readouterr()
    return e.value.code, out.out, out.err


# ---- the command table ---------------------------------------------------------------------------------------
# (argv with {place} names, the message substring); every case: exit 2, one line on stderr, no traceback.
CASES: list[tuple[list[str], str]] = [
    # collect
    (["collect", "nope", "--out", "{new}"], "unknown env 'nope'"),
    (["collect", "fork", "--out", "{new}", "--num-envs", "0"], "--num-envs must be >= 1"),
    (["collect", "fork", "--out", "{new}", "--expert", "wat"], "expert"),
    (["collect", "fork", "--out", "{new}", "--keep", "some"], "--keep 'some': use success or all"),
    (["collect", "fork", "--out", "{new}", "--episodes", "0"], "--episodes must be >= 1"),
    (["collect", "fork", "--out", "{new}", "--config", "{unknown_key_config}"], "unknown setting bogus_key"),
    (["collect", "fork", "--out", "{new}", "--config", "{missing}.yaml"], "no such file"),
    (["collect", "fork", "--out", "{new}", "--config", "{txt_config}"], "use a file ending in"),
    (["collect", "fork", "--out", "{new}", "--config", "{not_yaml_config}"], "cannot be parsed"),
    (["collect", "fork", "--out", "{new}", "--set", "episodes"], "expected key=value"),
    (["collect", "fork", "--out", "{new}", "--env-kwargs", "nosuch=1"], "bad --env-kwargs"),
    (["collect", "track", "--out", "{dataset}", "--episodes", "1"], "exists with a different feature schema; use a new --out"),
    (["collect", "fork", "--out", "{file}", "--episodes", "1"], "a-file.txt: a file, not a dataset directory"),
    (["collect", "fork", "--out", "{relabeled_dataset}", "--episodes", "1"], "exists with a different feature schema"),
    # record
    (["record", "fork", "--out", "{new}", "--mode", "wat"], "mode"),
    (["record", "fork", "--out", "{new}", "--device", "wat"], "device"),
    (["record", "fork", "--out", "{new}", "--ui", "wat"], "ui"),
    (["record", "fork", "--set", "port=9000"], "port and host set where the web page is served: add --ui web"),
    (["record", "fork"], "give --out DIR"),
    (["record", "nope", "--out", "{new}"], "unknown env 'nope'"),
    (["record", "fork", "--out", "{new}", "--config", "{unknown_key_config}"], "unknown setting bogus_key"),
    (["record", "fork", "--out", "{dataset}"], "already holds a dataset: add --resume"),
    # info
    (["info", "{missing}"], "no such directory"),
    (["info", "{file}"], "a file, not a dataset directory"),
    (["info", "{empty_dir}"], "missing meta/info.json"),
    (["info", "{corrupt_info_dataset}"], "meta/info.json is not valid JSON"),
    (["info", "{newer_dataset}"], "format_version 99 is newer"),
    (["info", "{nan_dataset}", "--verify"], "observation.state has NaN or inf at step"),
    (["info", "{out_of_range_dataset}", "--verify"], "action has value 7 outside 0..4"),
    (["info", "{wrong_shape_dataset}", "--verify"], "does not match its declared shape"),
    # replay
    (["replay", "{missing}", "--episode", "0"], "no such directory"),
    (["replay", "{dataset}", "--episode", "9"], "no episode 9"),
    (["replay", "{unknown_env_dataset}", "--episode", "0"], "unknown env 'nope-v0'"),
    (["replay", "{wrong_shape_dataset}", "--episode", "0"], "observation"),
    (["replay", "{dataset}", "--episode", "0", "--video", "{new}.txt"], ".mp4"),
    (["replay", "{relabeled_dataset}", "--episode", "0"], "the env's observation has 6 values but the recorded one 2"),
    # edit
    (["edit", "{missing}", "--delete-episodes", "0"], "no such directory"),
    (["edit", "{dataset}", "--delete-episodes", "9"], "no episode 9"),
    (["edit", "{dataset}", "--delete-episodes", "a,b"], "--delete-episodes 'a,b': expected comma-separated int"),
    (["edit", "{dataset}", "--delete-episodes", "0,1"], "would leave no dataset"),
    (["edit", "{dataset}", "--delete-episodes", "0,0"], "listed twice"),
    # train
    (["train", "{missing}", "--out", "{new}"], "no such directory"),
    (["train", "{file}", "--out", "{new}"], "a file, not a dataset directory"),
    (["train", "{dataset}", "--out", "{new}", "--policy", "wat"], "unknown policy 'wat'"),
    (["train", "{dataset}", "--out", "{new}", "--execute", "bogus"], "unknown executor 'bogus'"),
    (["train", "{dataset}", "--out", "{new}", "--policy", "categorical"], "needs discrete actions"),
    (["train", "{dataset}", "--out", "{new}", "--chunk", "0"], "policy.chunk must be >= 1"),
    (["train", "{dataset}", "--out", "{new}", "--set", "train.lr=nan"], "train.lr = nan is not a number"),
    (["train", "{dataset}", "--out", "{new}", "--config", "{unknown_nested_config}"], "unknown setting train.stepz"),
    (["train", "{dataset}", "--out", "{dataset}"], "already exists and is not empty"),
    (["train", "{empty_dataset}", "--out", "{new}"], "no episodes"),
    (["train", "{nan_dataset}", "--out", "{new}"], "NaN or inf"),
    (["train", "{out_of_range_dataset}", "--out", "{new}"], "outside 0..4"),
    (["train", "{wrong_shape_dataset}", "--out", "{new}"], "does not match its declared shape"),
    # eval
    (["eval", "{missing}"], "no such directory"),
    (["eval", "{empty_dir}"], "missing config.json"),
    (["eval", "{run}", "--env", "nope"], "unknown env 'nope'"),
    (["eval", "{run}", "--env", "track"], "policy expects observations of shape"),
    (["eval", "{other_env_run}"], "policy expects observations of shape"),
    (["eval", "{run}", "--execute", "bogus"], "unknown executor 'bogus'"),
    (["eval", "{run}", "--num-envs", "0"], "num_envs"),
    (["eval", "{run}", "--episodes", "0"], "episodes"),
    (["eval", "{run}", "--expert", "scripted", "--env", "fork"], "give either a RUN directory or --expert, not both"),
    (["eval", "--expert", "scripted"], "--expert needs --env"),
    (["eval"], "give a RUN directory"),
    (["eval", "{newer_run}"], "format_version 99"),
    (["eval", "{pickle_run}"], "is not a readable safetensors file"),
    (["eval", "{no_weights_run}"], "missing model.safetensors"),
    (["eval", "{run}", "--plot", "{new}.txt"], "use a file ending in .png"),
    (["eval", "{run}", "--config", "{unknown_key_config}"], "unknown setting bogus_key"),
    # dagger
    (["dagger", "nope", "--out", "{new}"], "unknown env 'nope'"),
    (["dagger", "fork"], "give ENV and --out RUNDIR"),
    (["dagger", "fork", "--out", "{new}", "--policy", "wat"], "unknown policy 'wat'"),
    (["dagger", "fork", "--out", "{new}", "--gate", "wat"], "--gate 'wat': use none, auto or human"),
    (["dagger", "fork", "--out", "{new}", "--gate", "auto", "--device", "mouse"], "they need --gate human"),
    (["dagger", "--resume", "{missing}"], "no dagger.json there (not a DAgger run directory)"),
    (["dagger", "--resume", "{run}", "--policy", "mdn"], "drop --policy"),
    (["dagger", "fork", "--out", "{new}", "--data", "{other_env_dataset}"], "track"),
    (["dagger", "fork", "--out", "{new}", "--config", "{unknown_key_config}"], "unknown setting bogus_key"),
    (["dagger", "track", "--out", "{new}", "--init", "{run}"], "policy expects observations of shape (6,) and action_dim 1, but env 'track' gives (2,)"),
    (["dagger", "fork", "--out", "{new}", "--sampler", "wat"], "--sampler 'wat'"),
    (["dagger", "fork", "--out", "{new}", "--init", "{newer_run}"], "format_version 99"),
    # demo
    (["demo", "--out", "{new}", "--demos", "0"], "--demos 0"),
    (["demo", "--out", "{new}", "--config", "{unknown_key_config}"], "unknown setting bogus_key"),
    # report
    (["diagnose", "{missing}"], "no such directory"),
    (["diagnose", "{dataset}", "--set", "min_weight=0.7"], "min_weight must be in (0, 0.5)"),
    (["diagnose", "{dataset}", "--plot", "{new}.txt"], "--plot"),
    (["eval", "--expert", "scripted", "--env", "fork", "--shift"], "--shift measures a policy"),
    (["train", "{dataset}", "--out", "{new}", "--device", "tpu"], "use auto, cpu, cuda or cuda:N"),
    (["report", "{missing}"], "no such file or directory"),
    (["report", "{run}", "--out", "{new}.txt"], "use a .html path"),
    (["report", "{run}", "--episodes", "-1"], "must be >= 0"),
    (["report", "{newer_run}"], "format_version 99"),
    (["report", "{file}"], "give a run directory"),
    # bench
    (["bench", "chunking", "--envs", "nope", "--out", "{new}"], "unknown env 'nope'"),
    (["bench", "chunking", "--out", "{new}", "--config", "{unknown_key_config}"], "unknown setting bogus_key"),
    (["bench", "chunking", "--out", "{new}", "--policy", "wat"], "--policy 'wat' is not a head: use one of mse"),
    (["bench", "compounding", "--noise", "-1", "--plot", "{new}.png"], "noise must be >= 0"),
    (["bench", "compounding", "--plot", "{new}.txt"], "use a file ending in .png"),
    (["bench", "dagger", "--envs", "fork", "--methods", "bc"], "--methods bc: choose from"),
    (["bench", "dagger", "--envs", "fork", "--samplers", "mixed"], "--sampler 'mixed'"),
    (["bench", "dagger", "--envs", "fork", "--config", "{unknown_key_config}"], "unknown setting bogus_key"),
    (["bench", "suite", "--tasks", "nope", "--out", "{new}"], "unknown env 'nope'"),
    (["bench", "suite", "--tasks", "fork", "--out", "{new}", "--execute", "bogus"], "unknown executor"),
    (["bench", "interfaces", "--interfaces", "telepathy", "--out", "{new}"], "telepathy"),
    (["bench", "interfaces", "--envs", "nope", "--out", "{new}"], "unknown env 'nope'"),
    (["bench", "recorder", "--envs", "nope"], "unknown env 'nope'"),
    (["bench", "recorder", "--seconds", "-1"], "seconds"),
    (["bench", "multimodal", "--out", "{new}", "--heads", "wat"], "unknown head(s) wat: use mse"),
    (["bench", "storage", "--codecs", "wat"], "wat"),
    (["bench", "storage", "--episodes", "0"], "episodes"),
    (["bench", "visuomotor", "--out", "{new}", "--heads", "wat"], "unknown policy 'wat'"),
    (["bench", "speed", "--heads", "wat"], "head 'wat' is not one of mse"),
    (["bench", "speed", "--config", "{unknown_key_config}"], "unknown setting bogus_key"),
    # export / import
    (["export", "lerobot", "{missing}", "--out", "{new}"], "no such directory"),
    (["export", "lerobot", "{dataset}", "--out", "{new}", "--version", "v9"], "v9"),
    (["export", "lerobot", "{dataset}", "--out", "{run}"], "already exists"),
    (["export", "lerobot", "{nan_dataset}", "--out", "{new}"], "NaN or inf"),
    (["import", "lerobot", "{missing}", "--out", "{new}"], "no such folder"),
    (["import", "lerobot", "{empty_dir}", "--out", "{new}"], "meta/info.json"),
    (["import", "lerobot", "{not_lerobot}", "--out", "{new}"], "v9.9"),
    (["export", "robomimic", "{missing}", "--out", "{new}.hdf5"], "no such directory"),
    (["export", "robomimic", "{dataset}", "--out", "{new}.hdf5", "--mask", "valid"], "--mask 'valid': expected KEY=EPISODES"),
    (["export", "robomimic", "{dataset}", "--out", "{file}"], "already exists"),
    (["import", "robomimic", "{missing}.hdf5", "--out", "{new}"], "no such file"),
    (["import", "robomimic", "{not_hdf5}", "--out", "{new}"], "not an HDF5 file"),
    (["export", "minari", "{missing}", "--out", "./x/fork-v0"], "no such directory"),
    (["export", "minari", "{dataset}", "--out", "bad id"], "bad id"),
    (["import", "minari", "{missing}", "--out", "{new}"], "does-not-exist"),
    (["import", "minari", "{empty_dir}", "--out", "{new}"], "empty-dir"),
]


def _case_id(case: tuple[list[str], str]) -> str:
    return " ".join(a.strip("{}") for a in case[0])


@pytest.mark.parametrize("argv, message", CASES, ids=[_case_id(c) for c in CASES])
def test_every_command_answers_bad_input_with_one_line_and_exit_2(argv, message, places, monkeypatch, capsys):
    args, new = places.fill(argv)
    code, _, err = run_main(args, monkeypatch, capsys)
    lines = [x for x in err.strip().splitlines() if not x.startswith("ilkit: warning: ")]  # (old flags warn on a line of their own)
    assert code == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert message in lines[0], lines[0]
    assert not any(new.parent.glob(new.name + "*")), f"the failed command left {new}"



# ---- the Python API table ------------------------------------------------------------------------------------
def _train(p: Places, data: str, **kw: Any) -> Any:
    import ilkit

    return ilkit.train(p.get(data), **{"steps": 1, "hidden": 8, "depth": 1, **kw})


def _evaluate(p: Places, run: str | None, **kw: Any) -> Any:
    import ilkit

    return ilkit.evaluate(p.get(run) if run else None, **{"episodes": 1, **kw})


def _dataset(p: Places, name: str, episode: int | None = None) -> Any:
    import ilkit

    ds = ilkit.Dataset(p.get(name))
    return ds if episode is None else ds.load_episode(episode)


def _load_policy(p: Places, name: str) -> Any:
    import ilkit

    return ilkit.load_policy(p.get(name))


def _collect(p: Places, env: str, **kw: Any) -> Any:
    import ilkit

    return ilkit.collect.collect(env, p.get("new"), **{"episodes": 1, **kw})


API_CASES: list[tuple[str, Callable[[Places], Any], str]] = [
    ("train missing dataset", lambda p: _train(p, "missing"), "no such directory"),
    ("train unknown head", lambda p: _train(p, "dataset", policy="wat"), "unknown policy 'wat'"),
    ("train unknown setting", lambda p: _train(p, "dataset", stepz=3), "unknown setting stepz"),
    ("train wrong type", lambda p: _train(p, "dataset", steps="many"), "steps = 'many'"),
    ("train contradictory head", lambda p: _train(p, "dataset", policy="categorical"), "needs discrete actions"),
    ("train empty dataset", lambda p: _train(p, "empty_dataset"), "no episodes"),
    ("train NaN", lambda p: _train(p, "nan_dataset"), "NaN or inf"),
    ("train discrete out of range", lambda p: _train(p, "out_of_range_dataset"), "outside 0..4"),
    ("train out not empty", lambda p: ilkit_train_into(p), "already exists and is not empty"),
    ("evaluate nothing", lambda p: _evaluate(p, None), "give a RUN directory"),
    ("evaluate missing run", lambda p: _evaluate(p, "missing"), "no such directory"),
    ("evaluate unknown env", lambda p: _evaluate(p, "run", env="nope"), "unknown env 'nope'"),
    ("evaluate other obs space", lambda p: _evaluate(p, "run", env="track"), "policy expects observations of shape (6,)"),
    ("evaluate unknown executor", lambda p: _evaluate(p, "run", execute="bogus"), "unknown executor 'bogus'"),
    ("evaluate run and expert", lambda p: _evaluate(p, "run", expert="scripted", env="fork"), "not both"),
    ("evaluate newer run", lambda p: _evaluate(p, "newer_run"), "format_version 99"),
    ("Dataset missing", lambda p: _dataset(p, "missing"), "no such directory"),
    ("Dataset not a dataset", lambda p: _dataset(p, "empty_dir"), "missing meta/info.json"),
    ("Dataset newer", lambda p: _dataset(p, "newer_dataset"), "format_version 99 is newer"),
    ("Dataset no such episode", lambda p: _dataset(p, "dataset", 5), "no episode 5 (it has 2)"),
    ("Dataset NaN", lambda p: _dataset(p, "nan_dataset", 0), "NaN or inf at step"),
    ("Dataset wrong shape", lambda p: _dataset(p, "wrong_shape_dataset", 0), "does not match its declared shape"),
    ("load_policy missing", lambda p: _load_policy(p, "missing"), "no such directory"),
    ("load_policy newer", lambda p: _load_policy(p, "newer_run"), "format_version 99"),
    ("load_policy pickle", lambda p: _load_policy(p, "pickle_run"), "never unpickles"),
    ("load_policy no weights", lambda p: _load_policy(p, "no_weights_run"), "missing model.safetensors"),
    ("collect unknown env", lambda p: _collect(p, "nope"), "unknown env 'nope'"),
    ("collect no episodes", lambda p: _collect(p, "fork", episodes=0), "--episodes must be >= 1"),
    ("collect unknown expert", lambda p: _collect(p, "fork", expert="wat"), "expert 'wat' is not available"),
    ("collect other env's dataset", lambda p: ilkit_collect_into(p), "exists with a different feature schema"),
]


def ilkit_train_into(p: Places) -> Any:
    import ilkit

    return ilkit.train(p.get("dataset"), p.get("dataset"), steps=1)


def ilkit_collect_into(p: Places) -> Any:
    import ilkit

    return ilkit.collect.collect("track", p.get("dataset"), 1)


@pytest.mark.parametrize("call, message", [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES])
def test_every_public_function_raises_ilkit_error_naming_the_input(call, message, places):
    places.fill([])  # a fresh ``new`` path
    with pytest.raises(IlkitError) as e:
        call(places)
    text = str(e.value)
    assert message in text and "\n" not in text, text
