# rl-zoo3 hyperparameters of SAC for every mrenvs Gymnasium id (rl-zoo3's format: one entry per
# env id; the entries starting with "_" are shared blocks).
#
#   python -m rl_zoo3.train --algo sac --env mrenvs/LeaderFollowingResidual-v0 --gym-packages mrenvs \
#       --conf-file mrenvs.rl_zoo3.sac -n 5000
#
# The values are train.py's SAC defaults (agents/training/hyperparams.toml): [64, 64] networks, a 200k
# replay buffer, batches of 256, 2000 warm-up steps, tau 0.01. They are a starting point, not a
# sweep's result; n_timesteps is the budget of a real run (-n overrides it). Every id (the residual
# ones included) trains behind VecNormalize, observations and rewards, as train.py does by default.

_sac: &sac
  policy: MlpPolicy
  n_timesteps: !!float 1e6
  learning_rate: !!float 3e-4
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.99
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  normalize: "dict(norm_obs=True, norm_reward=True)"
  policy_kwargs: "dict(net_arch=[64, 64])"

mrenvs/TargetEnclosing-v0: *sac
mrenvs/TargetEnclosingEgo-v0: *sac
mrenvs/TargetEnclosingResidual-v0: *sac
mrenvs/TargetEnclosingEgoResidual-v0: *sac

mrenvs/LeaderFollowing-v0: *sac
mrenvs/LeaderFollowingEgo-v0: *sac
mrenvs/LeaderFollowingResidual-v0: *sac
mrenvs/LeaderFollowingEgoResidual-v0: *sac

mrenvs/ManipulatorConsensus-v0: *sac
mrenvs/ManipulatorConsensus-v1: *sac
mrenvs/ManipulatorConsensusEgo-v0: *sac
mrenvs/ManipulatorConsensusEgo-v1: *sac
mrenvs/ManipulatorConsensusResidual-v0: *sac
mrenvs/ManipulatorConsensusResidual-v1: *sac
mrenvs/ManipulatorConsensusEgoResidual-v0: *sac
mrenvs/ManipulatorConsensusEgoResidual-v1: *sac

mrenvs/DelayedSync-v0: *sac
mrenvs/DelayedSync-v1: *sac
mrenvs/DelayedSyncEgo-v0: *sac
mrenvs/DelayedSyncEgo-v1: *sac
mrenvs/DelayedSyncResidual-v0: *sac
mrenvs/DelayedSyncResidual-v1: *sac
mrenvs/DelayedSyncEgoResidual-v0: *sac
mrenvs/DelayedSyncEgoResidual-v1: *sac

mrenvs/Dislodging-v0: *sac
mrenvs/Dislodging-v1: *sac
mrenvs/DislodgingEgo-v0: *sac
mrenvs/DislodgingEgo-v1: *sac
mrenvs/DislodgingEnemyEgo-v0: *sac
mrenvs/DislodgingEnemyEgo-v1: *sac
mrenvs/DislodgingResidual-v0: *sac
mrenvs/DislodgingResidual-v1: *sac
mrenvs/DislodgingEnemyEgoResidual-v0: *sac
mrenvs/DislodgingEnemyEgoResidual-v1: *sac
