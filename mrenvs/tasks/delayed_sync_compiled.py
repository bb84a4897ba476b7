"""How :class:`~mrenvs.tasks.delayed_sync.DelayedSync` reaches its compiled kernels under
the numba kernel backend (:mod:`mrenvs.robots.kernels`): by name, importing
:mod:`.delayed_sync_kernels` and :mod:`.delayed_sync_period` (and so numba) on first use only."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

#: the functions of :mod:`.delayed_sync_period` (the others are :mod:`.delayed_sync_kernels`')
PERIOD_FUNCTIONS = ("period", "reward_v1", "saturated_observation")


def kernel(name: str) -> Callable[..., Any]:
    """The function ``name`` of :mod:`.delayed_sync_kernels` or :mod:`.delayed_sync_period`."""
    from . import delayed_sync_kernels, delayed_sync_period

    return getattr(delayed_sync_period if name in PERIOD_FUNCTIONS else delayed_sync_kernels, name)


__all__ = ["PERIOD_FUNCTIONS", "kernel"]
