# A small sweep: 2 seeds x 2 learning rates of parameter-shared PPO on target_enclosing.
#   python train.py sweep --config sweeps/example.yaml
backend: sb3
algo: ppo
mode: shared
tasks: [target_enclosing]
seeds: [0, 1]
timesteps: 200000
num_envs: 8
env: {scenario: random}
grid:
  learning_rate: [3.0e-4, 1.0e-4]
eval_episodes: 4
cpus_per_trial: 1
out: runs/sweeps/example
