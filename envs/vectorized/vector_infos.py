"""Infos in Gymnasium's vector layout: one array over the envs per key, ``_key`` its mask.

:func:`stack_infos` lays out the infos of N envs at once, one pass per key, as folding
Gymnasium's ``VectorEnv._add_info`` over the envs in order does (the same keys in the same
order, arrays of the same dtype and shape, the same masks; ``tests/test_vector.py`` holds it
to that fold): Gymnasium's fold writes every value into its array one env at a time, a
Python loop per key per env in every step of a shard. Where every env's info has the same
keys and kinds of value (the common step), a layout made once for that structure
(:class:`_Layout`) fills all scalar entries of one dtype with one array call and every mask
from one block, faster than a pass per key (the keys' arrays are then views
of a few shared blocks).

A vector env's shards lay out in two halves: each shard packs its envs' leaves into a few
arrays in the process that stepped them (:func:`pack_infos`), and the calling process
lays out all the shards' packs in one pass (:func:`unpack_infos`), so that a worker sends a
dozen arrays and not one per key and mask. :func:`concat_infos` joins the layouts of
consecutive shards where their structures differ.
"""

from __future__ import annotations

from operator import itemgetter
from typing import Any

import numpy as np

__all__ = ["stack_infos", "pack_infos", "unpack_infos", "concat_infos"]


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


def _structure(info: dict) -> tuple:
    """What a layout depends on: the keys in order and each value's type, nested for a dict
    (the keys and types in two C-level calls; the loop only over the dict values). An
    array's dtype and shape are not in it: the layout casts to the first env's dtype as
    Gymnasium's fold does, and arrays of unequal shapes make it fall back (:func:`stack_infos`).
    """
    types = tuple(map(type, info.values()))
    if dict not in types:
        return tuple(info), types
    nested = tuple(_structure(v) for k, v in info.items() if type(v) is dict and k != "final_obs")
    return tuple(info), types, nested


class _Layout:
    """How to lay out infos of one structure (:func:`_structure`): the leaves in order, the
    scalar ones grouped by dtype, the arrays and the objects apart, and the program that puts
    the leaves and masks into nested dicts in Gymnasium's key order."""

    def __init__(self, info: dict):
        self.paths: list[tuple] = []
        self.kinds: list = []  # a dtype for numbers and arrays, None for objects
        self.groups: dict = {}  # scalar dtype -> leaf indices
        self.ops: list[tuple] = []  # (parent node, key, "_key", leaf index or -1, node or -1)
        self.n_nodes = 1
        self._walk(info, 0)
        self.apart = [
            j for j in range(len(self.paths)) if not any(j in idx for idx in self.groups.values())
        ]
        # a row: the leaves of one info in a few C-level calls, the top level's values (and
        # nested dicts) at once, then each nested dict's, put by one more into the row's
        # order: each dtype group's scalars side by side (a slice of the row), then the rest
        top = [path[0] for path in self.paths if len(path) == 1]
        nested = list(dict.fromkeys(path[:-1] for path in self.paths if len(path) > 1))
        self._deep = any(len(n) > 1 for n in nested)  # dicts in dicts: a lookup per leaf
        self._top = _getter_of([*top, *(n[0] for n in nested)])
        self._n_top = len(top)
        self._nested = [_getter_of([p[-1] for p in self.paths if p[:-1] == n]) for n in nested]
        flat = [p for p in self.paths if len(p) == 1]
        flat += [p for n in nested for p in self.paths if p[:-1] == n]
        if self._deep:
            flat = list(self.paths)
        seq = [j for idx in self.groups.values() for j in idx] + self.apart
        where = {p: i for i, p in enumerate(flat)}
        self._reorder = _getter_of([where[self.paths[j]] for j in seq])
        self.slot = {j: i for i, j in enumerate(seq)}  # leaf index -> place in a row
        self.spans, start = [], 0
        for dtype, idx in self.groups.items():
            self.spans.append((dtype, idx, start, start + len(idx)))
            start += len(idx)
        self.getters = [self._getter(path) for path in self.paths] if self._deep else []
        # the step's pool of values: the leaves in a row's order, the masks (one per op),
        # then the built nested dicts, innermost first; each dict is one zip of its keys
        # with one gather from the pool, its keys in Gymnasium's order (key, then _key)
        self.nodes = self._programs(len(seq))

    def _programs(self, n_leaves: int) -> list[tuple]:
        """Per dict, innermost first: (its keys, the gather of its values from the pool)."""
        n_ops = len(self.ops)
        inner_first = range(self.n_nodes - 1, 0, -1)
        at_node = {node: n_leaves + n_ops + k for k, node in enumerate(inner_first)}
        programs = []
        for node in range(self.n_nodes - 1, -1, -1):
            keys, places = [], []
            for m, (parent, key, mask_key, leaf, child) in enumerate(self.ops):
                if parent == node:
                    keys += [key, mask_key]
                    places += [self.slot[leaf] if leaf >= 0 else at_node[child], n_leaves + m]
            programs.append((tuple(keys), _getter_of(places)))
        return programs

    def _row(self, info: dict) -> tuple:
        """The leaves of ``info`` in a row's order (groups, then the rest)."""
        if self._deep:
            return self._reorder([get(info) for get in self.getters])
        got = self._top(info)
        flat = list(got[: self._n_top])
        for get, node in zip(self._nested, got[self._n_top :], strict=True):
            flat.extend(get(node))
        return self._reorder(flat)

    def _walk(self, info: dict, node: int, prefix: tuple = ()) -> None:
        for key, value in info.items():
            path = (*prefix, key)
            if type(value) is dict and key != "final_obs":
                child = self.n_nodes
                self.n_nodes += 1
                self.ops.append((node, key, f"_{key}", -1, child))
                self._walk(value, child, path)
                continue
            dtype = None if key == "final_obs" else _dtype(value)
            if dtype is not None and not isinstance(value, np.ndarray) and dtype.kind != "O":
                self.groups.setdefault(dtype, []).append(len(self.paths))
            self.ops.append((node, key, f"_{key}", len(self.paths), -1))
            self.paths.append(path)
            self.kinds.append(dtype)

    @staticmethod
    def _getter(path: tuple):
        if len(path) == 1:
            (a,) = path
            return lambda d: d[a]
        if len(path) == 2:
            a, b = path
            return lambda d: d[a][b]
        return lambda d: _get(d, path)

    def pack(self, infos: list[dict]) -> tuple:
        """``(n, blocks, apart)``: the infos' leaves in a few arrays, per scalar dtype a block
        ``(n, k)``, then each other leaf, an array over the ``n`` envs (a list of objects where
        they are not numbers). ValueError: arrays of unequal shapes under one key."""
        rows = [self._row(info) for info in infos]
        blocks = [
            np.array([row[start:stop] for row in rows], dtype=dtype)
            for dtype, _, start, stop in self.spans
        ]
        apart = []
        for j in self.apart:
            dtype, at = self.kinds[j], self.slot[j]
            values = [row[at] for row in rows]
            apart.append(values if dtype is None else np.array(values, dtype=dtype))
        return len(infos), blocks, apart

    def unpack(self, packs: list[tuple]) -> dict[str, Any]:
        """The vector info of the envs of ``packs`` (:meth:`pack`'s, of consecutive envs)."""
        if len(packs) == 1:
            n, blocks, apart = packs[0]
        else:
            n = sum(p[0] for p in packs)
            blocks = [np.concatenate(b) for b in zip(*(p[1] for p in packs), strict=True)]
            apart = [
                np.concatenate(a) if isinstance(a[0], np.ndarray) else sum(a, [])
                for a in zip(*(p[2] for p in packs), strict=True)
            ]
        pool: list = []
        for block in blocks:  # its columns are the leaves
            pool.extend(block.T.copy())
        for j, values in zip(self.apart, apart, strict=True):
            if self.kinds[j] is None:  # one object per env, as Gymnasium writes them
                array = np.empty(n, dtype=object)
                for i, value in enumerate(values):
                    array[i] = value
                values = array
            pool.append(values)
        pool.extend(np.ones((len(self.ops), n), dtype=np.bool_))
        for keys, gather in self.nodes:
            pool.append(dict(zip(keys, gather(pool), strict=True)))
        return pool[-1]


def _getter_of(keys: list):
    """``d -> tuple(d[k] for k in keys)`` as one C-level call (``itemgetter``, which returns
    the value itself, not a 1-tuple, for one key)."""
    if len(keys) < 2:
        return (lambda d: ()) if not keys else (lambda d, key=keys[0]: (d[key],))
    return itemgetter(*keys)


def _get(d: dict, path: tuple):
    for key in path:
        d = d[key]
    return d


_LAYOUTS: dict[tuple, _Layout] = {}


def _layout_of(infos: list[dict]) -> tuple | None:
    """The structure the infos share, its layout and whether this made it (on first sight in
    this process), or None."""
    structure = _structure(infos[0])
    if not all(_structure(info) == structure for info in infos[1:]):
        return None
    layout = _LAYOUTS.get(structure)
    if layout is not None:
        return structure, layout, False
    layout = _LAYOUTS[structure] = _Layout(infos[0])
    return structure, layout, True


def stack_infos(infos: list[dict]) -> dict[str, Any]:
    """The vector info of envs ``0 … N-1`` whose infos are ``infos`` (a list of N dicts).

    A dict value is laid out recursively; ``"final_obs"`` and any value that is neither a
    number nor an array go into an object array, one entry per env.
    """
    return unpack_infos([pack_infos(infos)])


def pack_infos(infos: list[dict]) -> tuple:
    """The infos of a shard's envs for :func:`unpack_infos`, in the process that stepped them:
    where they share one structure, its leaves in a few arrays (:meth:`_Layout.pack`; what a
    worker sends is then a dozen arrays, not one per key and mask), and one of the infos
    the first time this process meets the structure (another process may not have met it:
    it makes the layout from that info); else laid out."""
    found = _layout_of(infos)
    if found is not None:
        structure, layout, new = found
        try:
            return ("packed", structure, layout.pack(infos), infos[0] if new else None)
        except ValueError:  # arrays of unequal shapes under one key: one pass per key
            pass
    return ("laid out", _stack_per_key(infos), len(infos))


def unpack_infos(parts: list[tuple]) -> dict[str, Any]:
    """The vector info of consecutive shards from their :func:`pack_infos`: one layout pass
    over all their envs where every shard packed the same structure (the first shard's
    process made its layout), else each shard's laid out and joined (:func:`concat_infos`)."""
    for kind, structure, *rest in parts:
        if kind == "packed" and rest[1] is not None and structure not in _LAYOUTS:
            _LAYOUTS[structure] = _Layout(rest[1])
    first = parts[0][1] if parts[0][0] == "packed" else None
    if first is not None and all(p[0] == "packed" and p[1] == first for p in parts):
        return _LAYOUTS[first].unpack([p[2] for p in parts])
    laid = [
        (p[1], p[2]) if p[0] == "laid out" else (_LAYOUTS[p[1]].unpack([p[2]]), p[2][0])
        for p in parts
    ]
    if len(laid) == 1:
        return laid[0][0]
    return concat_infos([info for info, _ in laid], [n for _, n in laid])


def _stack_per_key(infos: list[dict]) -> dict[str, Any]:
    """:func:`stack_infos` one pass per key (infos of different structures)."""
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
            out[key] = _stack_per_key([info.get(key, {}) for info in infos])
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
