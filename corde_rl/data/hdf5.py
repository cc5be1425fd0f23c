"""robomimic-style HDF5 demonstrations in and out of corde_rl's step datasets.

Layout: group ``data`` with attributes ``total`` (steps) and ``env_args`` (JSON text); one group
``data/demo_<i>`` per episode with attribute ``num_samples``, datasets ``actions`` [T, A] and
``obs/<key>`` [T, ...]. ``read_hdf5`` flattens and concatenates the chosen obs keys (in the given
order) into ``observation``; per-episode integer attributes named in ``labels`` become ``meta``
labels. ``write_hdf5`` writes ``observation`` as ``obs/<obs_key>`` and the ``meta`` labels as
attributes, so a write-read round trip is exact.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from corde_rl.data.dataset import episode_bounds, validate_dataset

DEMO = re.compile(r"^demo_(\d+)$")


def _h5py():
    try:
        import h5py
    except ImportError as err:  # pragma: no cover - h5py is a dependency
        raise ImportError("reading or writing HDF5 demonstrations needs h5py (pip install h5py)") from err
    return h5py


def write_hdf5(dataset: TensorDict, path: str | Path, *, obs_key: str = "observation", env_args: dict | None = None) -> Path:
    """Writes a step dataset (``corde_rl.data.dataset`` layout) as robomimic-style HDF5; returns the path."""
    validate_dataset(dataset)
    h5py, path = _h5py(), Path(path)
    starts, ends = episode_bounds(dataset["episode"].numpy())
    obs, actions = dataset["observation"].numpy(), dataset["action"].numpy()
    meta = dataset.get("meta") if "meta" in dataset.keys() else None
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["total"] = int(len(obs))
        data.attrs["env_args"] = json.dumps(env_args or {})
        for i, (s, e) in enumerate(zip(starts, ends)):
            demo = data.create_group(f"demo_{i}")
            demo.attrs["num_samples"] = int(e - s)
            demo.create_dataset("actions", data=actions[s:e])
            demo.create_dataset(f"obs/{obs_key}", data=obs[s:e])
            if meta is not None:
                for key in meta.keys():
                    values = meta[key][s:e].numpy()
                    if (values == values[0]).all():
                        demo.attrs[key] = int(values[0])  # a per-episode label
                    else:
                        demo.create_dataset(f"labels/{key}", data=values)  # a per-step label (a phase)
    return path


def read_hdf5(path: str | Path, *, obs_keys: list[str] | None = None) -> TensorDict:
    """A robomimic-style HDF5 file -> a step dataset. ``obs_keys``: the ``obs/*`` datasets to
    concatenate (flattened per step) into ``observation``, in order; None: every key, sorted."""
    h5py, path = _h5py(), Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no HDF5 file at {path}")
    try:
        handle = h5py.File(path, "r")
    except OSError as err:
        raise ValueError(f"{path} is not a readable HDF5 file ({err})") from None
    with handle as f:
        if "data" not in f:
            raise ValueError(f"{path}: no 'data' group (robomimic layout: data/demo_<i>/obs/*, actions)")
        names = sorted((n for n in f["data"] if DEMO.match(n)), key=lambda n: int(DEMO.match(n).group(1)))
        if not names:
            raise ValueError(f"{path}: 'data' holds no demo_<i> groups")
        first = f["data"][names[0]]
        keys = list(obs_keys) if obs_keys is not None else sorted(first["obs"].keys())
        episodes, meta_keys = [], None
        for name in names:
            demo = f["data"][name]
            missing = [k for k in keys if k not in demo["obs"]]
            if missing or "actions" not in demo:
                raise ValueError(f"{path}: data/{name} lacks {missing or ['actions']}; it has obs keys "
                                 f"{sorted(demo['obs'].keys())}")
            try:
                obs, actions, labels = _read_demo(demo, keys)
            except (ValueError, TypeError, KeyError, OSError) as err:
                raise ValueError(f"{path}: data/{name} is malformed: {err}") from None
            meta_keys = set(labels) if meta_keys is None else meta_keys & set(labels)
            episodes.append((obs, actions, labels))
    lengths = torch.as_tensor([len(a) for _, a, _ in episodes])
    td = TensorDict({
        "observation": torch.as_tensor(np.concatenate([o for o, _, _ in episodes]), dtype=torch.float32),
        "action": torch.as_tensor(np.concatenate([a for _, a, _ in episodes]), dtype=torch.float32),
        "episode": torch.repeat_interleave(torch.arange(len(episodes)), lengths),
        "step": torch.cat([torch.arange(int(n)) for n in lengths]),
    }, batch_size=[int(lengths.sum())])
    if meta_keys:
        td.set("meta", TensorDict({k: torch.as_tensor(np.concatenate([lab[k] for _, _, lab in episodes]),
                                                      dtype=torch.int64) for k in sorted(meta_keys)},
                                  batch_size=td.batch_size))
    try:
        validate_dataset(td)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
    return td


def _read_demo(demo, keys: list[str]) -> tuple[np.ndarray, np.ndarray, dict]:
    """One demo group -> (observation [T, O], actions [T, A], labels), with what is wrong said plainly."""
    actions = np.asarray(demo["actions"])
    if actions.ndim != 2 or len(actions) == 0:
        raise ValueError(f"'actions' has shape {list(actions.shape)}, expected [T, A] with T >= 1")
    n = len(actions)
    parts = []
    for k in keys:
        x = np.asarray(demo["obs"][k])
        if len(x) != n:
            raise ValueError(f"obs/{k} has {len(x)} steps, 'actions' {n}")
        parts.append(x.reshape(n, -1))
    labels = {k: np.full(n, int(v)) for k, v in demo.attrs.items() if k != "num_samples"}
    if "labels" in demo:
        labels |= {k: np.asarray(demo["labels"][k]) for k in demo["labels"]}
    return np.concatenate(parts, 1), actions, labels
