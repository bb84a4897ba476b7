"""Episode summaries as columns: one table of the envs that finished, two faces of it.

A task whose episodes end at different steps in a large batch (dislodging: failures under
random actions end ~5 % of the envs every step) gives its summaries as columns,
:meth:`mrenvs.core.task.Task.summary_columns`: ``name -> value`` where the value is

* a 1-D float array, one entry per env; NaN stands for "never" / "undefined" and becomes
  ``None`` in the per-env dicts (a summary never holds a NaN, so it survives JSON);
* a 1-D integer or bool array (Python ``int`` / ``bool`` per env);
* a 1-D string array (Python ``str`` per env) or object array of Python objects, taken as
  they are;
* a scalar (or ``None``): the same value for every env (the episode's settings).

From that one table come the per-env dicts (:func:`summaries_from_columns`, what the
PettingZoo and single Gymnasium faces report) and the vector info
(:func:`add_summary_columns`): exactly what ``gymnasium.vector.SyncVectorEnv``'s
``_add_info`` builds from those dicts, env after env, but built a column at a time, so a
step where 40 of 1024 envs end costs a few array assignments per name rather than 40 dicts
merged key by key. tests/test_conventions.py checks the two against each other.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

#: scalar Python types that ``_add_info`` stores in a typed array (anything else: object)
_SCALARS = (int, float, bool)
#: the dtype ``_add_info`` gives a column whose first value is a Python scalar of this kind
_KIND_DTYPE = {"f": np.float64, "i": np.int64, "u": np.int64, "b": np.bool_}

Columns = Mapping[str, Any]
#: the value types an object column assigns item by item (one assignment would broadcast them)
_SEQUENCE_TYPES = (list, tuple, np.ndarray)


def _holds_sequences(values: np.ndarray) -> bool:
    """Whether an object array holds a list, tuple or array (subclasses too): checked once
    per distinct type, not once per value."""
    return any(issubclass(kind, _SEQUENCE_TYPES) for kind in set(map(type, values.tolist())))


def _nones(shape: int | tuple[int, ...]) -> np.ndarray:
    """An object array of ``None``: what ``np.full(shape, None, dtype=object)`` gives (an
    object array is created holding ``None``), without filling it a second time."""
    return np.empty(shape, dtype=object)


def _as_objects(column: Any, n: int) -> np.ndarray:
    """The ``n`` Python values of one column (NaN -> None for float columns)."""
    out = np.empty(n, dtype=object)
    if not isinstance(column, np.ndarray):
        out.fill(column)  # (fill: a sequence-valued setting is not broadcast into the row)
        return out
    if column.shape != (n,):
        raise ValueError(f"a summary column must have shape ({n},), got {column.shape}")
    if column.dtype.kind == "f":
        out[:] = column.astype(np.float64)  # Python floats
        out[np.isnan(column)] = None
    elif column.dtype.kind in _KIND_DTYPE:
        out[:] = column.astype(_KIND_DTYPE[column.dtype.kind])
    else:
        out[:] = column
    return out


def summaries_from_columns(columns: Columns, n: int) -> list[dict[str, Any]]:
    """The per-env summary dicts of a column table of ``n`` envs, keys in column order."""
    names = list(columns)
    table = np.empty((len(names), n), dtype=object)
    for row, column in enumerate(columns.values()):
        table[row] = _as_objects(column, n)
    return [dict(zip(names, values)) for values in table.T.tolist()]


def _typed_dtype(column: Any) -> type | None:
    """The dtype of the typed array ``_add_info`` keeps the column in, or ``None`` (an object
    array): a numeric column whose first value is a number (a later None in a float array
    reads as NaN, which is what the column holds)."""
    kind = column.dtype.kind if isinstance(column, np.ndarray) else None
    if kind not in _KIND_DTYPE or (kind == "f" and column[0] != column[0]):
        return None
    return _KIND_DTYPE[kind]


def _vector_column(column: Any, ids: np.ndarray, num_envs: int) -> np.ndarray:
    """The array ``_add_info`` makes of a column that :func:`_typed_dtype` leaves out:
    a float column starting with None, strings, objects, or a setting."""
    if not isinstance(column, np.ndarray):  # a setting: one value for every env
        if isinstance(column, (float, np.floating)) and column != column:
            # an undefined (NaN) setting reads None, as nan_as_none would make it
            return _nones(num_envs)
        if type(column) in _SCALARS or isinstance(column, np.number):
            array = np.zeros(num_envs, dtype=type(column))
        else:
            array = _nones(num_envs)
        for i in ids.tolist() if isinstance(column, (list, tuple, np.ndarray)) else (ids,):
            array[i] = column
        return array
    values = _as_objects(column, len(ids))
    first = values[0]
    if type(first) in _SCALARS or isinstance(first, np.number):
        array = np.zeros(num_envs, dtype=type(first))
        for i, v in zip(ids.tolist(), values.tolist()):
            array[i] = v  # mixed kinds in an object column: as _add_info, item by item
        if array.dtype.kind == "f":
            undefined = np.isnan(array[ids])
            if undefined.any():  # a later None (NaN here) stays None, as nan_as_none makes it
                kept = _nones(num_envs)
                defined = ids[~undefined]
                kept[defined] = array[defined].tolist()
                return kept
        return array
    array = _nones(num_envs)
    if column.dtype.kind != "O" or not _holds_sequences(values):
        array[ids] = values  # one assignment (sequences would broadcast)
    else:
        for i, v in zip(ids.tolist(), values.tolist()):
            array[i] = v
    return array


@functools.lru_cache(maxsize=64)
def _info_keys(names: tuple[str, ...]) -> tuple[str, ...]:
    """``(name, "_" + name)`` for every column name, in order: a task's summaries have the same
    names on every step, so this is built once."""
    return tuple(k for name in names for k in (name, "_" + name))


class ColumnBlocks(dict):
    """A column table (``name -> column``, :data:`Columns`) that also holds its columns as
    blocks, so that :func:`add_summary_columns` takes them as they are rather than grouping
    and stacking the columns: ``blocks`` is ``[(dtype, names, values)]``, ``values``
    ``(len(names), n)`` of that dtype, its rows the columns ``names`` (the same values).
    Numeric blocks have a dtype of ``_KIND_DTYPE`` (float64, int64, bool), one entry each,
    in the order of the columns; an ``object`` block holds rows of Python objects that are
    neither numbers nor sequences (strings, ``None``), each row taken as it is. A column in
    no block (a setting, say) is merged on its own."""

    def __init__(self, columns: Columns, blocks: list[tuple[type, Sequence[str], np.ndarray]]) -> None:
        super().__init__(columns)
        self.blocks = blocks


def _numeric_blocks(columns: Columns) -> list[tuple[type, Sequence[str], np.ndarray]]:
    """The numeric columns as ``(dtype, names, values)`` blocks (:class:`ColumnBlocks`)."""
    blocks = getattr(columns, "blocks", None)
    if blocks is not None:
        return blocks
    by_dtype: dict[type, list[str]] = {}
    for name, column in columns.items():
        kind = column.dtype.kind if isinstance(column, np.ndarray) else ""
        if kind in _KIND_DTYPE:
            by_dtype.setdefault(_KIND_DTYPE[kind], []).append(name)
    return [(dtype, names, np.array([columns[name] for name in names], dtype=dtype))
            for dtype, names in by_dtype.items()]


def add_summary_columns(vector_infos: dict[str, Any], key: str, columns: Columns,
                        env_ids: Sequence[int] | np.ndarray, num_envs: int) -> dict[str, Any]:
    """Add the summaries of ``env_ids`` (a column table in their order) to a vector info
    under ``key``, as ``_add_info`` would add ``{key: summary}`` env after env to a vector
    info that does not hold ``key`` yet, every ``None`` kept as ``None``: the result is what
    :func:`~mrenvs.faces.infos.nan_as_none` makes of ``_add_info``'s, so it needs no pass of it."""
    if key in vector_infos:
        raise ValueError(f"the vector info already holds {key!r}")
    ids = np.asarray(env_ids, dtype=np.intp)
    # the numeric columns of one dtype are rows of one block, filled by one assignment; the
    # float columns holding a None form one object block
    rows: dict[str, np.ndarray] = {}
    held: list[tuple[Sequence[str], np.ndarray]] = []  # the object rows, after the typed ones
    for dtype, names, values in _numeric_blocks(columns):
        if dtype is object:  # (strings and None: taken as they are)
            block = _nones((len(names), num_envs))
            block[:, ids] = values
            held.append((names, block))
            continue
        if dtype is np.float64:
            undefined = np.isnan(values)
            # a None anywhere stays None: an object row (in place of its typed row)
            none_rows = np.flatnonzero(undefined.any(axis=1))
            if len(none_rows):
                items = values[none_rows].astype(object)
                items[undefined[none_rows]] = None
                objects = _nones((len(none_rows), num_envs))
                objects[:, ids] = items
                held.append(([names[k] for k in none_rows.tolist()], objects))
        block = np.zeros((len(names), num_envs), dtype=dtype)
        block[:, ids] = values
        rows.update(zip(names, block))
    for names, block in held:
        rows.update(zip(names, block))
    masks = np.zeros((len(columns) + 1, num_envs), dtype=np.bool_)
    masks[:, ids] = True
    # name, "_" + name, ... in column order (the order _add_info adds them), each key its own
    # mask (one view per key, as _add_info gives every key its own)
    mask_rows = list(masks)
    mask_key = mask_rows.pop()
    pairs: list[Any] = [None] * (2 * len(mask_rows))
    pairs[1::2] = mask_rows
    pairs[0::2] = [rows[name] if name in rows else _vector_column(column, ids, num_envs)
                   for name, column in columns.items()]
    vector_infos[key], vector_infos[f"_{key}"] = dict(zip(_info_keys(tuple(columns)), pairs)), mask_key
    return vector_infos


__all__ = ["ColumnBlocks", "Columns", "add_summary_columns", "summaries_from_columns"]
