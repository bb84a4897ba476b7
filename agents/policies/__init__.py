"""Trained policies as the benchmark's batched policies: a policy from its spec
(:mod:`agents.policies.specs`), SB3 checkpoints read without running code from them
(:mod:`agents.policies.sb3_load`, :mod:`agents.policies.sb3_policy`), BenchMARL actors
(:mod:`agents.policies.marl_policy`), the zoo (:mod:`agents.policies.zoo`) and the run
folders' checkpoint format that training writes and these read
(:mod:`agents.policies.checkpoints`, :mod:`agents.policies.env_state`)."""
