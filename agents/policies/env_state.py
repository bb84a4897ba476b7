"""An object's state as JSON plus arrays, and written back into a freshly built twin.

A resumed training run needs its environments exactly where the checkpoint left them
(mid-episode, the same random streams). Pickling the envs would do it, but a pickle in a
run folder runs code when it is loaded, and run folders are shared. Instead
:func:`capture` walks the object's attributes and writes what changes while it runs: NumPy
arrays (into an ``.npz`` without object arrays), numbers, strings, NumPy generators' bit
states, and containers of these, as a JSON tree. :func:`restore` builds nothing from the
file: the caller builds the object afresh from its (JSON) configuration and the saved
values are copied *into* its arrays in place, so every view of a buffer stays a view and
the twin continues bit for bit. Functions, classes and objects outside the project's and
its libraries' packages are structure, rebuilt by the constructor, and not saved.
"""

from __future__ import annotations

import json
import sys
import types
from typing import Any

import numpy as np

# packages whose objects are walked into (everything else that is not a plain value is skipped)
WALKED = ("mrenvs.", "agents.", "baselines.", "stable_baselines3.", "collections")
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")
_SKIPPED_TYPES = (types.FunctionType, types.MethodType, types.BuiltinFunctionType, types.ModuleType,
                  type, np.dtype)


class StateMismatch(ValueError):
    """Saved state does not fit the object it is restored into (another version or config)."""


def _walked(obj: Any) -> bool:
    module = type(obj).__module__ or ""
    if module.startswith("gymnasium.spaces"):
        return False  # spaces are configuration (their sampling stream is not the env's)
    return any(module.startswith(p) or module == p.rstrip(".") for p in WALKED) \
        and (hasattr(obj, "__dict__") or hasattr(type(obj), "__slots__"))


def _attrs(obj: Any) -> dict[str, Any]:
    out = dict(getattr(obj, "__dict__", {}))
    for cls in type(obj).__mro__:
        for name in getattr(cls, "__slots__", ()):
            if name not in ("__dict__", "__weakref__") and hasattr(obj, name):
                out[name] = getattr(obj, name)
    return out


def _blank(qualified: str, where: str) -> Any:
    """An uninitialised instance of a class of an already imported walked package (nothing is
    imported and no constructor runs: the saved attributes fill it)."""
    for module_name, module in list(sys.modules.items()):
        prefix = module_name + "."
        if module is None or not qualified.startswith(prefix) or not any(
                prefix.startswith(p) for p in WALKED if p.endswith(".")):
            continue
        cls: Any = module
        for part in qualified[len(prefix):].split("."):
            cls = getattr(cls, part, None)
        if isinstance(cls, type) and f"{cls.__module__}.{cls.__qualname__}" == qualified:
            return cls.__new__(cls)
    raise StateMismatch(f"{where}: saved a {qualified}, which is not a class of the project")


def capture(obj: Any, exclude: frozenset[str] = frozenset(),
            prefix: str = "a") -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(tree, arrays)``: the JSON tree of ``obj``'s state and the arrays it names.

    ``exclude`` names top-level attributes left out (such as a wrapper's inner env); the
    arrays are named ``prefix`` + a number (distinct prefixes let several captures share a file).
    Raises :class:`StateMismatch` for an object array (it cannot be saved without pickle).
    """
    arrays: dict[str, np.ndarray] = {}
    seen: set[int] = set()

    def walk(o: Any, top: bool = False) -> Any:
        if o is None or isinstance(o, (bool, int, float, str)):
            return o if not isinstance(o, float) or np.isfinite(o) else {"float": repr(o)}
        if isinstance(o, np.generic):
            key = f"{prefix}{len(arrays)}"
            arrays[key] = np.asarray(o)
            return {"scalar": key}
        if isinstance(o, np.ndarray):
            if o.dtype.hasobject:
                raise StateMismatch("an object array cannot be saved without pickle")
            key = f"{prefix}{len(arrays)}"
            arrays[key] = np.array(o)
            return {"array": key}
        if isinstance(o, np.random.Generator):
            return {"generator": json.dumps(o.bit_generator.state)}
        if isinstance(o, _SKIPPED_TYPES):
            return {"skip": True}
        if id(o) in seen:
            return {"seen": True}
        seen.add(id(o))
        if isinstance(o, list):
            return {"list": [walk(x) for x in o]}
        if isinstance(o, tuple):
            return {"tuple": [walk(x) for x in o]}
        if isinstance(o, dict):
            if not all(isinstance(k, str) for k in o):
                return {"skip": True}
            return {"dict": {k: walk(v) for k, v in o.items()}}
        if _walked(o):
            attrs = {k: walk(v) for k, v in _attrs(o).items() if not (top and k in exclude)}
            return {"object": f"{type(o).__module__}.{type(o).__qualname__}", "attrs": attrs}
        return {"skip": True}

    return walk(obj, top=True), arrays


def restore(obj: Any, tree: dict[str, Any], arrays: Any) -> Any:
    """Write the state ``capture`` saved back into ``obj`` (built afresh from the same config);
    returns it (with ``obj=None``, plain values and containers are built from the saved ones).

    Raises :class:`StateMismatch` where the saved state does not fit ``obj``.
    """

    def put(target: Any, node: Any, where: str) -> Any:
        if not isinstance(node, dict):
            return node
        if "float" in node:
            return float(node["float"])
        if "scalar" in node:
            return np.asarray(arrays[node["scalar"]])[()]
        if "array" in node:
            saved = np.asarray(arrays[node["array"]])
            if isinstance(target, np.ndarray) and target.shape == saved.shape and target.dtype == saved.dtype:
                if target.flags.writeable:
                    np.copyto(target, saved)
                elif not np.array_equal(target, saved, equal_nan=True) and target.base is None:
                    raise StateMismatch(f"{where}: a read-only array differs from the saved one")
                return target  # a read-only view follows its (restored) buffer
            return saved.copy()
        if "generator" in node:
            state = json.loads(node["generator"])
            if not isinstance(target, np.random.Generator):  # one the twin has not drawn from yet
                name = state.get("bit_generator") if isinstance(state, dict) else None
                if name not in BIT_GENERATORS:
                    raise StateMismatch(f"{where}: unknown bit generator {name!r}")
                target = np.random.Generator(getattr(np.random, name)())
            target.bit_generator.state = state
            return target
        if "skip" in node or "seen" in node:
            return target
        if "list" in node or "tuple" in node:
            items = node.get("list", node.get("tuple"))
            old = list(target) if isinstance(target, (list, tuple)) else []
            new = [put(old[k] if k < len(old) else None, sub, f"{where}[{k}]") for k, sub in enumerate(items)]
            if "tuple" in node:
                return tuple(new)
            if isinstance(target, list):
                target[:] = new
                return target
            return new
        if "dict" in node:
            d = target if isinstance(target, dict) else {}
            saved = node["dict"]
            for k in [k for k in d if k not in saved]:
                del d[k]
            for k, sub in saved.items():
                d[k] = put(d.get(k), sub, f"{where}.{k}")
            return d
        if "object" in node:
            if target is None:  # made after the twin's construction: a blank one of the saved class
                target = _blank(node["object"], where)
            name = f"{type(target).__module__}.{type(target).__qualname__}"
            if name != node["object"]:
                raise StateMismatch(f"{where}: saved a {node['object']}, the twin has {name}")
            for k, sub in node["attrs"].items():
                value = put(getattr(target, k, None), sub, f"{where}.{k}")
                if getattr(target, k, None) is not value:
                    try:
                        object.__setattr__(target, k, value)
                    except (AttributeError, TypeError) as exc:
                        raise StateMismatch(f"{where}.{k}: cannot be set ({exc})") from None
            return target
        raise StateMismatch(f"{where}: unknown saved node {sorted(node)}")

    try:
        return put(obj, tree, type(obj).__name__)
    except StateMismatch:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as exc:  # a damaged or foreign file
        raise StateMismatch(f"the saved state does not fit ({type(exc).__name__}: {exc})") from None
