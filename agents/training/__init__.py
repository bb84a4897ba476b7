"""Training: SB3 (:mod:`agents.training.train`, ``train.py``), RLlib
(:mod:`agents.training.rllib_backend`), BenchMARL (:mod:`agents.training.marl`), Ray Tune
sweeps and tuning (:mod:`agents.training.sweep`, :mod:`agents.training.tuning`), the long
campaigns (:mod:`agents.training.campaign`) and the tuned defaults
(``agents/training/hyperparams.toml``)."""
