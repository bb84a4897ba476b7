"""The kernel backend of the arm dynamics: NumPy (the default) or numba (optional).

The planar arm's forward dynamics (:meth:`mrenvs.robots.PlanarArm.forward_dynamics`), the
call every RK4 stage of the arm tasks makes, runs as a few dozen NumPy ufuncs over scalar
planes of the batch. For the batch sizes of vector envs each ufunc's fixed cost dominates;
:mod:`mrenvs.robots._numba_arm` compiles the same arithmetic, element by element, into one
loop over the batch.

The backend is picked by the environment variable ``MRENVS_KERNELS``:

* ``numpy`` (or unset): the NumPy kernels, the reference every figure and golden
  trajectory was recorded with;
* ``numba``: the compiled kernels (``pip install "mrenvs[numba]"``); an error names the
  missing package when numba is not installed.

The choice is read when an arm is built and kept on it (``arm.backend``); a model can also
be given ``backend="numba"`` directly. :func:`kernel_backend` says what a new arm would use.
The compiled kernels do the same floating-point operations in the same order as the NumPy
ones, element by element, and take the tangents of the half angles from NumPy's own ``tan``
(the one transcendental function of the step): their results are the same bits
(tests/test_kernels.py), and a row never depends on the batch, as on the NumPy path.
Nothing is compiled, and numba is not imported, until a numba arm is first evaluated; the
compiled code is cached on disk (numba's ``cache=True``).

The dislodging task reads the same variable when it is built (``task.backend``): with
``numba`` its step runs the kernels of :mod:`mrenvs.tasks.dislodging_compiled` (the RK4 of
the wheeled robot, the record, the failures, the statistics and the summaries), the same
bits as its NumPy step (tests/test_kernels_dislodging.py).
"""

from __future__ import annotations

import os
from types import ModuleType

#: the kernel backends, the default first
BACKENDS = ("numpy", "numba")
#: the environment variable that selects the backend of new arms
ENV_VAR = "MRENVS_KERNELS"


def kernel_backend(requested: str | None = None) -> str:
    """The backend a new arm uses: ``requested`` when given, else ``$MRENVS_KERNELS``, else
    ``"numpy"``. Raises ``ValueError`` for an unknown name and ``ImportError`` when
    ``"numba"`` is asked for and numba is not installed."""
    name = requested if requested is not None else os.environ.get(ENV_VAR, "").strip() or "numpy"
    name = name.lower()
    if name not in BACKENDS:
        source = "backend" if requested is not None else ENV_VAR
        raise ValueError(f"{source}={name!r}: the kernel backend must be one of {BACKENDS}")
    if name == "numba" and not numba_available():
        raise ImportError(f"kernel backend 'numba' ({ENV_VAR}=numba) needs numba: "
                          "pip install 'mrenvs[numba]' (or unset it for the NumPy kernels)")
    return name


def numba_available() -> bool:
    """Whether numba can be imported (without importing it)."""
    from importlib.util import find_spec

    return find_spec("numba") is not None


def numba_arm() -> ModuleType:
    """The compiled arm kernels (imports numba; compiles, or loads from the cache, on first call)."""
    from importlib import import_module

    # by name, not `from . import`: the module is a leaf (numba and NumPy only), and the
    # package's __init__ (which imports the arm, which imports this module) is not its parent here
    return import_module(f"{__package__}._numba_arm")


__all__ = ["BACKENDS", "ENV_VAR", "kernel_backend", "numba_arm", "numba_available"]
