"""The wire between the grader and the submission's process: framed messages over pipes.

A message is a 4-byte big-endian length, a JSON header of that length (an object) and
``header["nbytes"]`` bytes of payload. The submission's process sends only JSON headers
and arrays as raw bytes described in the header (``{"dtype": "<f8", "shape": [...]}``,
numbers only, the size checked against the bytes): nothing the submission sends is ever
unpickled or executed by the grader. The grader sends the
submission's process its :class:`~mrenvs.faces.parallel.PublicInfo` pickled (the grader
trusts its own data; the reverse direction never carries a pickle).

Every read has a deadline and a size cap: a message that is late, too large, not JSON
or cut short raises a :class:`WireError` naming what was wrong.
"""

from __future__ import annotations

import json
import os
import re
import select
import struct
import time
from typing import Any

import numpy as np

#: the largest header accepted (bytes)
MAX_HEADER = 1 << 20
_LENGTH = struct.Struct(">I")


class WireError(Exception):
    """A message that cannot be read (late, too large, malformed, or the pipe closed)."""


class WireTimeout(WireError):
    """No complete message before the deadline."""


class WireClosed(WireError):
    """The other end closed the pipe (its process ended)."""


def send(fd: int, header: dict[str, Any], payload: bytes = b"") -> None:
    """Write one message: ``header`` (JSON-serialisable) and ``payload`` bytes."""
    head = json.dumps({**header, "nbytes": len(payload)}).encode()
    data = _LENGTH.pack(len(head)) + head + payload
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _read_exact(fd: int, n: int, deadline: float | None) -> bytes:
    chunks, got = [], 0
    poller = select.poll()
    poller.register(fd, select.POLLIN | select.POLLHUP | select.POLLERR)
    while got < n:
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise WireTimeout("no answer before the deadline")
            if not poller.poll(max(1, int(left * 1000))):
                continue
        chunk = os.read(fd, min(n - got, 1 << 20))
        if not chunk:
            raise WireClosed("the pipe was closed")
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def recv(fd: int, *, deadline: float | None = None,
         max_payload: int = 1 << 30) -> tuple[dict[str, Any], bytes]:
    """Read one message; ``deadline`` is a :func:`time.monotonic` time, ``max_payload`` a byte cap."""
    (length,) = _LENGTH.unpack(_read_exact(fd, _LENGTH.size, deadline))
    if length > MAX_HEADER:
        raise WireError(f"a message header of {length} bytes (at most {MAX_HEADER})")
    try:
        header = json.loads(_read_exact(fd, length, deadline))
    except (ValueError, RecursionError) as err:  # not UTF-8, not JSON, nested too deep
        raise WireError(f"a message header that is not JSON: {err}") from None
    if not isinstance(header, dict):
        raise WireError(f"a message header that is not a JSON object: {type(header).__name__}")
    nbytes = header.get("nbytes", 0)
    if not isinstance(nbytes, int) or isinstance(nbytes, bool) or not 0 <= nbytes <= max_payload:
        raise WireError(f"a payload of {nbytes!r} bytes (at most {max_payload})")
    return header, _read_exact(fd, nbytes, deadline) if nbytes else b""


#: the dtypes an array on the wire may have: booleans, integers and floats, in numpy's notation
_DTYPE = re.compile(r"[<>|=](b1|[iu][1248]|f[248])")


def array_header(array: np.ndarray) -> tuple[dict[str, Any], bytes]:
    """``array`` as a header (``{"dtype": "<f8", "shape": [5, 4, 2]}``) and its raw bytes."""
    array = np.ascontiguousarray(array)
    if not _DTYPE.fullmatch(array.dtype.str):
        raise ValueError(f"an array of {array.dtype} (numbers only: bool, int, float)")
    return {"dtype": array.dtype.str, "shape": list(array.shape)}, array.tobytes()


def load_array(meta: Any, payload: bytes) -> np.ndarray:
    """The array described by ``meta`` (see :func:`array_header`) from ``payload``; raises
    :class:`WireError` naming what does not fit (never unpickles anything)."""
    if not isinstance(meta, dict):
        raise WireError(f"an array header that is not an object: {meta!r}")
    dtype, shape = meta.get("dtype"), meta.get("shape")
    if not isinstance(dtype, str) or not _DTYPE.fullmatch(dtype):
        raise WireError(f"an array of dtype {dtype!r} (numbers only: bool, int, float)")
    if (not isinstance(shape, list) or len(shape) > 8
            or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)):
        raise WireError(f"an array shape {shape!r} (a list of at most 8 integers >= 0)")
    dt = np.dtype(dtype)
    if int(np.prod(shape, dtype=np.int64)) * dt.itemsize != len(payload):
        raise WireError(f"{len(payload)} bytes for an array of shape {tuple(shape)} and dtype {dtype}")
    return np.frombuffer(payload, dtype=dt).reshape(shape)
