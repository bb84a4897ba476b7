"""Learned policies (SB3 checkpoints) as batched policies for the benchmark and evaluation.

A run folder written by ``train.py`` holds ``config.json`` (task, algorithm, mode,
residual settings), ``checkpoints/latest.zip`` and ``checkpoints/best.zip`` (best
on the evaluation seeds; used by default, a ``.zip`` path picks another); ``load_batch_policy("ppo:runs/X",
public, num_envs)`` turns it into ``act(obs (E, N, obs_dim)) -> (E, N, act_dim)``.
A run trained with ``--normalize-obs`` keeps the observation statistics beside each
checkpoint (``step_N.obs_norm.npz``); the loaded policy normalises with them.

Inference: an actor-critic policy with a diagonal Gaussian (PPO's and RecurrentPPO's
``MlpPolicy``/``MlpLstmPolicy``) acts through :func:`actor_mean`, the same modules SB3's
``predict(deterministic=True)`` calls (features, LSTM, actor MLP, ``action_net``, the clip to
the action box) without its per-call bookkeeping (training-mode switch over every module, the
observation checks, the Gaussian built only to read its mean, the LSTM state round trip through
NumPy): the same actions, bit for bit (tests/test_stress.py), in about half the time. Any other
policy (SAC's squashed Gaussian, gSDE) goes through ``predict``. Torch's thread count is the
caller's: the benchmark and the stress suite set one thread, which on a loaded machine matters
far more than the rest (a 48-row batch: ~13 ms a call with two threads competing with other
jobs, ~0.3 ms with one).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from mrenvs.sb3 import compose_actions, rows_from_batch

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
        """The statistics saved with ``checkpoint``; None for a run without normalisation.

        The file is read as plain arrays (``allow_pickle=False``: a zoo entry is untrusted input
        and never executes code); ``ValueError`` naming the file when it does not hold finite
        ``mean``/``var`` vectors of one length (``var >= 0``) and a positive ``clip`` and
        ``epsilon``.
        """
        path = cls.path_for(checkpoint)
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as f:
                fields = {k: np.asarray(f[k]) for k in ("mean", "var", "clip", "epsilon")}
        except (KeyError, ValueError, OSError, EOFError) as exc:
            raise ValueError(f"{path}: not observation-normaliser statistics ({exc})") from None
        mean, var, clip, eps = (fields[k] for k in ("mean", "var", "clip", "epsilon"))
        for name, value in fields.items():
            if value.dtype.kind != "f" or not np.all(np.isfinite(value)):
                raise ValueError(f"{path}: {name} must hold finite floats, got dtype {value.dtype}")
        if mean.ndim != 1 or var.shape != mean.shape or np.any(var < 0):
            raise ValueError(f"{path}: mean and var must be vectors of one length, var >= 0 "
                             f"(shapes {mean.shape}, {var.shape})")
        if clip.shape != () or eps.shape != () or clip <= 0 or eps <= 0:
            raise ValueError(f"{path}: clip and epsilon must be numbers > 0")
        return cls(mean.astype(np.float64), var.astype(np.float64), float(clip), float(eps))

    def check_width(self, width: int, what: str) -> ObsNormalizer:
        """Itself, or ``ValueError`` when its statistics do not cover ``width`` observation values."""
        if self.mean.shape != (int(width),):
            raise ValueError(f"{what}: the observation statistics have {self.mean.shape[0]} values, "
                             f"the policy reads {width}")
        return self


def has_actor_mean(policy: Any) -> bool:
    """Whether ``policy``'s deterministic action is its actor's Gaussian mean, clipped to the
    action box (what :func:`actor_mean` computes): an SB3 ``ActorCriticPolicy`` (RecurrentPPO's
    included) with a plain diagonal Gaussian, no squashing, Box observations and actions."""
    try:
        from gymnasium import spaces
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.policies import ActorCriticPolicy
    except ImportError:
        return False
    return (isinstance(policy, ActorCriticPolicy) and type(policy.action_dist) is DiagGaussianDistribution
            and not policy.squash_output and isinstance(policy.action_space, spaces.Box)
            and isinstance(policy.observation_space, spaces.Box))


def _forward(module: Any, x: Any) -> Any:
    """``module(x)`` for the modules of SB3's MLP policies, calling what their ``forward`` calls
    (``F.linear``, ``torch.tanh``, ...) without ``nn.Module.__call__``'s hook machinery, which is
    most of a small network's time; any other module is called as it is."""
    import torch as th
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if isinstance(module, th.nn.Sequential):
        for m in module:
            x = _forward(m, x)
        return x
    if isinstance(module, th.nn.Linear):
        return th.nn.functional.linear(x, module.weight, module.bias)
    if isinstance(module, FlattenExtractor):
        return _forward(module.flatten, x)
    if isinstance(module, th.nn.Flatten):
        return x.flatten(module.start_dim, module.end_dim)
    direct = {th.nn.Tanh: th.tanh, th.nn.ReLU: th.relu, th.nn.Identity: lambda v: v}.get(type(module))
    return module(x) if direct is None else direct(x)


def _lstm(lstm: Any, features: Any, state: tuple[Any, Any], starts: Any) -> tuple[Any, tuple[Any, Any]]:
    """RecurrentPPO's ``_process_sequence`` for one step of ``n`` sequences (what a rollout
    feeds it): ``(1, n, in)`` through ``lstm``, the state of the rows in ``starts`` zeroed first,
    by the ``torch.lstm`` call ``nn.LSTM.forward`` makes, without its argument checks."""
    import torch as th

    sequence = features.reshape((len(features), -1, lstm.input_size)).swapaxes(0, 1)
    if not th.all(starts == 0.0):  # the masked branch of _process_sequence
        keep = (1.0 - starts).view(1, len(features), 1)
        state = (keep * state[0], keep * state[1])
    out, h, c = th.lstm(sequence, state, lstm._flat_weights, lstm.bias, lstm.num_layers, lstm.dropout,
                        lstm.training, lstm.bidirectional, lstm.batch_first)
    return th.flatten(out.transpose(0, 1), start_dim=0, end_dim=1), (h, c)


def actor_mean(policy: Any, rows: np.ndarray, state: Any = None, starts: np.ndarray | None = None
               ) -> tuple[np.ndarray, Any]:
    """SB3's ``policy.predict(rows, state, starts, deterministic=True)`` for a policy where
    :func:`has_actor_mean` holds: ``(actions (rows, act_dim) float32, state)``.

    The same computation: ``preprocess_obs`` (float32), the features extractor, for a recurrent
    policy ``_process_sequence`` through ``lstm_actor`` (:func:`_lstm`; ``state`` the LSTM's
    ``(h, c)``, kept as tensors here, ``None``: zeros; ``starts`` the rows whose episode starts),
    ``forward_actor``, ``action_net`` (the Gaussian's mean is the deterministic action), the clip
    to the action box; each module by what its ``forward`` calls (:func:`_forward`).
    """
    import torch as th
    from stable_baselines3.common.preprocessing import preprocess_obs
    from stable_baselines3.common.torch_layers import MlpExtractor

    if policy.training:  # predict switches every module to eval mode on every call
        policy.set_training_mode(False)
    with th.inference_mode():
        obs = preprocess_obs(th.as_tensor(rows, device=policy.device), policy.observation_space,
                             normalize_images=policy.normalize_images)
        features = _forward(policy.pi_features_extractor, obs)
        if hasattr(policy, "lstm_actor"):
            lstm = policy.lstm_actor
            if state is None:
                zeros = th.zeros((lstm.num_layers, len(rows), lstm.hidden_size), device=policy.device)
                state = (zeros, zeros)
            begin = th.zeros(len(rows)) if starts is None else th.as_tensor(starts, dtype=th.float32)
            features, state = _lstm(lstm, features, state, begin.to(policy.device))
        mlp = policy.mlp_extractor  # SB3's MlpExtractor.forward_actor is its policy_net
        plain = type(mlp).forward_actor is MlpExtractor.forward_actor
        latent = _forward(mlp.policy_net, features) if plain else mlp.forward_actor(features)
        mean = _forward(policy.action_net, latent)
    actions = mean.cpu().numpy().reshape((-1, *policy.action_space.shape))
    return np.clip(actions, policy.action_space.low, policy.action_space.high), state


class LearnedBatchPolicy:
    """An SB3 model in one of the training modes, acting on batched observations."""

    def __init__(self, model: Any, mode: str, public: Any, num_envs: int,
                 residual_scale: float | None = None, name: str = "learned",
                 trained_act_high: Any = None, obs_norm: ObsNormalizer | None = None) -> None:
        self.model, self.mode, self.name = model, mode, name
        self.source: str | None = None  # the checkpoint it was loaded from (set by load_batch_policy)
        space = getattr(getattr(model, "policy", model), "observation_space", None)
        if obs_norm is not None and space is not None:
            obs_norm.check_width(int(np.prod(space.shape)), name)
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
        self.fast = has_actor_mean(getattr(model, "policy", model))  # actor_mean, not predict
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
        if self.fast:  # the live policy (a training run's model changes between calls)
            learner, state = actor_mean(getattr(self.model, "policy", self.model), rows,
                                        self._state, self._starts)
            if self.recurrent:
                self._state, self._starts = state, np.zeros(len(rows), bool)
            return learner
        if not self.recurrent:
            learner, _ = self.model.predict(rows, deterministic=True)
            return learner
        starts = np.zeros(len(rows), bool) if self._starts is None else self._starts
        learner, self._state = self.model.predict(rows, state=self._state, episode_start=starts,
                                                  deterministic=True)
        self._starts = np.zeros(len(rows), bool)
        return learner

    def act(self, obs: np.ndarray, expert: np.ndarray | None = None) -> np.ndarray:
        """Actions ``(E, N, act_dim)`` for ``obs`` ``(E, N, obs_dim)``; ``expert``: the expert's
        actions on ``obs`` where the caller computed them (one expert core for the rows of several
        residual policies, agents/evaluation/stress.py), else this policy's own expert acts."""
        if expert is None and self.expert is not None:
            expert = np.asarray(self.expert.act(obs), np.float64)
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
    from .sb3_load import load_sb3

    model = load_sb3(algo_class(algo), POLICY_NAMES[algo], ckpt, cfg, device="cpu")
    scale = cfg["residual_scale"] if cfg["residual"] else None
    mode = "shared" if cfg["mode"] == "residual" else cfg["mode"]  # residual rows are shared rows
    policy = LearnedBatchPolicy(model, mode, public, num_envs, scale, name=spec,
                                trained_act_high=cfg.get("act_high"), obs_norm=ObsNormalizer.load(ckpt))
    policy.source = f"{ckpt}, step {model.num_timesteps}"
    return policy
