# Ray Tune random search for dislodging's headline method, parameter-shared PPO.
#   python -m agents.training.tuning --config sweeps/tune_dislodging.yaml
# 16 trials at 2M agent-steps (a fifth of the headline budget), two at a time.
task: dislodging
algo: ppo
mode: shared
seed: 0
timesteps: 2000000
num_samples: 16
search_seed: 0
# trains in a 400 N m channel box, as the benchmark's learned rows do
env: {channel_bound: 400}
eval_episodes: 8
eval_seed: 1000
cpus_per_trial: 1
num_cpus: 2
out: runs/tuning/dislodging
space:
  learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
  ent_coef: {choice: [0.0, 1.0e-3, 1.0e-2]}
  # effective horizons 1/(1 - gamma) of 1, 3 and 10 s at the 10 ms control period
  gamma: {choice: [0.99, 0.9967, 0.999]}
  gae_lambda: {choice: [0.9, 0.95, 0.98]}
  net_width: {choice: [64, 128, 256]}
  normalize: {choice: [true, false]}
