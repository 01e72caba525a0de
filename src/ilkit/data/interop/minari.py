"""Farama Minari datasets, to and from an ilkit dataset, through Minari's own API
(``minari.create_dataset_from_buffers`` to write, ``MinariDataset.iterate_episodes`` to read).

Where a dataset lives: an id ``namespace/name-vN`` is ``$MINARI_DATASETS_PATH/namespace/name-vN``
(default ``~/.minari/datasets``), as ``minari.load_dataset(id)`` finds it; anything starting with ``/``,
``./``, ``../`` or ``~`` is a directory path whose last part is the id (``/tmp/out/fork-v0``:
``MINARI_DATASETS_PATH=/tmp/out``, id ``fork-v0``). Nothing is downloaded.

How ilkit's features map (``layout``)::

    observation.state only        observation space Box(shape, dtype): observations are arrays
    with images or other obs      Dict {"state", "image", "image.<cam>", "<other>"} (ilkit's env convention)
    action                        Discrete(choices) for a discrete action (stored (N,)), else Box
    any other feature             infos[<feature>] (e.g. infos["action.expert"])
    source, interface, success, tags   episode metadata (``MinariStorage.get_episode_metadata``); seed: Minari's own

A Minari episode of n steps holds n + 1 observations (and infos): the last one follows the last action.
ilkit keeps one observation a step, so an export repeats the last step's observation (and infos) as
that final one (the dataset metadata says ``ilkit_final_observation: repeated``), and an import drops
the final one. Exports store images raw (``jpeg_encoding=False``), and ``meta/info.json`` as the
``ilkit_info`` metadata field, so an ilkit -> Minari -> ilkit round trip gives back every value.

A dataset Minari wrote itself: a Dict's Box keys other than images are concatenated (sorted) into
``observation.state`` when it has no ``state`` key; its episodes are ``logged``/``logged`` and keep
their Minari id and other metadata in tags (``minari_episode``, ``minari_metadata``).
"""

from __future__ import annotations

import inspect
import json
import os
import re
import shutil
import tempfile
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ilkit.data.dataset import Dataset
from ilkit.data.interop._base import (
    META_KEYS,
    Report,
    check_new_output,
    check_steps,
    concat_dtype,
    exact_cast,
    ilkit_dtype,
    meta_attrs,
    meta_from_attrs,
    plain,
    write_dataset,
)
from ilkit.data.schema import ACTION, IMAGE, OBS, DatasetInfo, Feature
from ilkit.errors import IlkitError

DEFAULT_FPS = 20.0
"""fps of an imported dataset (Minari records none)."""
_ID_RE = re.compile(r"^(?:[-_A-Za-z0-9][-_A-Za-z0-9/]*[-_A-Za-z0-9]/)?[-_A-Za-z0-9]+-v\d+$")
"""A Minari dataset id with its version (Minari's DATASET_ID_RE, ASCII only): no '.', so never '..'."""


@dataclass(frozen=True)
class Slot:
    """Where one observation feature lives: ``key`` of a Dict observation (``""``: the whole Box
    observation); a state concatenated from several Dict keys on import has several, ``widths`` wide."""

    keys: tuple[str, ...]
    widths: tuple[int, ...] | None = None


def layout(info: DatasetInfo) -> dict[str, Slot]:
    """Every observation feature's ``Slot``; the other features (but ``action``) go to infos."""
    mn = info.extra.get("minari", {})
    mn = mn if isinstance(mn, dict) else {}
    keys, parts = mn.get("keys", {}), mn.get("state_keys") or []
    obs = [n for n in info.features if n.startswith("observation.")]
    if obs == [OBS] and not parts:
        return {OBS: Slot(("",))}
    out: dict[str, Slot] = {}
    for name in obs:
        if name == OBS and parts and len(info.obs.shape) == 1 and sum(w for _, w in parts) == info.obs.shape[0]:
            out[name] = Slot(tuple(k for k, _ in parts), tuple(int(w) for _, w in parts))
        elif name in keys:
            out[name] = Slot((keys[name],))
        elif name == OBS:
            out[name] = Slot(("state",))
        elif name == IMAGE:
            out[name] = Slot(("image",))
        elif name.startswith("observation.images."):
            out[name] = Slot(("image." + name.removeprefix("observation.images."),))
        else:
            out[name] = Slot((name.removeprefix("observation."),))
    for name, slot in out.items():
        for key in slot.keys:  # Minari stores Dict keys as HDF5 group names: never a path
            if not isinstance(key, str) or not key or "/" in key:
                raise IlkitError(f"feature {name!r} maps to observation key {key!r}: use a plain name (no '/')")
    return out


# ---- where datasets live ------------------------------------------------------------------------------
def resolve(target: str) -> tuple[Path, str]:
    """(datasets root, dataset id) for an id or a path (module docstring); the dataset's directory is
    always inside the root."""
    if target.startswith(("/", "./", "../", "~")):
        path = Path(target).expanduser().resolve()
        root, dataset_id = path.parent, path.name
    else:
        root = Path(os.environ.get("MINARI_DATASETS_PATH") or Path("~/.minari/datasets").expanduser())
        dataset_id = target
    if not _ID_RE.match(dataset_id) or any(p in (".", "..") for p in dataset_id.split("/")):
        raise IlkitError(f"Minari dataset {target!r}: expected an id namespace/name-vN (letters, digits, '-', '_'), "
                         "or a path starting with / or ./ whose last part is name-vN")
    if not (root / dataset_id).resolve().is_relative_to(root.resolve()):
        raise IlkitError(f"Minari dataset {target!r} is outside {root}")
    return root, dataset_id


@contextmanager
def _datasets_root(root: Path) -> Iterator[None]:
    """MINARI_DATASETS_PATH set to ``root`` while Minari writes (its functions read it each call)."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if old is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


# ---- export -------------------------------------------------------------------------------------------
def spaces(info: DatasetInfo) -> tuple[Any, Any]:
    """(observation space, action space) for ``info``'s features (``layout``)."""
    import gymnasium as gym

    plan = layout(info)
    if OBS in plan and plan[OBS].keys == ("",):
        obs_space: Any = _box(info.obs)
    else:
        subs = {}
        for name, slot in plan.items():
            feat = info.features[name]
            if slot.widths is None:
                subs[slot.keys[0]] = _box(feat)
            else:
                subs.update({k: _box(Feature(feat.dtype, (w,))) for k, w in zip(slot.keys, slot.widths)})
        obs_space = gym.spaces.Dict(subs)
    act = info.action
    action_space = gym.spaces.Discrete(act.choices) if act.discrete else _box(act)
    return obs_space, action_space


def _box(feat: Feature) -> Any:
    import gymnasium as gym

    dtype = np.dtype(feat.dtype)
    if dtype.kind == "f":
        low, high = -np.inf, np.inf
    elif dtype == np.bool_:
        low, high = 0, 1
    else:
        low, high = np.iinfo(dtype).min, np.iinfo(dtype).max
    return gym.spaces.Box(low=low, high=high, shape=feat.shape, dtype=dtype)


def export_minari(dataset: str | Path, target: str, *, description: str | None = None) -> Report:
    """Writes ilkit dataset ``dataset`` as the Minari dataset ``target`` (an id or a path, ``resolve``),
    which ``minari.load_dataset(id)`` reads with MINARI_DATASETS_PATH at its root. Errors: an existing
    target, a malformed id. A failed write removes what it wrote."""
    import minari
    from minari.data_collector import EpisodeBuffer

    ds = Dataset(dataset)
    if not len(ds):
        raise IlkitError(f"dataset {ds.root}: no episodes to export")
    root, dataset_id = resolve(target)
    where = root / dataset_id
    if where.exists():
        raise IlkitError(f"Minari dataset {dataset_id} already exists at {where} (choose another id or version)")
    plan, obs_names = layout(ds.info), set(layout(ds.info))
    obs_space, action_space = spaces(ds.info)

    def buffer(ep: Any) -> Any:
        arrays = {OBS: ep.obs, **ep.extra}
        if plan.get(OBS) == Slot(("",)):
            observations: Any = _final(ep.obs)
        else:
            observations = {}
            for name, slot in plan.items():
                arr = _final(arrays[name])
                if slot.widths is None:
                    observations[slot.keys[0]] = arr
                else:
                    bounds = np.cumsum([0, *slot.widths])
                    observations.update({k: arr[:, a:b] for k, a, b in zip(slot.keys, bounds[:-1], bounds[1:])})
        infos = {name: _final(arr) for name, arr in ep.extra.items() if name not in obs_names}
        action = ep.action[:, 0] if ds.info.action.discrete else ep.action
        return EpisodeBuffer(seed=ep.meta.seed, observations=observations, actions=action, rewards=ep.reward,
                             terminations=ep.terminated, truncations=ep.truncated, infos=infos or None)

    kwargs: dict[str, Any] = {}
    if "jpeg_encoding" in inspect.signature(minari.create_dataset_from_buffers).parameters:
        kwargs["jpeg_encoding"] = False  # images byte for byte (Minari's default is lossy JPEG)
    where.parent.mkdir(parents=True, exist_ok=True)
    # Built under a hidden datasets root beside the target and renamed into place when complete, so a kill
    # never leaves a partial dataset that minari.load_dataset would open (only the hidden folder).
    stage = Path(tempfile.mkdtemp(prefix=f".{where.name}.", suffix=".tmp", dir=where.parent))
    try:
        with _datasets_root(stage), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # (Minari warns for every metadata field left out: author, code...)
            out = minari.create_dataset_from_buffers(
                dataset_id, [buffer(ep) for ep in ds.iter_episodes()], observation_space=obs_space,
                action_space=action_space, algorithm_name="ilkit",
                description=description or f"ilkit dataset {ds.root.name} (env {ds.info.env_id})", **kwargs)
            out.storage.update_episode_metadata([{k: v for k, v in meta_attrs(m).items() if k != "seed"}
                                                 for m in ds.episodes], range(len(ds)))
            out.storage.update_metadata({"ilkit_info": ds.info.to_json(), "ilkit_final_observation": "repeated"})
        os.rename(stage / dataset_id, where)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return Report(str(where), len(ds), ds.num_steps)


def _final(arr: np.ndarray) -> np.ndarray:
    """(n, ...) per-step values -> (n + 1, ...), the last one repeated as the value after the last step."""
    return np.concatenate([arr, arr[-1:]])


# ---- import -------------------------------------------------------------------------------------------
def import_minari(source: str | Path, out: str | Path, *, env: str | None = None) -> Report:
    """Reads the Minari dataset ``source`` (a directory holding ``data/metadata.json`` or ``metadata.json``,
    or an id under MINARI_DATASETS_PATH) into the new ilkit dataset ``out``. ``env`` names the ilkit env
    (default: the env spec's id, else the dataset id). Every episode is read and checked before anything
    is written; a one-line error names the dataset, the episode and the field."""
    out = Path(out)
    check_new_output(out)
    md, label = _open(str(source))
    notes: list[str] = []
    info = _info(md, label, env, notes)
    plan = layout(info)
    metas = list(md.storage.get_episode_metadata(md.episode_indices))
    if not metas:
        raise IlkitError(f"Minari dataset {label}: no episodes")
    final = md.storage.metadata.get("ilkit_final_observation")

    def episodes(notes: list[str]) -> Iterator[dict[str, Any]]:
        for ep, meta in zip(md.iterate_episodes(), metas):
            yield _episode(ep, meta, label, info, plan, notes)

    for _ in episodes(notes):  # validate every episode before writing anything
        pass
    if final != "repeated":
        notes.append("each episode's final observation (after its last action) has no place in ilkit: dropped")
    ds = write_dataset(out, info, episodes([]))
    return Report(str(out), len(ds), ds.num_steps, sorted(set(notes)))


def _open(source: str) -> tuple[Any, str]:
    """The MinariDataset at a path or id (local only), and how errors name it."""
    from minari import MinariDataset

    path = Path(source).expanduser()
    if path.is_dir():
        data = path / "data" if (path / "data" / "metadata.json").is_file() else path
        if not (data / "metadata.json").is_file():
            raise IlkitError(f"{source}: no metadata.json or data/metadata.json (not a Minari dataset)")
    else:
        root, dataset_id = resolve(source)
        data = root / dataset_id / "data"
        if not (data / "metadata.json").is_file():
            raise IlkitError(f"Minari dataset {dataset_id}: not found under {root} (ilkit never downloads: "
                             f"`minari download {dataset_id}`, or give its directory)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return MinariDataset(data), source
    except (ValueError, KeyError, AssertionError, OSError, json.JSONDecodeError) as e:
        raise IlkitError(f"{source}: not a readable Minari dataset ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None


def _info(md: Any, label: str, env: str | None, notes: list[str]) -> DatasetInfo:
    """The ilkit schema: the one an export stored (``ilkit_info``), or one built from the spaces."""
    import gymnasium as gym

    meta = md.storage.metadata
    where = f"Minari dataset {label}"
    if "ilkit_info" in meta:
        info = DatasetInfo.from_json(meta["ilkit_info"], where=f"{where}: metadata ilkit_info")
        if env is not None:
            info.env_id = env
        return info
    obs_space, act_space = md.observation_space, md.action_space
    features: dict[str, Feature] = {}
    keys: dict[str, str] = {}
    parts: list[list[Any]] = []
    if isinstance(obs_space, gym.spaces.Box):
        features[OBS] = _feature(obs_space, where, "observation")
    elif isinstance(obs_space, gym.spaces.Dict):
        low = []
        for key, sub in obs_space.spaces.items():
            if not isinstance(sub, gym.spaces.Box):
                raise IlkitError(f"{where}: observation[{key!r}] is a {type(sub).__name__} space; ilkit reads Box spaces only")
            image = sub.dtype == np.uint8 and len(sub.shape) == 3
            if key == "state":
                name = OBS
            elif key == "image" or (key.startswith("image.") and image):
                name = IMAGE if key == "image" else "observation.images." + key.removeprefix("image.")
            elif image:
                name = "observation.images." + key
            else:
                low.append(key)
                continue
            features[name] = _feature(sub, where, f"observation[{key!r}]")
            keys[name] = key
        if OBS in features:
            for key in sorted(low):
                features["observation." + key] = _feature(obs_space[key], where, f"observation[{key!r}]")
                keys["observation." + key] = key
        elif low:
            subs = [obs_space[k] for k in sorted(low)]
            parts = [[k, int(np.prod(s.shape)) if s.shape else 1] for k, s in zip(sorted(low), subs)]
            dtype = concat_dtype([ilkit_dtype(s.dtype, where, f"observation[{k!r}]") for k, s in zip(sorted(low), subs)])
            features[OBS] = Feature(dtype, (sum(w for _, w in parts),))
        else:
            raise IlkitError(f"{where}: the observation space has no low-dimensional key to make observation.state from")
    else:
        raise IlkitError(f"{where}: observation space {type(obs_space).__name__}: ilkit reads Box or Dict of Box")
    if isinstance(act_space, gym.spaces.Discrete):
        if int(act_space.start) != 0 or int(act_space.n) < 2:
            raise IlkitError(f"{where}: action space {act_space}: ilkit reads Discrete(n >= 2) starting at 0")
        features[ACTION] = Feature("int64", (1,), choices=int(act_space.n))
    elif isinstance(act_space, gym.spaces.Box):
        features[ACTION] = _feature(act_space, where, "action")
    else:
        raise IlkitError(f"{where}: action space {type(act_space).__name__}: ilkit reads Box or Discrete")
    if meta.get("jpeg_encoding") and any(f.dtype == "uint8" and len(f.shape) == 3 for f in features.values()):
        notes.append("images were JPEG-encoded (lossy) when this dataset was written: imported as Minari decodes them")
    spec = md.spec.env_spec
    env_id = env or (spec.id if spec is not None else None) or md.spec.dataset_id
    extra = {"minari": {"dataset_id": md.spec.dataset_id, "keys": keys, "state_keys": parts}}
    return DatasetInfo(env_id=env_id, fps=DEFAULT_FPS, features=features, extra=extra)


def _feature(space: Any, where: str, name: str) -> Feature:
    dtype = ilkit_dtype(space.dtype, where, name)
    shape = tuple(int(s) for s in space.shape) or (1,)
    image = dtype == "uint8" and len(shape) == 3
    return Feature(dtype, shape, codec="zstd" if image else None)


def _episode(ep: Any, meta: dict[str, Any], label: str, info: DatasetInfo, plan: dict[str, Slot],
             notes: list[str]) -> dict[str, Any]:
    """One Minari episode as ``Dataset.add_episode`` keyword arguments, every array checked against ``info``."""
    from ilkit.data.columns import check_array

    where = f"Minari dataset {label} episode {ep.id}"
    n = len(ep.rewards)
    if n < 1:
        raise IlkitError(f"{where}: an empty episode (no steps)")
    arrays: dict[str, np.ndarray] = {}
    for name, slot in plan.items():
        feat = info.features[name]
        parts = []
        for key in slot.keys:
            label_k = "observations" if key == "" else f"observations[{key!r}]"
            if key == "":
                value = ep.observations
            elif not isinstance(ep.observations, dict) or key not in ep.observations:
                raise IlkitError(f"{where}: {label_k} is missing")
            else:
                value = ep.observations[key]
            parts.append(check_steps(value, where, label_k, n + 1)[:n])
        arr = parts[0].reshape(n, *feat.shape) if len(parts) == 1 and parts[0].size == n * feat.size else (
            np.concatenate([p.reshape(n, -1) for p in parts], axis=1))
        arrays[name] = check_array(name, where, exact_cast(arr, feat.dtype, where, name), feat, n)
    act = check_steps(ep.actions, where, "actions", n)
    act = act.reshape(n, *info.action.shape) if act.size == n * info.action.size else act
    arrays[ACTION] = check_array(ACTION, where, exact_cast(act, info.action.dtype, where, "actions"), info.action, n)
    infos = ep.infos or {}
    for name, feat in info.features.items():
        if name in arrays:
            continue
        if name not in infos:
            raise IlkitError(f"{where}: infos[{name!r}] is missing")
        value = check_steps(infos[name], where, f"infos[{name!r}]", n + 1)[:n]
        arrays[name] = check_array(name, where, exact_cast(value.reshape(n, *feat.shape), feat.dtype, where, name), feat, n)
    skipped = sorted(set(infos) - set(info.features))
    if skipped:
        notes.append(f"infos {', '.join(skipped)} skipped (no ilkit column)")
    reward = check_steps(ep.rewards, where, "rewards", n).reshape(n)
    if not np.array_equal(reward.astype(np.float32), reward):
        notes.append("rewards rounded to float32 (ilkit's reward column)")
    flags = []
    for key in ("terminations", "truncations"):
        v = np.asarray(getattr(ep, key)).reshape(-1)
        if v.shape != (n,) or not np.isin(v, (0, 1)).all():
            raise IlkitError(f"{where}: {key} must be {n} values true or false")
        flags.append(v.astype(bool))
    fields = meta_from_attrs(meta, where)
    tags = fields.pop("tags")
    if "source" not in meta:
        tags["minari_episode"] = int(ep.id)
        others = {k: plain(v) for k, v in meta.items() if k not in META_KEYS and k not in ("id", "total_steps")}
        if others:
            tags["minari_metadata"] = json.loads(json.dumps(others, default=plain))
    return {"obs": arrays.pop(OBS), "action": arrays.pop(ACTION), "reward": reward.astype(np.float32),
            "terminated": flags[0], "truncated": flags[1], "tags": tags, "extra": arrays, **fields}

