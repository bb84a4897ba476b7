"""How :class:`~mrenvs.tasks.delayed_sync.DelayedSync` reaches its compiled kernels under
the numba kernel backend (:mod:`mrenvs.robots.kernels`): by name, importing
:mod:`.delayed_sync_kernels` (and so numba) on first use only."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def kernel(name: str) -> Callable[..., Any]:
    """The function ``name`` of :mod:`.delayed_sync_kernels`."""
    from . import delayed_sync_kernels

    return getattr(delayed_sync_kernels, name)


__all__ = ["kernel"]
