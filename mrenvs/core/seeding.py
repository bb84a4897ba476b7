"""Seed streams by purpose: training episodes never start where benchmark episodes do.

An episode's start is drawn from ``np.random.default_rng(seed)`` (:func:`mrenvs.core.sim.make_rngs`
gives env ``i`` of a batch reset with ``seed=s`` the generator of ``s + i``). The benchmark,
the evaluation during training and every documented example use small seeds (episode ``k`` of
the benchmark has seed ``k``, train.py's evaluation ``1000 + k``), all below
:data:`TRAINING_SEED_LOW`. A training run with seed ``s`` instead seeds its environments from
:func:`training_seed`: an integer derived from ``np.random.SeedSequence(s, spawn_key=(TRAINING_KEY,
stream))``, mapped into ``[TRAINING_SEED_LOW, TRAINING_SEED_HIGH)``. The two ranges do not
overlap, and a batch's rows ``training_seed(s) + i`` stay inside the training range for any
batch below :data:`MAX_TRAINING_ROWS` rows, so no training env's generator is a benchmark
episode's generator, whatever the run's seed.

The range is below ``2**32`` because some libraries (RLlib) also pass the seed to
``np.random.seed``, which takes 32-bit seeds only.
"""

from __future__ import annotations

import numpy as np

from .validation import check_seed

#: the spawn key of the training purpose (an arbitrary constant: "TRAI" in ASCII)
TRAINING_KEY = 0x54524149
#: every seed the benchmark, the training-time evaluation and the examples use lies below this
TRAINING_SEED_LOW = 2**31
#: the rows of one training batch (envs x agents for SB3's shared rows) stay below this many
MAX_TRAINING_ROWS = 2**20
#: training seeds (a batch's first row) lie in ``[TRAINING_SEED_LOW, TRAINING_SEED_HIGH)``
TRAINING_SEED_HIGH = 2**32 - MAX_TRAINING_ROWS

#: streams of one run: the environments it trains on, the expert episodes behaviour cloning
#: fits to (train.py --bc-episodes), the probe episodes that size a reward scale (agents.training.marl)
ENVS, BEHAVIOUR_CLONING, REWARD_PROBE = 0, 1, 2


def training_seed(seed: int, stream: int = ENVS) -> int:
    """The environment seed of a training run with seed ``seed`` (``stream``: which of its uses).

    Deterministic in ``(seed, stream)``; in ``[TRAINING_SEED_LOW, TRAINING_SEED_HIGH)``, so
    disjoint from every benchmark and evaluation seed (module docs). Raises
    :class:`~mrenvs.core.validation.SeedError` for a seed that is not a non-negative integer.
    """
    base = check_seed(seed, "training seed")
    if base is None:
        raise ValueError("a training run needs an integer seed, got None")
    word = np.random.SeedSequence(base, spawn_key=(TRAINING_KEY, int(stream))).generate_state(1, np.uint32)[0]
    return TRAINING_SEED_LOW + int(word) % (TRAINING_SEED_HIGH - TRAINING_SEED_LOW)


def is_training_seed(seed: int) -> bool:
    """Whether ``seed`` lies in the training range (see :func:`training_seed`)."""
    return TRAINING_SEED_LOW <= int(seed) < TRAINING_SEED_HIGH + MAX_TRAINING_ROWS


__all__ = ["BEHAVIOUR_CLONING", "ENVS", "MAX_TRAINING_ROWS", "REWARD_PROBE", "TRAINING_KEY",
           "TRAINING_SEED_HIGH", "TRAINING_SEED_LOW", "is_training_seed", "training_seed"]
