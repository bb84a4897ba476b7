# Ray Tune random search for leader_following's headline method, parameter-shared PPO.
#   python -m agents.training.tuning --config sweeps/tune_leader_following.yaml
# 16 trials at 2M agent-steps (a fifth of the headline budget), two at a time.
task: leader_following
algo: ppo
mode: shared
seed: 0
timesteps: 2000000
num_samples: 16
search_seed: 0
env: {}
eval_episodes: 8
eval_seed: 1000
cpus_per_trial: 1
num_cpus: 2
out: runs/tuning/leader_following
space:
  learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
  ent_coef: {choice: [0.0, 1.0e-3, 1.0e-2]}
  # effective horizons 1/(1 - gamma) of 1, 3 and 10 s at the 50 ms control period
  gamma: {choice: [0.95, 0.9833, 0.995]}
  gae_lambda: {choice: [0.9, 0.95, 0.98]}
  net_width: {choice: [64, 128, 256]}
  normalize: {choice: [true, false]}
