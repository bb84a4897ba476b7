"""BenchMARL actors as the benchmark's batched policies, rebuilt with plain torch (no BenchMARL).

The continuous actor of BenchMARL's MAPPO, IPPO and MASAC with parameter sharing
(``ExperimentConfig.share_policy_params``, the default) is one torchrl ``MLP`` applied to
every agent's own observation (``MultiAgentMLP(share_params=True, centralised=False)``). Its
output, the "logits" of width ``2 * act_dim``, is split by tensordict's ``NormalParamExtractor``
into ``loc, scale = logits.chunk(2, -1)``, and the action is drawn from

* ``TanhNormal(loc, scale, low=-1, high=1)`` (``use_tanh_normal: True``, BenchMARL's default):
  evaluated deterministically (``ExplorationType.DETERMINISTIC``, BenchMARL's
  ``evaluation_deterministic_actions``) the action is its ``deterministic_sample``, the base
  Normal's mean pushed through the distribution's transforms: torchrl's ``SafeTanhTransform``,
  ``clamp(tanh(loc), -(1 - eps), 1 - eps)`` with ``eps = torch.finfo(float32).resolution``
  (1e-6); the spec's bounds are exactly [-1, 1], so no affine map follows;
* ``IndependentNormal(loc, scale)`` (``use_tanh_normal: False``): the mean ``loc``, unbounded
  (the env saturates it at [-1, 1], as every mrenvs face does).

So a trained actor is the ``nn.Sequential`` ``Linear, act, Linear, act, ..., Linear`` of the
torchrl MLP (same layer indices, so the saved ``state_dict`` keys are ``"0.weight"``,
``"0.bias"``, ``"2.weight"``, ...), the first ``act_dim`` outputs, and the squashing above.
:func:`actor_state_dict` takes those weights out of a BenchMARL experiment; :func:`build_actor`
and :class:`MarlBatchPolicy` act with them in the benchmark (``tests/test_marl_zoo.py`` checks
the actions against BenchMARL's own actor, to 1e-6).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

#: the activations a rebuilt actor may use (BenchMARL's ``activation_class``, by class name)
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Softplus", "Mish")
#: the distribution heads of BenchMARL's continuous actors (``use_tanh_normal`` True / False)
SQUASHES = ("tanh", "none")


def actor_state_dict(experiment: Any, group: str = "agents") -> dict[str, Any]:
    """The weights of ``group``'s shared actor MLP in a BenchMARL experiment, as the state dict
    of :func:`build_actor`'s ``nn.Sequential`` (detached copies, no optimizer state).

    Raises ``ValueError`` for an actor this module cannot rebuild (not a BenchMARL ``Mlp``,
    parameters not shared between agents).
    """
    from benchmarl.models.mlp import Mlp

    policy = experiment.algorithm.get_policy_for_loss(group)
    mlps = [m for m in policy.modules() if isinstance(m, Mlp)]
    if len(mlps) != 1:
        raise ValueError(f"expected one BenchMARL Mlp in the {group!r} actor, found {len(mlps)} "
                         f"(model: {type(experiment.model_config).__name__})")
    net = mlps[0].mlp
    if not getattr(net, "share_params", False):
        raise ValueError("the actor does not share its parameters between agents "
                         "(share_policy_params: False); only shared actors are exported")
    prefix = "params."
    state = {}
    for key, value in net.state_dict().items():
        # the TensorDictParams' own bookkeeping entries (__batch_size, __device) are no weights
        if key.startswith(prefix) and not key.split(".")[-1].startswith("__"):
            state[key[len(prefix):]] = value.detach().clone()
    if not state:
        raise ValueError("the actor MLP has no parameters under 'params.'")
    return state


def model_record(model_config: Any) -> dict[str, Any]:
    """The JSON-able fields of a BenchMARL ``MlpConfig`` that :func:`build_actor` needs."""
    for key in ("norm_class", "activation_kwargs"):
        if getattr(model_config, key, None):
            raise ValueError(f"MlpConfig.{key}={getattr(model_config, key)!r}: a rebuilt actor has "
                             "plain Linear and activation layers only")
    layer = getattr(model_config, "layer_class", None)
    if layer is not None and layer.__name__ != "Linear":
        raise ValueError(f"MlpConfig.layer_class={layer.__name__}: a rebuilt actor has Linear layers only")
    activation = model_config.activation_class.__name__
    if activation not in ACTIVATIONS:
        raise ValueError(f"MlpConfig.activation_class={activation}: one of {', '.join(ACTIVATIONS)} expected")
    cells = model_config.num_cells
    cells = [int(cells)] if isinstance(cells, int) else [int(c) for c in cells]
    return {"name": "mlp", "num_cells": cells, "layer_class": "Linear", "activation_class": activation}


def build_actor(model: dict[str, Any], in_features: int, out_features: int) -> Any:
    """The ``nn.Sequential`` of torchrl's ``MLP(in_features, out_features, num_cells,
    activation_class)``: Linear and activation layers alternating, no activation after the last."""
    import torch

    activation = model.get("activation_class")
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation_class {activation!r}: one of {', '.join(ACTIVATIONS)} expected")
    if model.get("layer_class", "Linear") != "Linear":
        raise ValueError(f"layer_class {model['layer_class']!r}: only Linear layers are rebuilt")
    layers: list[Any] = []
    width = int(in_features)
    for cells in model["num_cells"]:
        layers += [torch.nn.Linear(width, int(cells)), getattr(torch.nn, activation)()]
        width = int(cells)
    layers.append(torch.nn.Linear(width, int(out_features)))
    return torch.nn.Sequential(*layers)


@dataclasses.dataclass(frozen=True)
class MarlObsNorm:
    """A frozen copy of a run's observation normaliser (TorchRL's running statistics,
    :class:`mrenvs.integrations.torchrl.RunningObservationNorm`): the actor acts on
    ``(observation - loc) / scale``, both float32 ``(n_agents, obs_dim)``, computed as the
    transform computes it (float32, subtract then divide), so the rebuilt actor sees the inputs
    BenchMARL's actor saw."""

    loc: np.ndarray
    scale: np.ndarray

    def __call__(self, obs: Any) -> Any:
        import torch

        return (obs - torch.as_tensor(self.loc)) / torch.as_tensor(self.scale)

    @staticmethod
    def path_for(checkpoint: Path) -> Path:
        """Where the statistics of ``checkpoint`` (``best.pt``, ``policy.pt``) are kept."""
        return Path(checkpoint).with_suffix(".obs_norm.npz")

    def save(self, checkpoint: Path) -> None:
        """Write the statistics beside ``checkpoint`` (plain arrays, atomically)."""
        from .checkpoints import atomic_path

        with atomic_path(self.path_for(checkpoint)) as tmp, open(tmp, "wb") as f:
            np.savez(f, loc=self.loc, scale=self.scale)

    @classmethod
    def load(cls, checkpoint: Path) -> MarlObsNorm | None:
        """The statistics saved beside ``checkpoint``; None for a run without normalisation.

        Read as plain arrays (``allow_pickle=False``: a zoo entry is untrusted input);
        ``ValueError`` naming the file unless ``loc`` and ``scale`` are finite float arrays of
        one shape ``(n_agents, obs_dim)`` with ``scale > 0``.
        """
        path = cls.path_for(checkpoint)
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as f:
                loc, scale = np.asarray(f["loc"]), np.asarray(f["scale"])
        except (KeyError, ValueError, OSError, EOFError) as exc:
            raise ValueError(f"{path}: not observation-normaliser statistics ({exc})") from None
        for name, value in (("loc", loc), ("scale", scale)):
            if value.dtype.kind != "f" or value.ndim != 2 or not np.all(np.isfinite(value)):
                raise ValueError(f"{path}: {name} must be a finite float array (n_agents, obs_dim), got "
                                 f"dtype {value.dtype}, shape {value.shape}")
        if scale.shape != loc.shape or np.any(scale <= 0):
            raise ValueError(f"{path}: scale must have loc's shape {loc.shape} and be > 0")
        return cls(loc.astype(np.float32), scale.astype(np.float32))


class MarlBatchPolicy:
    """A rebuilt BenchMARL actor acting on batched observations (``act(obs (E, N, obs_dim)) ->
    (E, N, act_dim)`` in [-1, 1]), deterministically as BenchMARL evaluates it (module docs).

    ``trained_act_high`` is the physical action bound the actor was trained in: in a task
    configured with another bound the normalised output is rescaled so it commands the same
    physical actions (as :class:`agents.policies.sb3_policy.LearnedBatchPolicy` does for SB3 policies).
    ``obs_norm``: the run's observation statistics, applied before the actor (None: raw
    observations, a run trained without normalisation).
    """

    def __init__(self, net: Any, public: Any, num_envs: int, squash: str = "tanh", name: str = "marl",
                 trained_act_high: Any = None, obs_norm: MarlObsNorm | None = None) -> None:
        if squash not in SQUASHES:
            raise ValueError(f"squash must be one of {SQUASHES}, got {squash!r}")
        self.net, self.squash, self.name = net.eval(), squash, name
        self.source: str | None = None  # the zoo folder and step it was loaded from
        self.act_dim = int(public.act_high.shape[0])
        self.shape = (num_envs, len(public.agents), self.act_dim)
        first = next(net.parameters())
        if first.shape[1] != public.obs_dim:
            raise ValueError(f"the actor reads {first.shape[1]} observation features, "
                             f"{public.task} has {public.obs_dim}")
        if obs_norm is not None and obs_norm.loc.shape != (len(public.agents), public.obs_dim):
            raise ValueError(f"{name}: the observation statistics are for {obs_norm.loc.shape[0]} agents x "
                             f"{obs_norm.loc.shape[1]} values, {public.task} here has "
                             f"{len(public.agents)} x {public.obs_dim}")
        self.obs_norm = obs_norm
        self.rescale = None
        if trained_act_high is not None:
            ratio = np.asarray(trained_act_high, float) / public.act_high
            if not np.allclose(ratio, 1.0):
                self.rescale = ratio

    def act(self, obs: np.ndarray) -> np.ndarray:
        import torch

        # float32, as the TorchRL env delivers its observations to the actor
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        if self.obs_norm is not None:
            x = self.obs_norm(x)
        with torch.no_grad():
            loc = self.net(x)[..., :self.act_dim]
            if self.squash == "tanh":  # torchrl's SafeTanhTransform: tanh, clamped off +-1
                lim = 1.0 - torch.finfo(loc.dtype).resolution
                loc = loc.tanh().clamp(-lim, lim)
        action = loc.numpy().astype(np.float64)
        return action * self.rescale if self.rescale is not None else action


def policy_from_state(state: dict[str, Any], cfg: dict[str, Any], public: Any, num_envs: int,
                      name: str = "marl", obs_norm: MarlObsNorm | None = None) -> MarlBatchPolicy:
    """A :class:`MarlBatchPolicy` from actor weights (and the observation statistics they were
    trained behind) and an ``agents.training.marl`` run's ``config.json``."""
    weight = state["0.weight"]
    outputs = state[max(state, key=lambda k: int(k.split(".")[0]))].shape[0]
    net = build_actor(cfg["model"], weight.shape[1], outputs)
    net.load_state_dict(state)
    squash = "tanh" if cfg["algo_kwargs"].get("use_tanh_normal", True) else "none"
    return MarlBatchPolicy(net, public, num_envs, squash, name, cfg.get("act_high"), obs_norm)


def load_policy(folder: Path, cfg: dict[str, Any], public: Any, num_envs: int, name: str) -> MarlBatchPolicy:
    """The zoo seed folder's ``policy.pt`` (an ``agents.training.marl`` run's actor) as a batched policy,
    behind the observation statistics of ``policy.obs_norm.npz`` where the run normalised."""
    import torch

    path = Path(folder) / "policy.pt"
    state = torch.load(path, map_location="cpu", weights_only=True)
    norm = MarlObsNorm.load(path)
    if norm is None and cfg.get("normalization", {}).get("observations"):
        missing = MarlObsNorm.path_for(path).name
        raise ValueError(f"{folder}: the run normalised its observations but {missing} is missing")
    return policy_from_state(state, cfg, public, num_envs, name, norm)
