"""What a submission may import, checked twice: in its source and while it runs.

A submission may use the standard library, numpy, scipy and the environments' public
API: the package :mod:`mrenvs` itself, the versioned env modules ``mrenvs.<task>_v<N>``,
:mod:`mrenvs.catalog`, :mod:`mrenvs.recording`, :mod:`mrenvs.plotting`, and the helpers
its task's starter file imports (e.g. ``from mrenvs.tasks.delayed_sync import make_arm``:
those names, from that module, and nothing else of it). Everything else of the project is
refused: the shipped experts (:mod:`baselines`), the learning code (:mod:`agents`), the
task internals (:mod:`mrenvs.tasks`, :mod:`mrenvs.core`, :mod:`mrenvs.faces`,
:mod:`mrenvs.robots`, :mod:`mrenvs.network`) and the grader itself (:mod:`mrenvs.apps`).

:func:`static_refusals` walks the source's syntax tree: ``import x``, ``from x import
y``, ``importlib.import_module("x")``, ``__import__("x")``, ``sys.modules[...]``, the
entry points where the experts are declared, and string constants naming a refused
module. :class:`ImportGuard` is active while the submission's code runs: it wraps
``builtins.__import__`` and ``importlib.import_module``, hands the submission guarded
views of ``sys`` (whose ``modules`` hides the refused modules), ``importlib`` and
``mrenvs``, and makes the expert registry (:func:`mrenvs.faces.policies.expert_factory`,
what the ego faces use for their teammates) refuse while the submission is on the stack.
Only imports *made by the submission's code* are refused (the frame that imports is
one of the submission's files): the environment imports its own internals freely.

This is a check an instructor can rely on against ordinary cheating and honest
mistakes, not a security sandbox: Python code that sets out to escape it (reading the
expert's file and executing it, say) can. It runs in the submission's own process
(:mod:`mrenvs.apps.grading.sandbox`, which under bubblewrap also hides the experts' files);
the similarity check (:mod:`mrenvs.apps.grading.similarity`) and the flagged lines in the
report are the second line.
"""

from __future__ import annotations

import ast
import builtins
import functools
import importlib
import importlib.util
import re
import sys
import sysconfig
import threading
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType, ModuleType
from typing import Any

#: the roots nobody's submission may import
FORBIDDEN_ROOTS = ("baselines", "agents")
#: the modules of mrenvs a submission may import whole
PUBLIC_MODULES = ("mrenvs", "mrenvs.catalog", "mrenvs.recording", "mrenvs.plotting")
#: where the experts are declared as entry points (reading them reaches the experts)
EXPERT_ENTRY_POINTS = "mrenvs.experts"


class ImportRefused(ImportError):
    """A submission imported something it may not (the message says what and why)."""


@dataclass(frozen=True)
class Refusal:
    """One refused import: the module, how it was reached and the line of the submission."""

    module: str
    how: str
    line: int | None = None
    path: str | None = None

    def message(self) -> str:
        where = f"line {self.line}: " if self.line else ""
        return (f"{where}{self.how} {self.module!r} is not allowed: submissions may use numpy, "
                "scipy and the environments' public API, not the shipped experts, agents or "
                "task internals")


@dataclass(frozen=True)
class ImportPolicy:
    """Which project modules a submission may import (see the module docstring)."""

    public_modules: frozenset[str]
    #: module -> the names a submission may take from it (what the starter imports)
    allowed_names: Mapping[str, frozenset[str]] = field(default_factory=dict)

    @classmethod
    def for_task(cls, task: str, tasks: Iterable[str], starter: Path | None = None,
                 versioned: Iterable[str] = ()) -> ImportPolicy:
        """The policy of ``task``: the public modules (``versioned``: every env module, such
        as ``mrenvs.delayed_sync_v1``) and what ``starter`` imports."""
        public = set(PUBLIC_MODULES) | {f"mrenvs.{t}_v0" for t in tasks} | set(versioned)
        names: dict[str, set[str]] = {}
        if starter is not None and starter.is_file():
            for node in ast.walk(ast.parse(starter.read_text(), str(starter))):
                if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    if _in_project(node.module) and node.module not in public:
                        names.setdefault(node.module, set()).update(a.name for a in node.names)
        return cls(frozenset(public), {m: frozenset(v) for m, v in names.items()})

    def refused(self, module: str, names: Iterable[str] = ()) -> bool:
        """Whether importing ``module`` (``from module import names`` if names) is refused."""
        if not _in_project(module):
            return False
        if module in self.public_modules:
            # ``from mrenvs import core``: a name may be a refused submodule (``*`` takes them all)
            return any(n == "*" or self.refused_submodule(f"{module}.{n}") for n in names)
        allowed = self.allowed_names.get(module)
        names = list(names)
        return allowed is None or not names or not set(names) <= allowed

    def refused_submodule(self, dotted: str) -> bool:
        """Whether ``dotted`` names a module of the project outside the public ones."""
        return _in_project(dotted) and dotted not in self.public_modules and _is_module(dotted)


def _in_project(module: str) -> bool:
    root = module.partition(".")[0]
    return root in FORBIDDEN_ROOTS or root == "mrenvs"


@functools.lru_cache(maxsize=4096)
def _is_module(dotted: str) -> bool:
    """Whether ``dotted`` is an importable module (attributes such as ``mrenvs.TASKS`` are not)."""
    if dotted in sys.modules:
        return True
    if dotted.partition(".")[0] in FORBIDDEN_ROOTS:
        return True
    try:
        return importlib.util.find_spec(dotted) is not None
    except (ImportError, ValueError):
        return False


# ---- the static check ----------------------------------------------------------------

def static_refusals(source: str, path: str, policy: ImportPolicy) -> list[Refusal]:
    """The refused imports visible in ``source`` (raises :class:`SyntaxError` if it does not parse)."""
    tree = ast.parse(source, path)
    out: list[Refusal] = []

    def refuse(module: str, how: str, node: ast.AST) -> None:
        out.append(Refusal(module, how, getattr(node, "lineno", None), path))

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if policy.refused(alias.name):
                    refuse(alias.name, "import", node)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [a.name for a in node.names]
            if policy.refused(node.module, names):
                refuse(node.module + (f" ({', '.join(names)})" if node.module in policy.public_modules
                                      else ""), "from-import of", node)
        elif isinstance(node, ast.Call) and _call_name(node.func) in ("import_module", "__import__"):
            arg = node.args[0] if node.args else None
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str) and policy.refused(arg.value):
                refuse(arg.value, f"{_call_name(node.func)}()", node)
        elif isinstance(node, ast.Attribute) and node.attr == "modules" and _name(node.value) == "sys":
            refuse("sys.modules", "reading", node)
        elif isinstance(node, ast.Attribute | ast.Name) and _name(node) == "entry_points":
            refuse(EXPERT_ENTRY_POINTS, "reading the entry points", node)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and _names_forbidden(node.value,
                                                                                                policy):
            refuse(node.value, "the string", node)
    # one report per line and module, in the order of the file
    unique = {(r.line, r.module): r for r in out}
    return [unique[k] for k in sorted(unique, key=lambda k: (k[0] or 0, k[1]))]


def _call_name(func: ast.AST) -> str | None:
    return func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else None


def _name(node: ast.AST) -> str | None:
    return node.id if isinstance(node, ast.Name) else node.attr if isinstance(node, ast.Attribute) else None


def _names_forbidden(text: str, policy: ImportPolicy) -> bool:
    """A string constant that names a refused module (``"baselines.target_enclosing"``, a path)."""
    text = text.strip()
    if text == EXPERT_ENTRY_POINTS:
        return True
    if not text or any(c.isspace() for c in text) or len(text) > 300:
        return False  # prose (a docstring that mentions the experts) is not a module name
    parts = [p for p in re.split(r"[./\\:]", text.removesuffix(".py")) if p]
    if any(p in FORBIDDEN_ROOTS for p in parts):
        return True
    dotted = ".".join(parts[parts.index("mrenvs"):]) if "mrenvs" in parts else ""
    return bool(dotted) and dotted != "mrenvs" and policy.refused_submodule(dotted)


# ---- the run-time guard -------------------------------------------------------------

_STDLIB = tuple({sysconfig.get_paths()["stdlib"], sysconfig.get_paths()["platstdlib"]})


def _is_stdlib(filename: str) -> bool:
    """The import system or the standard library (not the packages installed beside it)."""
    if filename.startswith("<frozen"):
        return True
    return filename.startswith(_STDLIB) and "-packages" not in filename
_LOCK = threading.Lock()


class _GuardedModules(Mapping):
    """``sys.modules`` as the submission sees it: the refused modules are not there."""

    def __init__(self, guard: ImportGuard) -> None:
        self._guard = guard

    def __getitem__(self, key: str) -> ModuleType:
        if isinstance(key, str) and self._guard.policy.refused(key):
            raise self._guard.refuse(key, "sys.modules[...] of", 2)
        return sys.modules[key]

    def __iter__(self) -> Iterator[str]:
        return iter([k for k in list(sys.modules) if not self._guard.policy.refused(k)])

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and key in sys.modules and not self._guard.policy.refused(key)


class _ModuleView(ModuleType):
    """A module as the submission sees it; ``hide(name)`` decides which attributes are refused."""

    def __init__(self, real: ModuleType, guard: ImportGuard, overrides: dict[str, Any]) -> None:
        super().__init__(real.__name__, real.__doc__)
        object.__setattr__(self, "_real", real)
        object.__setattr__(self, "_guard", guard)
        object.__setattr__(self, "_overrides", overrides)

    def __getattribute__(self, name: str) -> Any:
        if name in ("_real", "_guard", "_overrides", "__class__"):
            return object.__getattribute__(self, name)
        overrides = object.__getattribute__(self, "_overrides")
        if name in overrides:
            return overrides[name]
        real = object.__getattribute__(self, "_real")
        guard = object.__getattribute__(self, "_guard")
        dotted = f"{real.__name__}.{name}"
        if _in_project(real.__name__) and guard.policy.refused_submodule(dotted):
            raise guard.refuse(dotted, "the attribute", 2)
        value = getattr(real, name)
        if isinstance(value, ModuleType):
            return guard.view(value)
        return value

    def __dir__(self) -> list[str]:
        return dir(object.__getattribute__(self, "_real"))


class ImportGuard:
    """Refuse the submission's forbidden imports while it runs (a context manager).

    ``files``: the submission's source files (resolved paths, as its code objects name
    them). Every refusal is kept in :attr:`refusals` even if the submission catches the
    :class:`ImportRefused` it raises: the grader gives 0 points for any.
    """

    def __init__(self, files: Iterable[str | Path], policy: ImportPolicy) -> None:
        self.files = {str(Path(f).resolve()) for f in files}
        self.policy = policy
        self.refusals: list[Refusal] = []
        self._saved: list[tuple[Any, str, Any]] = []

    # -- who is asking
    def _is_student(self, frame: FrameType | None) -> bool:
        """A frame of the submission's files, or of code it compiled itself (``exec``)."""
        if frame is None:
            return False
        name = frame.f_code.co_filename
        if name in self.files:
            return True
        if name.startswith("<") and not name.startswith("<frozen"):  # exec(), eval(), compile()
            return self._student_on_stack(frame.f_back) is not None
        return False

    def _importer(self, frame: FrameType | None) -> FrameType | None:
        """The nearest frame that is neither the import system nor the standard library."""
        while frame is not None:
            name = frame.f_code.co_filename
            if not (_is_stdlib(name) or name == __file__):
                return frame
            frame = frame.f_back
        return None

    def _student_on_stack(self, frame: FrameType | None) -> FrameType | None:
        while frame is not None:
            if self._is_student(frame):
                return frame
            frame = frame.f_back
        return None

    def refuse(self, module: str, how: str, depth: int) -> ImportRefused:
        """Record a refusal seen ``depth`` frames up and return the exception to raise."""
        frame = self._student_on_stack(sys._getframe(depth))
        outer = frame
        while outer is not None and outer.f_code.co_filename not in self.files:
            outer = outer.f_back  # code the submission exec()'d: name the line that ran it
        frame = outer or frame
        refusal = Refusal(module, how, frame.f_lineno if frame else None,
                          frame.f_code.co_filename if frame else None)
        self.refusals.append(refusal)
        return ImportRefused(refusal.message())

    # -- what the submission gets
    def view(self, module: ModuleType) -> ModuleType:
        """The submission's view of ``module`` (guarded for sys, importlib and the project)."""
        name = module.__name__
        if name == "sys":
            return _ModuleView(module, self, {"modules": _GuardedModules(self)})
        if name == "importlib":
            return _ModuleView(module, self, {"import_module": self._import_module,
                                              "__import__": self._builtin_import})
        if _in_project(name):
            return _ModuleView(module, self, {})
        return module

    def _builtin_import(self, name: str, globals: Any = None, locals: Any = None,
                        fromlist: Any = (), level: int = 0) -> Any:
        frame = sys._getframe(1)
        if level or not self._is_student(frame):
            return self._real_import(name, globals, locals, fromlist, level)
        names = [n for n in (fromlist or ()) if isinstance(n, str)]
        if self.policy.refused(name, names):
            raise self.refuse(name if not names or name not in self.policy.public_modules
                              else f"{name} ({', '.join(names)})",
                              "from-import of" if names else "import", 2)
        module = self._real_import(name, globals, locals, fromlist, level)
        return self.view(module)

    def _import_module(self, name: str, package: str | None = None) -> ModuleType:
        caller = self._importer(sys._getframe(1))
        if self._is_student(caller) and self.policy.refused(
                importlib.util.resolve_name(name, package) if name.startswith(".") else name):
            raise self.refuse(name, "importlib.import_module() of", 2)
        module = self._real_import_module(name, package)
        return self.view(module) if self._is_student(caller) else module

    def _expert_factory(self, task: str) -> Any:
        if self._student_on_stack(sys._getframe(1)) is not None:
            raise self.refuse(f"{EXPERT_ENTRY_POINTS}:{task}",
                              "asking the expert registry (an ego face's expert teammates) for", 2)
        return self._real_expert_factory(task)

    # -- install and restore
    def _patch(self, owner: Any, name: str, value: Any) -> Any:
        old = getattr(owner, name)
        self._saved.append((owner, name, old))
        setattr(owner, name, value)
        return old

    def __enter__(self) -> ImportGuard:
        from mrenvs.faces import policies  # the registry the ego faces ask for experts

        if not _LOCK.acquire(blocking=False):
            raise RuntimeError("another ImportGuard is active: grade one submission at a time per process")
        self._real_import = self._patch(builtins, "__import__", self._builtin_import)
        self._real_import_module = self._patch(importlib, "import_module", self._import_module)
        self._real_expert_factory = self._patch(policies, "expert_factory", self._expert_factory)
        return self

    def __exit__(self, *exc: Any) -> None:
        while self._saved:
            owner, name, old = self._saved.pop()
            setattr(owner, name, old)
        _LOCK.release()
