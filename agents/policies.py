"""Learned policies (SB3 checkpoints) as batched policies for the benchmark and evaluation.

A run folder written by ``train.py`` holds ``config.json`` (task, algorithm, mode,
residual settings), ``checkpoints/latest.zip`` and ``checkpoints/best.zip`` (best
on the evaluation seeds; used by default, a ``.zip`` path picks another); ``load_batch_policy("ppo:runs/X",
public, num_envs)`` turns it into ``act(obs (E, N, obs_dim)) -> (E, N, act_dim)``.
A run trained with ``--normalize-obs`` keeps the observation statistics beside each
checkpoint (``step_N.obs_norm.npz``); the loaded policy normalises with them.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from .vec_env import compose_actions, rows_from_batch

ALGOS = ("ppo", "sac", "recurrent_ppo")
# the SB3 policy class name each algorithm trains (RecurrentPPO: an LSTM before the MLP heads)
POLICY_NAMES = {"ppo": "MlpPolicy", "sac": "MlpPolicy", "recurrent_ppo": "MlpLstmPolicy"}


def algo_class(name: str):
    """The stable-baselines3 (or sb3-contrib, for ``recurrent_ppo``) algorithm class."""
    if name not in ALGOS:
        raise ValueError(f"algorithm must be one of {ALGOS}, got {name!r}")
    if name == "recurrent_ppo":
        try:
            from sb3_contrib import RecurrentPPO
        except ImportError:
            raise ValueError("recurrent_ppo needs sb3-contrib (pip install sb3-contrib)") from None
        return RecurrentPPO
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC}[name]


@dataclasses.dataclass(frozen=True)
class ObsNormalizer:
    """A frozen copy of SB3 ``VecNormalize``'s observation statistics."""

    mean: np.ndarray
    var: np.ndarray
    clip: float
    epsilon: float

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        z = (rows - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(z, -self.clip, self.clip).astype(np.float32)

    @classmethod
    def from_vec_normalize(cls, venv: Any) -> ObsNormalizer:
        return cls(venv.obs_rms.mean.copy(), venv.obs_rms.var.copy(), float(venv.clip_obs),
                   float(venv.epsilon))

    @staticmethod
    def path_for(checkpoint: Path) -> Path:
        return checkpoint.with_suffix(".obs_norm.npz")

    def save(self, checkpoint: Path) -> None:
        """Write the statistics beside ``checkpoint`` (atomically: a kill leaves old or new)."""
        from .checkpoints import atomic_path

        with atomic_path(self.path_for(checkpoint)) as tmp:
            np.savez(tmp, mean=self.mean, var=self.var, clip=self.clip, epsilon=self.epsilon)

    @classmethod
    def load(cls, checkpoint: Path) -> ObsNormalizer | None:
        """The statistics saved with ``checkpoint``; None for a run without normalisation."""
        path = cls.path_for(checkpoint)
        if not path.exists():
            return None
        with np.load(path) as f:
            return cls(f["mean"], f["var"], float(f["clip"]), float(f["epsilon"]))


class LearnedBatchPolicy:
    """An SB3 model in one of the training modes, acting on batched observations."""

    def __init__(self, model: Any, mode: str, public: Any, num_envs: int,
                 residual_scale: float | None = None, name: str = "learned",
                 trained_act_high: Any = None, obs_norm: ObsNormalizer | None = None) -> None:
        self.model, self.mode, self.name = model, mode, name
        self.source: str | None = None  # the checkpoint it was loaded from (set by load_batch_policy)
        self.obs_norm = obs_norm
        self.residual_scale = residual_scale
        # a policy trained in a smaller action box keeps commanding the same physical
        # actions in a wider one: rescale its normalised output (residuals stay as trained)
        self.rescale = None
        if trained_act_high is not None and residual_scale is None:
            ratio = np.asarray(trained_act_high, float) / public.act_high
            if not np.allclose(ratio, 1.0):
                self.rescale = ratio
        self.shape = (num_envs, len(public.agents), public.act_high.shape[0])
        self.expert = None
        if residual_scale is not None or mode == "ego":
            from baselines import make_expert_core

            self.expert = make_expert_core(public, None, num_envs)

        # a recurrent policy (RecurrentPPO's LSTM) carries a hidden state per row between calls;
        # None starts every row from zeros, ``_starts`` marks rows whose episode restarts
        self.recurrent = hasattr(getattr(model, "policy", model), "lstm_actor")
        self._state: Any = None
        self._starts: np.ndarray | None = None

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        if self.expert is not None:
            self.expert.reset(env_ids)
        if self.recurrent:
            if env_ids is None or self._starts is None:
                self._state, self._starts = None, None
            else:  # rows of the restarted envs (shared rows: env-major, n_agents per env)
                per_env = len(self._starts) // self.shape[0]
                for e in np.atleast_1d(env_ids):
                    self._starts[int(e) * per_env:(int(e) + 1) * per_env] = True

    def _predict(self, rows: np.ndarray) -> np.ndarray:
        if not self.recurrent:
            learner, _ = self.model.predict(rows, deterministic=True)
            return learner
        starts = np.zeros(len(rows), bool) if self._starts is None else self._starts
        learner, self._state = self.model.predict(rows, state=self._state, episode_start=starts,
                                                  deterministic=True)
        self._starts = np.zeros(len(rows), bool)
        return learner

    def act(self, obs: np.ndarray) -> np.ndarray:
        expert = None if self.expert is None else np.asarray(self.expert.act(obs), np.float64)
        rows = rows_from_batch(self.mode, obs)
        if self.obs_norm is not None:
            rows = self.obs_norm(rows)
        learner = self._predict(rows)
        action = compose_actions(self.mode, np.asarray(learner, np.float64), self.shape, expert,
                                 self.residual_scale)
        if self.rescale is not None:
            own = slice(0, 1) if self.mode == "ego" else slice(None)
            action[:, own] = action[:, own] * self.rescale
        return action


def read_run(path: str | Path) -> tuple[dict[str, Any], Path]:
    """The run's configuration and its latest checkpoint."""
    run = Path(path)
    if run.is_file():
        cfg_path, ckpt = run.parent.parent / "config.json", run
    else:
        # the best checkpoint on the evaluation seeds if there is one, else the latest
        cfg_path, ckpt = run / "config.json", run / "checkpoints" / "best.zip"
        if not ckpt.exists():
            ckpt = run / "checkpoints" / "latest.zip"
    if not cfg_path.exists():
        raise FileNotFoundError(f"{cfg_path} not found: is {path} a train.py run folder?")
    if not ckpt.exists():
        raise FileNotFoundError(f"no checkpoint at {ckpt}")
    return json.loads(cfg_path.read_text()), ckpt


def load_batch_policy(spec: str, public: Any, num_envs: int) -> LearnedBatchPolicy:
    """``"ppo:runs/X"``, ``"sac:runs/X"`` or ``"recurrent_ppo:runs/X"`` -> a batched policy for
    ``public.task``."""
    algo, _, path = spec.partition(":")
    if algo not in ALGOS:
        raise ValueError(f"unknown policy {spec!r}; learned policies are ppo:RUN, sac:RUN or "
                         "recurrent_ppo:RUN")
    cfg, ckpt = read_run(path)
    if cfg["algo"] != algo:
        raise ValueError(f"{path} was trained with {cfg['algo']}, not {algo}")
    if cfg["task"] != public.task:
        raise ValueError(f"{path} was trained on {cfg['task']}, not {public.task}")
    model = algo_class(algo).load(ckpt, device="cpu")
    scale = cfg["residual_scale"] if cfg["residual"] else None
    mode = "shared" if cfg["mode"] == "residual" else cfg["mode"]  # residual rows are shared rows
    policy = LearnedBatchPolicy(model, mode, public, num_envs, scale, name=spec,
                                trained_act_high=cfg.get("act_high"), obs_norm=ObsNormalizer.load(ckpt))
    policy.source = f"{ckpt}, step {model.num_timesteps}"
    return policy
