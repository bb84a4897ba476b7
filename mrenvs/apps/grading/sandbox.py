"""The submission's own process, locked down; the grader talks to it over two pipes.

:class:`Sandbox` starts ``python -m mrenvs.apps.grading.child`` (:mod:`mrenvs.apps.grading.child`)
for one submission and hands the grader :meth:`Sandbox.controller`, a stand-in for the
student's ``Controller`` class whose every call is one round trip (one ``act`` per env
step for the whole batch; :mod:`mrenvs.apps.grading.wire`). The grader's process keeps the
environment, the cases, the checks, the report and the secret of the hidden seeds.

What always holds (any Linux or macOS machine):

- the child's environment is made from scratch (no secret, no instructor paths; the
  package on ``PYTHONPATH``, ``HOME`` and ``TMPDIR`` in a scratch folder), its command
  line names only the two pipes, and the submission's path and import policy come over
  the pipe;
- each call has a wall-clock limit (:attr:`Limits.call`; :attr:`Limits.load` to start
  and import the file), the process a CPU-time limit
  (``RLIMIT_CPU``), an address-space limit (``RLIMIT_AS``), a file-size limit
  (``RLIMIT_FSIZE``) and no core dumps;
- its stdout and stderr are captured together, shown to the student as their output and
  never parsed; more than :attr:`Limits.output` bytes count as flooding;
- it runs in its own session, and at the end the grader kills its process group and
  then every process descended from the child (the grader makes itself their
  sub-reaper, so those that ``setsid()`` and double-fork come back to it), until none is
  left; nothing relies on ``RLIMIT_NPROC``, which root ignores;
- run as root, the child runs as ``nobody``.

Where bubblewrap (``bwrap``) is installed and works (:func:`bwrap_available`), the child
also runs in new user, PID, network, IPC and UTS namespaces: no network, the file system
read-only but for the scratch folder and a private ``/tmp``, the other files in the
submission's folder (the class's other submissions), the instructor's cases file and the
experts' and agents' packages hidden, no view of the grader's process (its command line
and environment), and the namespace ends with the grader.
"""

from __future__ import annotations

import ctypes
import functools
import os
import pickle
import pwd
import resource
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrenvs.apps.grading import wire
from mrenvs.apps.grading.imports import ImportPolicy, Refusal
from mrenvs.apps.grading.loading import SubmissionError

#: how the child is isolated: "auto" (bubblewrap where it works), "bwrap" (required), "none"
SANDBOX_MODES = ("auto", "bwrap", "none")
_PR_SET_CHILD_SUBREAPER = 36


class SandboxBroken(SubmissionError):
    """The submission's process died, hung, flooded its output or broke the protocol: the
    whole submission could not run (the message says which)."""


@dataclass(frozen=True)
class Limits:
    """What the submission's process may use."""

    #: wall-clock seconds per call of the controller (``Controller()``, ``reset``, ``act``)
    call: float = 60.0
    #: wall-clock seconds to start the process and import the submission
    load: float = 120.0
    #: CPU seconds of the whole process (``RLIMIT_CPU``)
    cpu: int = 1800
    #: address space in MiB (``RLIMIT_AS``)
    memory_mb: int = 4096
    #: bytes of stdout + stderr before the run counts as flooding
    output: int = 1 << 20
    #: bytes of that output kept for the report
    shown: int = 16_000
    #: bytes a file written in the scratch folder may have (``RLIMIT_FSIZE``)
    file_size: int = 64 << 20

    def __post_init__(self) -> None:
        for name in ("call", "load", "cpu", "memory_mb", "output", "shown", "file_size"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0):
                raise ValueError(f"Limits.{name} must be > 0, got {value!r}")


@functools.lru_cache(maxsize=1)
def bwrap_available() -> tuple[str | None, str]:
    """``(path, "")`` if bubblewrap is installed and can make its namespaces here, else
    ``(None, why not)``."""
    path = shutil.which("bwrap")
    if path is None:
        return None, "bubblewrap (bwrap) is not installed"
    try:
        out = subprocess.run([path, *_BWRAP_BASE, "--", "true"], capture_output=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired) as err:
        return None, f"bwrap failed to start: {err}"
    if out.returncode != 0:
        return None, "bwrap cannot make its namespaces here: " + out.stderr.decode(errors="replace").strip()
    return path, ""


_BWRAP_BASE = ("--ro-bind", "/", "/", "--dev", "/dev", "--proc", "/proc", "--tmpfs", "/tmp",
               "--unshare-all", "--unshare-user", "--uid", "65534", "--gid", "65534",
               "--die-with-parent", "--new-session")


def _package_root() -> Path:
    import mrenvs

    return Path(mrenvs.__file__).resolve().parents[1]


def _module_dir(name: str) -> Path | None:
    import importlib.util

    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(list(spec.submodule_search_locations)[0]).resolve()


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def _nobody() -> tuple[int, int] | None:
    try:
        entry = pwd.getpwnam("nobody")
    except KeyError:
        return None
    return entry.pw_uid, entry.pw_gid


def _world_readable(paths: Iterable[Path]) -> bool:
    """Whether any user may reach and read ``paths`` (every folder above them searchable)."""
    for path in paths:
        try:
            if not path.stat().st_mode & stat.S_IROTH:
                return False
            if not all(p.stat().st_mode & stat.S_IXOTH for p in path.parents):
                return False
        except OSError:
            return False
    return True


class Sandbox:
    """One submission's process (a context manager: it ends, with every descendant, on exit).

    ``hidden``: files the child must not read (the instructor's cases file); they are
    hidden where bubblewrap runs, and never named to the child anyway.
    """

    def __init__(self, path: str | Path, policy: ImportPolicy, *, limits: Limits | None = None,
                 mode: str = "auto", hidden: Iterable[str | Path] = ()) -> None:
        if mode not in SANDBOX_MODES:
            raise ValueError(f"sandbox must be one of {SANDBOX_MODES}, got {mode!r}")
        self.path = Path(path).resolve()
        self.policy = policy
        self.limits = limits or Limits()
        self.hidden = [Path(p).resolve() for p in hidden]
        self.refusals: list[Refusal] = []
        self.broken: str | None = None
        self._bwrap, why = bwrap_available() if mode != "none" else (None, "not asked for")
        if mode == "bwrap" and self._bwrap is None:
            raise RuntimeError(f"sandbox 'bwrap' asked for, but {why}")
        self.isolation = ("bubblewrap: no network, read-only file system, own namespaces" if self._bwrap
                          else f"process limits only ({why})")
        self._proc: subprocess.Popen | None = None
        self._kept = bytearray()
        self._written = 0
        self._flooded = False
        self._scratch: str | None = None

    # ---- starting ----------------------------------------------------------------------
    def __enter__(self) -> Sandbox:
        try:
            self._start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _command(self, req: int, rep: int) -> list[str]:
        child = [sys.executable, "-m", "mrenvs.apps.grading.child", str(req), str(rep)]
        if not self._bwrap:
            return child
        args = [self._bwrap, *_BWRAP_BASE, "--bind", self._scratch, self._scratch]
        keep = [_package_root(), Path(sys.prefix).resolve(), Path(sys.base_prefix).resolve(),
                Path(sys.executable).resolve(), Path(self._scratch)]
        for path in sorted({k for k in keep[:4] if _inside(k, Path("/tmp"))}):
            args += ["--ro-bind", str(path), str(path)]  # a Python or package under /tmp (a venv)
        folder = self.path.parent
        if not _inside(folder, Path("/tmp")) and not any(_inside(k, folder) for k in keep):
            args += ["--tmpfs", str(folder)]  # the class's other submissions, a cases file beside them
        args += ["--ro-bind", str(self.path), str(self.path)]
        for name in ("baselines", "agents"):  # the experts' and agents' source
            where = _module_dir(name)
            if where is not None and not any(_inside(k, where) for k in keep):
                args += ["--tmpfs", str(where)]
        for path in self.hidden:
            if path.is_file() and not _inside(path, Path("/tmp")) and not _inside(path, folder):
                args += ["--ro-bind", "/dev/null", str(path)]
        return [*args, "--chdir", self._scratch, "--", *child]

    def _environment(self) -> dict[str, str]:
        return {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": self._scratch, "TMPDIR": self._scratch,
                "LANG": "C.UTF-8", "PYTHONPATH": str(_package_root()), "PYTHONDONTWRITEBYTECODE": "1",
                "PYTHONNOUSERSITE": "1", "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1",
                "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg"}

    def _limit(self) -> None:  # runs in the child between fork and exec
        mem = int(self.limits.memory_mb) << 20
        cpu = int(np.ceil(self.limits.cpu))
        resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
        resource.setrlimit(resource.RLIMIT_FSIZE, (self.limits.file_size, self.limits.file_size))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))

    def _start(self) -> None:
        _become_subreaper()
        self._before = set(_children(os.getpid()))  # the grader's own, not the submission's
        self._scratch = tempfile.mkdtemp(prefix="mrenvs-grade-")
        user: dict[str, Any] = {}
        if os.geteuid() == 0 and not self._bwrap:
            nobody = _nobody()
            needed = [Path(sys.executable).resolve(), _package_root() / "mrenvs" / "__init__.py", self.path]
            if nobody is not None and _world_readable(needed):
                os.chown(self._scratch, *nobody)
                user = {"user": nobody[0], "group": nobody[1], "extra_groups": []}
                self.isolation += "; the submission runs as nobody"
            else:
                self.isolation += ("; the submission runs as root (the Python, the package or the file "
                                   "is not readable by nobody)")
        req_r, self._req = os.pipe()
        self._rep, rep_w = os.pipe()
        try:
            self._proc = subprocess.Popen(
                self._command(req_r, rep_w), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT, pass_fds=(req_r, rep_w), env=self._environment(),
                cwd=self._scratch, start_new_session=True, preexec_fn=self._limit, **user)
        finally:
            os.close(req_r)
            os.close(rep_w)
        self._reader = threading.Thread(target=self._read_output, daemon=True)
        self._reader.start()
        policy = {"public_modules": sorted(self.policy.public_modules),
                  "allowed_names": {m: sorted(v) for m, v in self.policy.allowed_names.items()}}
        self.call({"op": "load", "path": str(self.path), "policy": policy},
                  what=f"importing {self.path.name}", limit=self.limits.load)

    def _read_output(self) -> None:
        stream = self._proc.stdout
        while True:
            chunk = stream.read1(1 << 16)
            if not chunk:
                return
            self._written += len(chunk)
            room = self.limits.shown - len(self._kept)
            if room > 0:
                self._kept += chunk[:room]
            if self._written > self.limits.output and not self._flooded:
                self._flooded = True
                self._kill()

    @property
    def flooded(self) -> str | None:
        """Why the output counts as flooding, or None."""
        if self._written <= self.limits.output:
            return None
        return (f"the submission wrote {self._written} bytes of output, more than the limit of "
                f"{self.limits.output}; the start of it is shown")

    @property
    def output(self) -> str:
        """What the submission printed (the first :attr:`Limits.shown` bytes)."""
        text = bytes(self._kept).decode(errors="replace")
        if self._written > len(self._kept):
            text += f"\n[... {self._written - len(self._kept)} more bytes not shown]"
        return text

    # ---- calling -----------------------------------------------------------------------
    def call(self, header: dict[str, Any], payload: bytes = b"", *, what: str,
             max_payload: int = 0, limit: float | None = None) -> tuple[dict[str, Any], bytes]:
        """One round trip (``limit``: seconds, default :attr:`Limits.call`); raises
        :class:`SubmissionError` for the student's error and :class:`SandboxBroken` when the
        process cannot go on."""
        if self.broken:
            raise SandboxBroken(self.broken)
        limit = self.limits.call if limit is None else limit
        try:
            wire.send(self._req, header, payload)
            answer, body = wire.recv(self._rep, deadline=time.monotonic() + limit, max_payload=max_payload)
        except wire.WireTimeout:
            self._fail(f"{what} took longer than {limit:g} s (the limit per call)")
        except (wire.WireClosed, OSError):
            self._fail(self._death(what))
        except wire.WireError as err:
            self._fail(f"the submission's process broke the grader's protocol during {what}: {err}")
        except BaseException:  # the grader's own time limit, ^C: the child is mid-call
            self.broken = f"{what} did not finish"
            self._kill()
            raise
        self._take_refusals(answer.get("refusals"))
        if answer.get("ok") is not True:
            error = answer.get("error")
            raise SubmissionError(error if isinstance(error, str) else f"{what} failed")
        if self.refusals:  # refused while running, even if the submission caught the ImportError
            raise SubmissionError("refused while running: " + self.refusals[0].message())
        return answer, body

    def _take_refusals(self, found: Any) -> None:
        if not isinstance(found, list):
            return
        for r in found[:20]:
            if not isinstance(r, dict):
                continue
            line = r.get("line")
            refusal = Refusal(str(r.get("module")), str(r.get("how")),
                              line if isinstance(line, int) and not isinstance(line, bool) else None,
                              str(r.get("path")) if r.get("path") is not None else None)
            if refusal not in self.refusals:
                self.refusals.append(refusal)

    def _fail(self, reason: str) -> None:
        self.broken = reason
        self._kill()
        raise SandboxBroken(reason)

    def _death(self, what: str) -> str:
        try:
            code = self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._kill()
            code = self._proc.wait()
        if self._flooded:
            return (f"the submission wrote more than {self.limits.output} bytes of output (the limit), "
                    f"during {what}; the start of it is shown")
        sig = -code if code < 0 else code - 128 if self._bwrap and code > 128 else None
        if sig == signal.SIGXCPU:
            return f"the submission used more than its {self.limits.cpu:g} s of CPU time (during {what})"
        if sig == signal.SIGKILL:
            return f"the submission's process was killed during {what} (memory or time limit)"
        if sig:
            return f"the submission's process died of signal {signal.Signals(sig).name} during {what}"
        return (f"the submission's process exited (status {code}) during {what}, before the grading "
                "had finished: a submission must not exit, and nothing it prints counts as a report")

    def controller(self, public: Any, agent_ids: Any = None, num_envs: int = 1) -> RemoteController:
        """``Controller(public, agent_ids=None, num_envs=N)`` built in the child."""
        return RemoteController(self, public, num_envs)

    # ---- ending ------------------------------------------------------------------------
    def _kill(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            try:
                os.killpg(self._proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass

    def close(self) -> None:
        """End the child, everything it started, and remove the scratch folder."""
        if self._proc is not None:
            if self._proc.poll() is None and not self.broken:
                try:
                    wire.send(self._req, {"op": "close"})
                    self._proc.wait(timeout=2)
                except (OSError, subprocess.TimeoutExpired):
                    pass
            self._kill()
            self._proc.wait()
            kill_descendants(exclude=self._before)
            self._reader.join(timeout=5)
            self._proc.stdout.close()
            for fd in (self._req, self._rep):
                try:
                    os.close(fd)
                except OSError:
                    pass
            self._proc = None
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)
            self._scratch = None


class RemoteController:
    """The student's controller as the grader sees it: each call is one round trip."""

    def __init__(self, sandbox: Sandbox, public: Any, num_envs: int) -> None:
        self._box = sandbox
        self._shape = (int(num_envs), len(public.agents), int(np.asarray(public.act_high).shape[0]))
        sandbox.call({"op": "new", "num_envs": int(num_envs)}, pickle.dumps(public), what="Controller()")

    def reset(self, env_ids: Any = None) -> None:
        ids = None if env_ids is None else [int(e) for e in np.asarray(env_ids).reshape(-1)]
        self._box.call({"op": "reset", "env_ids": ids}, what="reset()")

    def act(self, obs: np.ndarray, context: str = "act()") -> np.ndarray:
        # the answer is at most the expected action array in float64 and its .npy header
        meta, data = wire.array_header(np.asarray(obs, dtype=np.float64))
        answer, body = self._box.call({"op": "act", "context": context, "array": meta}, data, what=context,
                                      max_payload=max(128 * int(np.prod(self._shape)), 1 << 20))
        try:
            action = wire.load_array(answer.get("array"), body)
        except wire.WireError as err:
            raise SubmissionError(f"{context} returned an unusable array: {err}") from None
        return action.astype(np.float64)


# ---- no process may outlive the grade --------------------------------------------------

def _become_subreaper() -> None:
    """Orphans of the child come back to the grader (Linux), which then ends them."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)
        except (OSError, AttributeError):
            pass


def _processes() -> dict[int, tuple[int, int, str]]:
    """pid -> (parent pid, process group, state) of every process, from /proc (Linux)."""
    out = {}
    for entry in os.listdir("/proc") if os.path.isdir("/proc") else ():
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as f:
                stat = f.read().decode(errors="replace")
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        out[int(entry)] = (int(fields[1]), int(fields[2]), fields[0])
    return out


def _children(pid: int) -> list[int]:
    return [p for p, (ppid, _, _) in _processes().items() if ppid == pid]


def kill_descendants(exclude: Iterable[int] = (), rounds: int = 200) -> int:
    """Kill every process descended from this one outside its own process group and not
    under ``exclude`` (children it had before: what a submission started), again and again
    until none is left; returns how many."""
    me, group, killed = os.getpid(), os.getpgid(0), 0
    exclude = set(exclude)
    for _ in range(rounds):
        table = _processes()
        children: dict[int, list[int]] = {}
        for pid, (ppid, _, _) in table.items():
            children.setdefault(ppid, []).append(pid)
        found, todo = [], [p for p in children.get(me, []) if p not in exclude]
        while todo:
            pid = todo.pop()
            todo += children.get(pid, [])
            if table[pid][1] != group:
                found.append(pid)
        live = [p for p in found if table[p][2] != "Z"]
        for pid in live:
            try:
                os.kill(pid, signal.SIGKILL)
                killed += 1
            except (ProcessLookupError, PermissionError):
                pass
        for pid in found:  # reap the ones that came back to this process
            if table[pid][0] == me:
                try:
                    os.waitpid(pid, os.WNOHANG)
                except ChildProcessError:
                    pass
        if not live:
            break
        time.sleep(0.01)
    return killed
