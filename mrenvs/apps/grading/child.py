"""The submission's process: it holds the student's ``Controller`` and nothing of the grading.

Started by :class:`mrenvs.apps.grading.sandbox.Sandbox` as ``python -m mrenvs.apps.grading.child
REQUESTS REPLIES`` (two pipe file descriptors). It loads the submission under the import
guard and then answers the grader's requests, one per call of the controller: ``new``
(build ``Controller(public, agent_ids=None, num_envs=N)``), ``reset`` and ``act`` (an
observation array in, an action array out). The grader keeps the environment, the cases,
the checks and the secret; this process never sees them. A failure of the student's code
is answered with the message the student reads (their own frames, see
:mod:`mrenvs.apps.grading.feedback`); the refused imports go back with every answer.
"""

from __future__ import annotations

import pickle
import sys
from typing import Any

import numpy as np

from mrenvs.apps.grading import wire
from mrenvs.apps.grading.imports import ImportPolicy, ImportRefused
from mrenvs.apps.grading.loading import Submission, SubmissionError, load_submission


def _policy(data: dict[str, Any]) -> ImportPolicy:
    return ImportPolicy(frozenset(data["public_modules"]),
                        {m: frozenset(v) for m, v in data["allowed_names"].items()})


def _refusals(submission: Submission | None, extra: list[Any] = ()) -> list[dict[str, Any]]:
    found = list(extra) + (list(submission.guard.refusals) if submission and submission.guard else [])
    return [{"module": r.module, "how": r.how, "line": r.line, "path": r.path} for r in found]


class _Session:
    """The controller and the answers to the grader's requests."""

    def __init__(self, submission: Submission) -> None:
        self.submission = submission
        self.ctrl: Any = None

    def new(self, header: dict[str, Any], payload: bytes) -> np.ndarray | None:
        public = pickle.loads(payload)  # the grader's own data (see mrenvs.apps.grading.wire)
        try:
            self.ctrl = self.submission.controller(public, agent_ids=None, num_envs=int(header["num_envs"]))
        except TypeError as err:
            raise self._contract_error(err) from None
        return None

    def _contract_error(self, err: TypeError) -> SubmissionError:
        """What a controller that is not built or reset as the contract says is told."""
        return SubmissionError(
            "Controller must be constructed as Controller(public, agent_ids=None, num_envs=1) "
            f"and have reset(env_ids=None): {err}\n" + self.submission.describe(err, "Controller()"))

    def reset(self, header: dict[str, Any], payload: bytes) -> np.ndarray | None:
        env_ids = header.get("env_ids")
        try:
            self.ctrl.reset() if env_ids is None else self.ctrl.reset(env_ids=np.asarray(env_ids))
        except TypeError as err:
            raise self._contract_error(err) from None
        return None

    def act(self, header: dict[str, Any], payload: bytes) -> np.ndarray | None:
        obs = wire.load_array(header.get("array"), payload).copy()
        try:
            action = self.ctrl.act(obs)
        except TypeError as err:
            raise SubmissionError(f"act(obs) must take the observation array: {err}\n"
                                  + self.submission.describe(err, "act()")) from None
        try:
            return np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise SubmissionError(f"act() returned {type(action).__name__}, not an array of numbers: "
                                  f"{err}") from None


def main(argv: list[str]) -> int:
    requests, replies = int(argv[0]), int(argv[1])
    header, _ = wire.recv(requests)
    loaded: list[Any] = []
    try:
        submission = load_submission(header["path"], _policy(header["policy"]), loaded)
    except SubmissionError as err:
        wire.send(replies, {"ok": False, "error": str(err), "refusals": _refusals(None, loaded)})
        return 0
    wire.send(replies, {"ok": True, "refusals": []})
    session = _Session(submission)
    handlers = {"new": session.new, "reset": session.reset, "act": session.act}
    with submission.running(), np.errstate(all="ignore"):
        while True:
            header, payload = wire.recv(requests)
            op = header.get("op")
            if op == "close":
                return 0
            context = str(header.get("context", op))
            answer: dict[str, Any] = {"ok": True}
            out = None
            try:
                out = handlers[op](header, payload)
            except SubmissionError as err:
                answer = {"ok": False, "error": str(err)}
            except ImportRefused as err:
                answer = {"ok": False, "error": f"refused while running: {err}"}
            except Exception as err:  # the student's code: the message they read
                answer = {"ok": False, "error": submission.describe(err, context)}
            answer["refusals"] = _refusals(submission)
            body = b""
            try:
                if out is not None:
                    answer["array"], body = wire.array_header(out)
            except ValueError as err:
                answer, body = {"ok": False, "error": f"act() returned an unusable array: {err}",
                                "refusals": answer["refusals"]}, b""
            wire.send(replies, answer, body)


if __name__ == "__main__":
    # the pipes are the only channel to the grader: fd 0 is /dev/null, fds 1 and 2 the
    # student's output, which the grader shows them and never parses
    sys.exit(main(sys.argv[1:]))
