# rl-zoo3 hyperparameters of PPO for every mrenvs Gymnasium id (rl-zoo3's format: one entry per
# env id; the entries starting with "_" are shared blocks, merged in with "<<").
#
#   python -m rl_zoo3.train --algo ppo --env mrenvs/TargetEnclosingResidual-v0 --gym-packages mrenvs \
#       --conf-file mrenvs.rl_zoo3.ppo -n 5000
#   python -m rl_zoo3.enjoy --algo ppo --env mrenvs/TargetEnclosingResidual-v0 --gym-packages mrenvs \
#       -f logs --no-render
#
# --conf-file takes the module mrenvs.rl_zoo3.ppo or this file's path (python -m mrenvs.rl_zoo3 ppo
# prints it). The values follow train.py's PPO defaults (agents/training/hyperparams.toml): [64, 64]
# networks, 256-step rollouts, 5 epochs, lr 3e-4. They are a starting point, not a sweep's result:
# * residual ids (the action corrects the expert's, mrenvs.faces.residual): the policy starts at the
#   expert, so it explores with small noise (log_std_init = -2, train.py's residual mode);
# * tasks whose normalised torques span large limits explore with smaller noise, as the per-task
#   overrides of agents/training/hyperparams.toml (manipulator_consensus -4, delayed_sync -3, dislodging -2);
# * every id (the residual ones included) trains behind VecNormalize, observations and rewards,
#   as train.py does by default: raw observations mix seconds, metres and velocities up to ~1e4,
#   and returns span orders of magnitude between tasks (dislodging's pursuer learns only so).
# n_timesteps is the budget of a real run; -n overrides it.

_ppo: &ppo
  policy: MlpPolicy
  n_timesteps: !!float 1e6
  n_envs: 4
  n_steps: 256
  batch_size: 256
  n_epochs: 5
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  normalize: "dict(norm_obs=True, norm_reward=True)"
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-0.5)"

_ppo_residual: &ppo_residual
  <<: *ppo
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"

_ppo_manipulator: &ppo_manipulator
  <<: *ppo
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-4.0)"

_ppo_delayed_sync: &ppo_delayed_sync
  <<: *ppo
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-3.0)"

_ppo_pursuer: &ppo_pursuer
  <<: *ppo
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"

mrenvs/TargetEnclosing-v0: *ppo
mrenvs/TargetEnclosingEgo-v0: *ppo
mrenvs/TargetEnclosingResidual-v0: *ppo_residual
mrenvs/TargetEnclosingEgoResidual-v0: *ppo_residual

mrenvs/LeaderFollowing-v0: *ppo
mrenvs/LeaderFollowingEgo-v0: *ppo
mrenvs/LeaderFollowingResidual-v0: *ppo_residual
mrenvs/LeaderFollowingEgoResidual-v0: *ppo_residual

mrenvs/ManipulatorConsensus-v0: *ppo_manipulator
mrenvs/ManipulatorConsensus-v1: *ppo_manipulator
mrenvs/ManipulatorConsensusEgo-v0: *ppo_manipulator
mrenvs/ManipulatorConsensusEgo-v1: *ppo_manipulator
mrenvs/ManipulatorConsensusResidual-v0: *ppo_residual
mrenvs/ManipulatorConsensusResidual-v1: *ppo_residual
mrenvs/ManipulatorConsensusEgoResidual-v0: *ppo_residual
mrenvs/ManipulatorConsensusEgoResidual-v1: *ppo_residual

mrenvs/DelayedSync-v0: *ppo_delayed_sync
mrenvs/DelayedSync-v1: *ppo_delayed_sync
mrenvs/DelayedSyncEgo-v0: *ppo_delayed_sync
mrenvs/DelayedSyncEgo-v1: *ppo_delayed_sync
mrenvs/DelayedSyncResidual-v0: *ppo_residual
mrenvs/DelayedSyncResidual-v1: *ppo_residual
mrenvs/DelayedSyncEgoResidual-v0: *ppo_residual
mrenvs/DelayedSyncEgoResidual-v1: *ppo_residual

mrenvs/Dislodging-v0: *ppo_pursuer
mrenvs/Dislodging-v1: *ppo_pursuer
mrenvs/DislodgingEgo-v0: *ppo_pursuer
mrenvs/DislodgingEgo-v1: *ppo_pursuer
# the enemy commands bounded velocities (not torques): the default exploration
mrenvs/DislodgingEnemyEgo-v0: *ppo
mrenvs/DislodgingEnemyEgo-v1: *ppo
mrenvs/DislodgingResidual-v0: *ppo_residual
mrenvs/DislodgingResidual-v1: *ppo_residual
mrenvs/DislodgingEnemyEgoResidual-v0: *ppo_residual
mrenvs/DislodgingEnemyEgoResidual-v1: *ppo_residual
