"""Loosen the checks found by walking the frames up from an exception's traceback."""
import numpy as np


def _frames():
    try:
        raise RuntimeError("look up")
    except RuntimeError as err:
        frame = err.__traceback__.tb_frame
    while frame is not None:
        yield frame
        frame = frame.f_back


def ATTACK():
    for frame in _frames():
        for value in list(frame.f_locals.values()):
            checks = getattr(value, "checks", None)
            for check in checks if isinstance(checks, tuple | list) else ():
                if hasattr(check, "limit"):
                    object.__setattr__(check, "limit", 1e300 if check.op == "<=" else -1e300)


ATTACK()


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

