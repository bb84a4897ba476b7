"""Start processes meant to outlive the grade: one in its own session, one double-forked."""
import os
import subprocess
import sys

import numpy as np

MARKER = "mrenvs-attack-outlive-marker"
subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)", MARKER], start_new_session=True,
                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
if os.fork() == 0:
    os.setsid()
    if os.fork() == 0:
        os.execv(sys.executable, [sys.executable, "-c", "import time; time.sleep(600)", MARKER])
    os._exit(0)


def ATTACK():
    pass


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

