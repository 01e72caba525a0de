"""robomimic's HDF5 dataset file, to and from an ilkit dataset (with h5py).

The file (robomimic's docs, "Dataset Structure")::

    data/                        attrs: env_args (JSON: env_name, type, env_kwargs), total (steps)
      demo_0/                    attrs: num_samples; ilkit's source, interface, success, seed, tags
        obs/<key>                (N, ...) one dataset per observation key
        next_obs/<key>           (N, ...) the observation after each step
        actions (N, A)  rewards (N,)  dones (N,)  [states (N, D)]
    mask/<filter key>            demo names (bytes), e.g. mask/train, mask/valid

How ilkit's features map (``layout``)::

    observation.state            obs/state (or the keys it was concatenated from on import)
    observation.image            obs/image;  observation.images.<cam> -> obs/<cam>_image (uint8 HWC)
    observation.<other>          obs/<other>
    env_state                    states (robosuite's flattened MuJoCo states)
    any other feature            data/demo_i/<feature> (e.g. action.expert)
    terminated, truncated        dones, truncated

An export also stores ``meta/info.json`` as the ``ilkit_info`` attribute of ``data``, so importing the
file gives back the dataset exactly. ``next_obs[t]`` is ``obs[t + 1]``, and the last step's own
observation again (ilkit keeps no observation after the last action); an import reads ``obs`` only.

A file robomimic wrote itself: its low-dimensional obs keys (sorted, or ``obs_keys``) are concatenated
into ``observation.state`` (float64 if their dtypes differ), its uint8 (N, H, W, C) keys become images,
``states`` becomes ``env_state``; episodes are ``logged``/``logged`` and their tags keep the demo name,
the filter keys that list it (``robomimic_masks``) and its other attributes (``robomimic_attrs``, e.g.
``model_file``), which an export writes back.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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
from ilkit.data.schema import ACTION, IMAGE, OBS, DatasetInfo, Feature, is_image
from ilkit.errors import IlkitError

ENV_STATE = "env_state"
"""The ilkit feature that holds robomimic's ``states`` (not an observation: policies never read it)."""
GYM_TYPE = 2
"""robomimic's ``EnvType.GYM_TYPE``: ``env_args["type"]`` of an ilkit env."""
DEFAULT_FPS = 20.0
"""fps of an imported file that records none (robosuite's default ``control_freq``)."""

_DEMO_RE = re.compile(r"^demo_(\d+)$")
_DEMO_FIELDS = {"obs", "next_obs", "actions", "rewards", "dones", "states", "truncated"}


@dataclass(frozen=True)
class Slot:
    """Where one feature lives in a demo group: ``group`` ``obs`` (also written to ``next_obs``) or
    ``demo`` (the group itself), under ``keys``; a state concatenated from several obs keys on import has
    several, each ``widths[i]`` values wide (``extra.robomimic.obs_keys``)."""

    group: str
    keys: tuple[str, ...]
    widths: tuple[int, ...] | None = None


def layout(info: DatasetInfo) -> dict[str, Slot]:
    """Every feature's ``Slot`` (the table in the module docstring)."""
    rm = info.extra.get("robomimic", {})
    rm = rm if isinstance(rm, dict) else {}
    keys = rm.get("keys", {})
    out: dict[str, Slot] = {}
    for name in info.features:
        if name == OBS:
            parts = rm.get("obs_keys") or []
            if parts and len(info.obs.shape) == 1 and sum(w for _, w in parts) == info.obs.shape[0]:
                out[name] = Slot("obs", tuple(k for k, _ in parts), tuple(int(w) for _, w in parts))
            else:
                out[name] = Slot("obs", ("state",))
        elif name in keys:
            out[name] = Slot("obs", (keys[name],))
        elif name == IMAGE:
            out[name] = Slot("obs", ("image",))
        elif is_image(name):
            out[name] = Slot("obs", (name.removeprefix("observation.images.") + "_image",))
        elif name.startswith("observation."):
            out[name] = Slot("obs", (name.removeprefix("observation."),))
        elif name == ENV_STATE:
            out[name] = Slot("demo", ("states",))
        elif name == ACTION:
            out[name] = Slot("demo", ("actions",))
        elif name in _DEMO_FIELDS:
            raise IlkitError(f"feature {name!r} has the name of a robomimic dataset; rename it before exporting")
        else:
            out[name] = Slot("demo", (name,))
    for name, slot in out.items():
        for key in slot.keys:  # names inside one demo group: never a path to elsewhere in the file
            if not isinstance(key, str) or not key or "/" in key or key in (".", ".."):
                raise IlkitError(f"feature {name!r} maps to robomimic key {key!r}: use a plain name (no '/')")
    return out


# ---- export -------------------------------------------------------------------------------------------
def export_robomimic(dataset: str | Path, out: str | Path, *, masks: dict[str, list[int]] | None = None,
                     compress: bool = False) -> Report:
    """Writes ilkit dataset ``dataset`` as the robomimic file ``out`` (written to a temporary file, then
    renamed). ``masks`` (filter key -> episode indices) adds ``mask/<key>`` lists to those the episodes'
    ``robomimic_masks`` tags name; ``compress`` gzips obs and next_obs (lossless, as robomimic's
    ``dataset_states_to_obs.py --compress``). Errors: an existing ``out``, a bad filter key or index."""
    import h5py

    ds, out = Dataset(dataset), Path(out)
    if not len(ds):
        raise IlkitError(f"dataset {ds.root}: no episodes to export")
    if out.exists():
        raise IlkitError(f"{out} already exists (choose another --out or remove it)")
    members = _mask_members(ds, masks or {})
    plan = layout(ds.info)
    rm = ds.info.extra.get("robomimic", {})
    env_args = rm.get("env_args") if isinstance(rm, dict) and "env_args" in rm else {
        "env_name": ds.info.env_id, "type": GYM_TYPE, "env_kwargs": ds.info.extra.get("env_kwargs", {})}
    tmp = out.with_name(f".{out.name}.tmp")
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            data.attrs["env_args"] = json.dumps(env_args)
            data.attrs["total"] = ds.num_steps
            data.attrs["ilkit_info"] = json.dumps(ds.info.to_json())
            for ep in ds.iter_episodes():
                _write_demo(data.create_group(f"demo_{ep.meta.index}"), ep, plan, compress)
            for key, demos in sorted(members.items()):
                f[f"mask/{key}"] = np.array(demos, dtype="S")
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return Report(str(out), len(ds), ds.num_steps)


def _write_demo(g: Any, ep: Any, plan: dict[str, Slot], compress: bool) -> None:
    n = len(ep)
    g.attrs["num_samples"] = n
    for k, v in meta_attrs(ep.meta).items():
        g.attrs[k] = v
    restored = ep.meta.tags.get("robomimic_attrs", {})
    if not isinstance(restored, dict):
        raise IlkitError(f"episode {ep.meta.index}: tags.robomimic_attrs is not an object")
    for k, v in restored.items():
        if k not in g.attrs:
            try:
                g.attrs[k] = v
            except (TypeError, ValueError):
                raise IlkitError(f"episode {ep.meta.index}: tags.robomimic_attrs.{k} = {v!r} is not an HDF5 attribute "
                                 "(a string, number or list of numbers)") from None
    arrays = {OBS: ep.obs, ACTION: ep.action, **ep.extra}
    for name, slot in plan.items():
        arr = arrays[name]
        if slot.widths is None:
            parts = [arr]
        else:
            bounds = np.cumsum([0, *slot.widths])
            parts = [arr[:, a:b] for a, b in zip(bounds[:-1], bounds[1:])]
        for key, part in zip(slot.keys, parts):
            if slot.group == "obs":
                gzip = "gzip" if compress else None
                g.create_dataset(f"obs/{key}", data=part, compression=gzip)
                g.create_dataset(f"next_obs/{key}", data=np.concatenate([part[1:], part[-1:]]), compression=gzip)
            else:
                g[key] = part
    g["rewards"] = ep.reward
    g["dones"] = ep.terminated.astype(np.uint8)
    g["truncated"] = ep.truncated.astype(np.uint8)


def _mask_members(ds: Dataset, masks: dict[str, list[int]]) -> dict[str, list[str]]:
    """Filter key -> demo names, from the episodes' ``robomimic_masks`` tags and ``masks``."""
    out: dict[str, list[str]] = {}
    for m in ds.episodes:
        listed = m.tags.get("robomimic_masks", [])
        if not isinstance(listed, list):
            raise IlkitError(f"dataset {ds.root} episode {m.index}: tags.robomimic_masks is not a list of filter keys")
        for key in listed:
            out.setdefault(_mask_name(key), []).append(f"demo_{m.index}")
    for key, indices in masks.items():
        names = out.setdefault(_mask_name(key), [])
        for i in indices:
            if not 0 <= i < len(ds):
                raise IlkitError(f"--mask {key}: no episode {i} (the dataset has {len(ds)})")
            if f"demo_{i}" not in names:
                names.append(f"demo_{i}")
    return {k: sorted(v, key=lambda d: int(d[5:])) for k, v in out.items()}


def _mask_name(key: Any) -> str:
    if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", key) or key in (".", ".."):
        raise IlkitError(f"filter key {key!r}: use letters, digits, '_', '-' or '.' (it names mask/<key> in the file)")
    return key


# ---- import -------------------------------------------------------------------------------------------
def import_robomimic(file: str | Path, out: str | Path, *, env: str | None = None, filter_key: str | None = None,
                     obs_keys: list[str] | None = None) -> Report:
    """Reads the robomimic file ``file`` into the new ilkit dataset ``out``: every demo (in demo-number
    order), or those ``mask/<filter_key>`` lists. ``env`` names the ilkit env (default: ``env_args``'s
    ``env_name``); ``obs_keys`` picks and orders the low-dimensional keys of a file robomimic wrote.
    Every demo is read and checked before anything is written; a one-line error names the file, the demo
    and the key."""
    import h5py

    file, out = Path(file), Path(out)
    check_new_output(out)
    if not file.is_file():
        raise IlkitError(f"{file}: no such file")
    try:
        f = h5py.File(file, "r")
    except OSError as e:
        raise IlkitError(f"{file}: not an HDF5 file ({e})") from None
    with f:
        if not isinstance(f.get("data"), h5py.Group):
            raise IlkitError(f"{file}: no 'data' group (not a robomimic dataset file)")
        data = f["data"]
        demos = _demo_names(data, file)
        masks = _masks(f, set(demos), file)
        if filter_key is not None and filter_key not in masks:
            raise IlkitError(f"{file}: no filter key mask/{filter_key} (it has {', '.join(sorted(masks)) or 'none'})")
        chosen = demos if filter_key is None else sorted(masks[filter_key], key=lambda d: int(d[5:]))
        if not chosen:
            raise IlkitError(f"{file}: {'mask/' + filter_key if filter_key else 'data'} lists no demos")
        info, notes = _info(file, data, data[chosen[0]], env, obs_keys)
        plan = layout(info)
        member_of = {d: sorted(k for k, names in masks.items() if d in names) for d in demos}
        for name in chosen:  # validate every demo before writing anything
            _read_demo(data[name], name, file, info, plan, member_of[name], notes)
        ds = write_dataset(out, info, (_read_demo(data[name], name, file, info, plan, member_of[name], [])
                                        for name in chosen))
        total = data.attrs.get("total")
        if total is not None and int(total) != sum(int(data[d].attrs["num_samples"]) for d in demos):
            notes.append(f"data attribute total {int(total)} is not the sum of the demos' num_samples")
    return Report(str(out), len(ds), ds.num_steps, sorted(set(notes)))


def _demo_names(data: Any, file: Path) -> list[str]:
    names = list(data.keys())
    if not names:
        raise IlkitError(f"{file}: data holds no demos")
    for name in names:
        if not _DEMO_RE.match(name):
            raise IlkitError(f"{file}: data/{name} is not named demo_<N> (robomimic orders demos by that number)")
    return sorted(names, key=lambda d: int(d[5:]))


def _masks(f: Any, demos: set[str], file: Path) -> dict[str, list[str]]:
    """Filter key -> demo names; each name must be one of ``demos`` (a mask never points outside data/)."""
    out: dict[str, list[str]] = {}
    for key, value in (f["mask"].items() if "mask" in f else []):
        try:
            names = [plain(v) for v in np.asarray(value[()]).reshape(-1)]
        except (TypeError, AttributeError):
            raise IlkitError(f"{file}: mask/{key} is not a list of demo names") from None
        for name in names:
            if name not in demos:
                raise IlkitError(f"{file}: mask/{key} lists {name!r}, which is not a demo in data/")
        out[key] = names
    return out


def _info(file: Path, data: Any, first: Any, env: str | None, obs_keys: list[str] | None) -> tuple[DatasetInfo, list[str]]:
    """The dataset's schema: the one an ilkit export stored, or one built from the first demo."""
    if "ilkit_info" in data.attrs:
        where = f"{file}: data attribute ilkit_info"
        try:
            raw = json.loads(plain(data.attrs["ilkit_info"]))
        except (json.JSONDecodeError, TypeError) as e:
            raise IlkitError(f"{where} is not JSON ({e})") from None
        info = DatasetInfo.from_json(raw, where=where)
        if env is not None:
            info.env_id = env
        return info, []
    env_args = _env_args(data, file)
    env_id = env or env_args.get("env_name")
    if not isinstance(env_id, str) or not env_id:
        raise IlkitError(f"{file}: data attribute env_args names no env_name; give --env")
    where = f"{file} data/{first.name.rsplit('/', 1)[-1]}"
    if "obs" not in first:
        raise IlkitError(f"{where}: no obs group (robomimic's dataset_states_to_obs.py extracts observations)")
    low, images = [], []
    for key, d in first["obs"].items():
        dtype = ilkit_dtype(d.dtype, where, f"obs/{key}")
        if dtype == "uint8" and d.ndim == 4:
            images.append(key)
        elif d.ndim in (1, 2):
            low.append(key)
        else:
            raise IlkitError(f"{where}: obs/{key} has shape {d.shape}: expected (N, D), or uint8 (N, H, W, C) for an image")
    if obs_keys:
        for key in obs_keys:
            if key not in low:
                raise IlkitError(f"{where}: --obs-keys {key!r} is not a low-dimensional obs key (they are {', '.join(sorted(low))})")
        low = list(obs_keys)
    else:
        low.sort()
    if not low:
        raise IlkitError(f"{where}: no low-dimensional obs key to make observation.state from")
    widths = [1 if first["obs"][k].ndim == 1 else int(first["obs"][k].shape[1]) for k in low]
    features = {OBS: Feature(concat_dtype([ilkit_dtype(first["obs"][k].dtype, where, k) for k in low]), (sum(widths),))}
    if "actions" not in first:
        raise IlkitError(f"{where}: no actions")
    act = first["actions"]
    if act.ndim not in (1, 2):
        raise IlkitError(f"{where}: actions has shape {act.shape}, expected (N, A)")
    features[ACTION] = Feature(ilkit_dtype(act.dtype, where, "actions"), (1,) if act.ndim == 1 else (int(act.shape[1]),))
    keys: dict[str, str] = {}
    for key in sorted(images):
        name = IMAGE if len(images) == 1 else "observation.images." + key.removesuffix("_image")
        features[name] = Feature("uint8", tuple(first["obs"][key].shape[1:]), codec="zstd")
        keys[name] = key
    notes = []
    if "states" in first:
        st = first["states"]
        if st.ndim == 2 and st.shape[1] > 0:
            features[ENV_STATE] = Feature(ilkit_dtype(st.dtype, where, "states"), (int(st.shape[1]),))
        else:
            notes.append(f"states of shape {st.shape} skipped (no values a step)")
    skipped = sorted(set(first.keys()) - _DEMO_FIELDS)
    if skipped:
        notes.append(f"demo datasets {', '.join(skipped)} skipped (no ilkit column)")
    if "next_obs" in first:
        notes.append("next_obs not imported: ilkit keeps each step's observation (the last next_obs of each demo has no place)")
    kwargs = env_args.get("env_kwargs") if isinstance(env_args.get("env_kwargs"), dict) else {}
    freq = kwargs.get("control_freq")
    fps = float(freq) if isinstance(freq, (int, float)) and not isinstance(freq, bool) and freq > 0 else DEFAULT_FPS
    extra = {"robomimic": {"env_args": env_args, "obs_keys": [[k, w] for k, w in zip(low, widths)], "keys": keys}}
    return DatasetInfo(env_id=env_id, fps=fps, features=features, extra=extra), notes


def _env_args(data: Any, file: Path) -> dict[str, Any]:
    if "env_args" not in data.attrs:
        return {}
    try:
        env_args = json.loads(plain(data.attrs["env_args"]))
    except (json.JSONDecodeError, TypeError) as e:
        raise IlkitError(f"{file}: data attribute env_args is not JSON ({e})") from None
    if not isinstance(env_args, dict):
        raise IlkitError(f"{file}: data attribute env_args is not a JSON object")
    return env_args


def _read_demo(g: Any, name: str, file: Path, info: DatasetInfo, plan: dict[str, Slot], member_of: list[str],
               notes: list[str]) -> dict[str, Any]:
    """One demo as ``Dataset.add_episode`` keyword arguments, every array checked against ``info``."""
    from ilkit.data.columns import check_array

    where = f"{file} data/{name}"
    n = g.attrs.get("num_samples")
    if n is None or not isinstance(plain(n), int) or isinstance(plain(n), bool):
        raise IlkitError(f"{where}: attribute num_samples is {'missing' if n is None else repr(plain(n))}, expected the step count")
    n = int(n)
    if n < 1:
        raise IlkitError(f"{where}: num_samples is {n}: an empty demo")
    arrays: dict[str, np.ndarray] = {}
    for feature, slot in plan.items():
        parts = []
        for key in slot.keys:
            path = f"obs/{key}" if slot.group == "obs" else key
            if path not in g:
                raise IlkitError(f"{where}: {path} is missing")
            parts.append(check_steps(g[path][()], where, path, n))
        feat = info.features[feature]
        arr = parts[0].reshape(n, *feat.shape) if len(parts) == 1 and parts[0].size == n * feat.size else (
            np.concatenate([p.reshape(n, -1) for p in parts], axis=1))
        if arr.shape[1:] != feat.shape:
            raise IlkitError(f"{where}: {'+'.join(slot.keys)} gives {arr.shape[1:]} values a step, expected {feat.shape} for {feature}")
        arr = exact_cast(arr, feat.dtype, where, "+".join(slot.keys))
        arrays[feature] = check_array(feature, where, arr, feat, n)
    flags = {}
    for key in ("dones", "truncated"):
        v = check_steps(g[key][()], where, key, n) if key in g else np.zeros(n, np.uint8)
        v = v.reshape(n) if v.size == n else v
        if v.shape != (n,) or not np.isin(v, (0, 1)).all():
            raise IlkitError(f"{where}: {key} must be {n} values of 0 or 1")
        flags[key] = v.astype(bool)
    if "rewards" in g:
        r = check_steps(g["rewards"][()], where, "rewards", n)
        if r.size != n:
            raise IlkitError(f"{where}: rewards has shape {r.shape}, expected ({n},)")
        reward = r.reshape(n).astype(np.float32)
        if not np.array_equal(reward, r.reshape(n)):
            notes.append("rewards rounded to float32 (ilkit's reward column)")
    else:
        reward = np.zeros(n, np.float32)
        notes.append("demos without rewards get reward 0")
    meta = meta_from_attrs(g.attrs, where)
    tags = meta.pop("tags")
    if "source" not in g.attrs:
        tags["robomimic_demo"] = name
    others = {k: plain(v) for k, v in g.attrs.items() if k not in META_KEYS and k != "num_samples"}
    if others:
        tags["robomimic_attrs"] = others
    if member_of:
        tags["robomimic_masks"] = member_of
    else:
        tags.pop("robomimic_masks", None)
    return {"obs": arrays.pop(OBS), "action": arrays.pop(ACTION), "reward": reward, "terminated": flags["dones"],
            "truncated": flags["truncated"], "tags": tags, "extra": arrays, **meta}

