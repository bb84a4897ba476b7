"""Learning agents on stable-baselines3 (the ``rl`` extra): vec-env adapters and trainers."""
