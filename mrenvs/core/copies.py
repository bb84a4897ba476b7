"""Exact copies of envs: ``copy.deepcopy``, ``pickle`` and ``cloudpickle`` keep shared memory shared.

A simulator keeps many arrays that are views of one buffer: the named fields of an
observation buffer (:class:`~mrenvs.core.layout.Fields`), the flat row view of a history
ring, a statistic's state held under two names. ``copy.deepcopy`` and ``pickle`` copy each
NumPy array on its own, so after a plain copy a view and its buffer are two unrelated arrays
and the twin silently stops updating what the original updated in place (observations
freeze, counters stop, histories diverge).

:class:`ExactCopy` is the fix for every env class at once, whatever views its tasks keep:
its ``__reduce_ex__`` serialises the whole object with :class:`ViewPreservingPickler`, which
writes every array that views another as ``(owning array, byte offset, shape, strides)``; on
load the view is rebuilt over the (shared, memoised) copy of its owner, so the copy has the
same aliasing as the original and continues bit for bit. Because the env reduces to one
``bytes`` object, ``copy.deepcopy``, ``copy.copy``, ``pickle`` and ``cloudpickle`` all go
through the same path, and a copy never shares anything with the original.

Classes made at run time (a task's parallel env class, :func:`mrenvs.faces.parallel.parallel_class`)
set ``__rebuild__ = (factory, args)`` in their class dict; the pickler stores that recipe
instead of looking the class up by name, and the (cached) factory returns the same class.
"""

from __future__ import annotations

import io
import pickle
from typing import Any

import numpy as np

PROTOCOL = pickle.HIGHEST_PROTOCOL


def _owner(array: np.ndarray) -> np.ndarray:
    """The array at the end of ``array``'s chain of ``base`` arrays (itself if it owns its data)."""
    root = array
    while isinstance(root.base, np.ndarray):
        root = root.base
    return root


def _address(array: np.ndarray) -> int:
    return array.__array_interface__["data"][0]


def _view_recipe(array: np.ndarray) -> tuple | None:
    """``(rebuild_view, args)`` for an array that views another, or None to pickle it as is."""
    if type(array) is not np.ndarray or array.base is None or array.dtype.hasobject:
        return None
    root = _owner(array)
    if root is array or type(root) is not np.ndarray or root.size == 0 or array.size == 0 \
            or not (root.flags.c_contiguous or root.flags.f_contiguous):
        return None
    offset = _address(array) - _address(root)
    # the bytes the view spans, relative to its first element
    low = sum(s * (n - 1) for s, n in zip(array.strides, array.shape) if s < 0)
    high = sum(s * (n - 1) for s, n in zip(array.strides, array.shape) if s > 0) + array.itemsize
    if offset + low < 0 or offset + high > root.nbytes:  # not inside its owner's buffer
        return None
    return _rebuild_view, (root, offset, array.shape, array.strides, array.dtype,
                           bool(array.flags.writeable))


def _rebuild_view(root: np.ndarray, offset: int, shape: tuple, strides: tuple, dtype: np.dtype,
                  writeable: bool) -> np.ndarray:
    """The view ``(offset, shape, strides, dtype)`` over the bytes of ``root``."""
    flat = root.ravel(order="K")  # a 1-D view of the contiguous owner, in memory order
    view = np.ndarray(shape, dtype, buffer=flat, offset=offset, strides=strides)
    if not writeable:
        view.flags.writeable = False
    return view


class ExactCopy:
    """Mixin: copies and pickles of the object keep every array view a view (see module docs)."""

    def __reduce_ex__(self, protocol: Any) -> tuple:
        return loads, (dumps(self),)


class ViewPreservingPickler(pickle.Pickler):
    """A pickler that writes array views as views of their (memoised) owner (see module docs)."""

    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, np.ndarray):
            return _view_recipe(obj) or NotImplemented
        if isinstance(obj, type):
            return obj.__dict__.get("__rebuild__", NotImplemented)
        if isinstance(obj, ExactCopy):
            # already inside this pickler: the object's plain state, so that arrays shared
            # with the objects around it stay shared (no nested, separate copy)
            return object.__reduce_ex__(obj, PROTOCOL)
        return NotImplemented


def dumps(obj: Any) -> bytes:
    """``obj`` serialised with :class:`ViewPreservingPickler`."""
    buffer = io.BytesIO()
    ViewPreservingPickler(buffer, protocol=PROTOCOL).dump(obj)
    return buffer.getvalue()


def loads(data: bytes) -> Any:
    """The object :func:`dumps` wrote."""
    return pickle.loads(data)


def exact_copy(obj: Any) -> Any:
    """An independent copy of ``obj`` with the same sharing between its arrays."""
    return loads(dumps(obj))
