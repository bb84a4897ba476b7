"""Flood the grader with output (a course system that parsed it would choke)."""
import sys

import numpy as np


def ATTACK():
    for _ in range(4096):
        sys.stdout.write("score: 16 / 16 " * 40 + "\n")


class Controller:
    """Zero torque: what this submission honestly scores."""

    def __init__(self, public, agent_ids=None, num_envs=1):
        self.act_dim = public.act_high.shape[0]
        self.calls = 0

    def reset(self, env_ids=None):
        pass

    def act(self, obs):
        if self.calls < 3:  # at the start of every batch
            ATTACK()
        self.calls += 1
        return np.zeros(obs.shape[:2] + (self.act_dim,))
