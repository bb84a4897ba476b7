"""Batched simulation core: integrator, robot models, task interface and the API faces."""
