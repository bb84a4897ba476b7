"""The minimal task of the walk-through in docs/CONTRIBUTING_TASKS.md: first-order consensus.

``consensus`` (the task and its versioned-module lines), ``consensus_expert`` (the
consensus protocol as an expert), ``consensus_reproduce`` (what its figure records, and
the figure). It is not registered in ``mrenvs.TASKS``; tests/test_new_task.py runs the
official checkers on it and registers it in-process to drive the generic reproduction.
"""
