"""Infos in Gymnasium's vector layout: one array over the envs per key, ``_key`` its mask.

:func:`stack_infos` lays out the infos of N envs at once, one pass per key, as folding
Gymnasium's ``VectorEnv._add_info`` over the envs in order does (the same keys in the same
order, arrays of the same dtype and shape, the same masks; ``tests/test_vector.py`` holds it
to that fold): Gymnasium's fold writes every value into its array one env at a time, a
Python loop per key per env in every step of a shard. :func:`concat_infos` joins
the layouts of consecutive shards.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["stack_infos", "concat_infos"]


def _dtype(value: Any) -> np.dtype | None:
    """The dtype of the array Gymnasium makes for a key whose first value is ``value``
    (None: an object array, one entry per env)."""
    kind = type(value)
    if kind in (int, float, bool) or issubclass(kind, np.number):
        return np.dtype(kind)
    if isinstance(value, np.ndarray):
        return value.dtype
    return None


def _stack(values: list, envs: list[int], n: int, objects: bool) -> np.ndarray:
    """The array over ``n`` envs holding ``values`` at ``envs`` (the rest zero, or None)."""
    first = values[0]
    dtype = None if objects else _dtype(first)
    if dtype is None:
        array = np.full(n, None, dtype=object)
    else:
        shape = (n, *first.shape) if isinstance(first, np.ndarray) else (n,)
        if dtype.kind != "O":
            try:
                if len(envs) == n:
                    return np.array(values, dtype=dtype)
                array = np.zeros(shape, dtype=dtype)
                array[envs] = values
                return array
            except ValueError:  # arrays of unequal shapes: one row at a time, below
                pass
        array = np.zeros(shape, dtype=dtype)
    for i, value in zip(envs, values, strict=True):  # as Gymnasium writes them
        array[i] = value
    return array


def stack_infos(infos: list[dict]) -> dict[str, Any]:
    """The vector info of envs ``0 … N-1`` whose infos are ``infos`` (a list of N dicts).

    A dict value is laid out recursively; ``"final_obs"`` and any value that is neither a
    number nor an array go into an object array, one entry per env.
    """
    n = len(infos)
    out: dict[str, Any] = {}
    first_keys = infos[0].keys()
    same = all(info.keys() == first_keys for info in infos)  # the common case: one key set
    every = list(range(n))
    all_true = np.ones(n, dtype=np.bool_)
    keys = first_keys if same else dict.fromkeys(k for info in infos for k in info)
    for key in keys:
        envs = every if same else [i for i, info in enumerate(infos) if key in info]
        values = [infos[i][key] for i in envs]
        if key != "final_obs" and isinstance(values[0], dict):
            out[key] = stack_infos([info.get(key, {}) for info in infos])
        else:
            out[key] = _stack(values, envs, n, key == "final_obs")
        if len(envs) == n:
            mask = all_true.copy()
        else:
            mask = np.zeros(n, dtype=np.bool_)
            mask[envs] = True
        out[f"_{key}"] = mask
    return out


def concat_infos(parts: list[dict], sizes: list[int]) -> dict[str, Any]:
    """Join the vector infos of consecutive shards of ``sizes`` envs (a key some shards lack
    is zero, or None in an object array, with its mask False there)."""
    out: dict[str, Any] = {}
    keys = [k for part in parts for k in part if not k.startswith("_")]
    for key in dict.fromkeys(keys):
        present = [part.get(key) for part in parts]
        masks = [part.get(f"_{key}") for part in parts]
        sample = next(v for v in present if v is not None)
        if isinstance(sample, dict):
            out[key] = concat_infos([v if v is not None else {} for v in present], sizes)
        else:
            filled = []
            for value, size in zip(present, sizes, strict=True):
                if value is None:
                    value = (
                        np.full(size, None, dtype=object)
                        if sample.dtype == object
                        else np.zeros((size, *sample.shape[1:]), dtype=sample.dtype)
                    )
                filled.append(value)
            out[key] = np.concatenate(filled)
        out[f"_{key}"] = np.concatenate(
            [
                m if m is not None else np.zeros(size, dtype=bool)
                for m, size in zip(masks, sizes, strict=True)
            ]
        )
    return out
