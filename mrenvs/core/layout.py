"""Named layouts: observation columns and per-env buffers read and written by name.

A :class:`Layout` is an ordered tuple of ``(name, width)`` fields over the last axis of
an array. A task publishes its observation layout (``Task.obs_layout``), writes each
field by name and an expert reads the same names; nobody indexes columns by position.
The same layout over a preallocated buffer gives named views (:meth:`Layout.bind`), so
in-place writes and one-copy resets keep working while the code reads ``geom.margin``::

    >>> import numpy as np
    >>> obs = Layout(("distance_error", 1), ("bearing", 2))
    >>> buf = np.zeros((4, 3, obs.width))          # (num_envs, n_agents, obs_dim)
    >>> f = obs.bind(buf)
    >>> f.bearing[:] = 1.0                          # writes columns 1:3 of buf
    >>> obs.get(buf, "distance_error").shape        # width-1 fields drop the last axis
    (4, 3)
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np


class Layout:
    """Ordered named fields of given widths over the last axis of an array."""

    __slots__ = ("fields", "_slices", "width")

    def __init__(self, *fields: tuple[str, int]) -> None:
        slices: dict[str, slice] = {}
        start = 0
        for name, width in fields:
            if not isinstance(name, str) or not name.isidentifier():
                raise ValueError(f"layout field names must be identifiers, got {name!r}")
            if name in slices:
                raise ValueError(f"layout field {name!r} appears twice")
            if not isinstance(width, (int, np.integer)) or isinstance(width, bool) or width < 1:
                raise ValueError(f"layout field {name!r}: width must be an integer >= 1, got {width!r}")
            slices[name] = slice(start, start + int(width))
            start += int(width)
        self.fields: tuple[tuple[str, int], ...] = tuple((n, int(w)) for n, w in fields)
        self._slices = slices
        self.width = start

    # ---- reading the layout ------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.fields)

    def __contains__(self, name: object) -> bool:
        return name in self._slices

    def __iter__(self) -> Iterator[tuple[str, int]]:
        return iter(self.fields)

    def __len__(self) -> int:
        return len(self.fields)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Layout) and other.fields == self.fields

    def __hash__(self) -> int:
        return hash(self.fields)

    def __repr__(self) -> str:
        return "Layout(" + ", ".join(f"({n!r}, {w})" for n, w in self.fields) + ")"

    def slice(self, name: str) -> slice:
        """The columns of field ``name``."""
        try:
            return self._slices[name]
        except KeyError:
            raise KeyError(f"no field {name!r} in the layout; fields are {list(self.names)}") from None

    def width_of(self, name: str) -> int:
        s = self.slice(name)
        return s.stop - s.start

    def column(self, name: str) -> int:
        """The column index of a width-1 field."""
        s = self.slice(name)
        if s.stop - s.start != 1:
            raise ValueError(f"field {name!r} has width {s.stop - s.start}, not 1")
        return s.start

    # ---- views over arrays -------------------------------------------------
    def get(self, array: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of ``array`` as a view; width-1 fields without the last axis."""
        s = self.slice(name)
        return array[..., s.start] if s.stop - s.start == 1 else array[..., s]

    def bind(self, array: np.ndarray) -> Fields:
        """Named views of every field of ``array`` (its last axis must be :attr:`width`)."""
        if array.shape[-1] != self.width:
            raise ValueError(f"array's last axis has {array.shape[-1]} columns, the layout {self.width}")
        return Fields(self, array)

    def empty(self, *lead: int, dtype: Any = np.float64) -> Fields:
        """A new buffer ``(*lead, width)`` of uninitialised values, bound by name."""
        return Fields(self, np.empty((*lead, self.width), dtype=dtype))

    def zeros(self, *lead: int, dtype: Any = np.float64) -> Fields:
        """A new zeroed buffer ``(*lead, width)``, bound by name."""
        return Fields(self, np.zeros((*lead, self.width), dtype=dtype))

    def bounds(self, **per_field: tuple[Any, Any]) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` vectors of the layout from ``name=(low, high)`` per field.

        Every field must be given; scalars broadcast over a field's width.
        """
        missing = [n for n in self.names if n not in per_field]
        extra = [n for n in per_field if n not in self._slices]
        if missing or extra:
            raise ValueError(f"bounds: missing fields {missing}, unknown fields {extra}")
        low = np.empty(self.width)
        high = np.empty(self.width)
        for name, (lo, hi) in per_field.items():
            s = self._slices[name]
            low[s], high[s] = lo, hi
        return low, high

    def describe(self) -> list[tuple[str, str]]:
        """``(name, columns)`` rows for documentation tables, e.g. ``("bearing", "1:3")``."""
        rows = []
        for name, _ in self.fields:
            s = self._slices[name]
            rows.append((name, str(s.start) if s.stop - s.start == 1 else f"{s.start}:{s.stop}"))
        return rows


class Fields:
    """Named views over one buffer laid out by a :class:`Layout` (``f.name`` is a view).

    Width-1 fields are views without the last axis; assigning to an attribute writes
    into the buffer (``f.margin = x`` is ``f.margin[...] = x``), so the views never go
    stale. ``f.array`` is the whole buffer. The views are plain instance attributes, so
    reading one costs what reading any attribute costs (the step path reads many).
    """

    def __init__(self, layout: Layout, array: np.ndarray) -> None:
        reserved = {"layout", "array"} & set(layout.names)
        if reserved:
            raise ValueError(f"layout field names {sorted(reserved)} are reserved by Fields")
        d = self.__dict__
        d["layout"] = layout
        d["array"] = array
        for name in layout.names:
            d[name] = layout.get(array, name)

    def __getattr__(self, name: str) -> np.ndarray:  # only called for names that are not fields
        if name.startswith("__"):
            raise AttributeError(name)
        raise AttributeError(f"no field {name!r}; fields are {list(self.layout.names)}")

    def __setattr__(self, name: str, value: Any) -> None:
        # the field views live in the instance dict beside "layout" and "array" (never fields)
        if name == "layout" or name == "array" or name not in self.__dict__:
            raise AttributeError(f"no field {name!r}; fields are {list(self.layout.names)}")
        self.__dict__[name][...] = value

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.layout:
            raise KeyError(f"no field {name!r}; fields are {list(self.layout.names)}")
        return self.__dict__[name]

    def __deepcopy__(self, memo: dict) -> Fields:
        import copy

        return Fields(self.layout, copy.deepcopy(self.array, memo))

    def __reduce__(self):
        return (Fields, (self.layout, self.array))
