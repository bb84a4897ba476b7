"""Policies run on the tasks' seeded episodes: the benchmark (:mod:`agents.evaluation.benchmark`)
and the stress suite (:mod:`agents.evaluation.stress`)."""
