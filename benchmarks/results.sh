#!/usr/bin/env bash
# Regenerates docs/RESULTS.md.
#   bash benchmarks/results.sh --from-zoo [TASK ...]   tables and plots from the trained policies in zoo/
#                                                      (no training; minutes), then docs/RESULTS.md
#   bash benchmarks/results.sh [TASK ...]              train SEEDS seeds of every learned method (two runs
#                                                      at a time, each capped at 20 minutes of wall-clock,
#                                                      OMP_NUM_THREADS=1), export each into zoo/, then as
#                                                      --from-zoo (default: every task); with the marl
#                                                      extra also BenchMARL's MAPPO and IPPO (agents.training.marl,
#                                                      8 minutes each; MARL=0 skips them)
# SEEDS (default 5) sets the seeds 0..SEEDS-1; JOBS (default 2) the concurrent trainings
# (and the tasks --from-zoo regenerates at a time).
set -euo pipefail
cd "$(dirname "$0")/.."
# The tables are written without NumPy's AVX-512 kernels: their transcendental functions round
# differently from the AVX2 and SSE ones, and the event-triggered and failure-terminated tasks
# amplify a last-bit difference into a different episode, so tables written with them would not
# reproduce on a CPU without AVX-512 (tests/test_zoo.py regenerates them the same way).
export NPY_DISABLE_CPU_FEATURES="${NPY_DISABLE_CPU_FEATURES-AVX512_ICL AVX512_SPR X86_V4}"
JOBS=${JOBS:-2}
from_zoo=0
if [ "${1:-}" = "--from-zoo" ]; then from_zoo=1; shift; fi
tasks=("$@")
if [ $from_zoo = 1 ]; then
  if [ ${#tasks[@]} -gt 0 ]; then
    python -m agents.evaluation.benchmark --from-zoo --jobs "$JOBS" --tasks "$(IFS=,; echo "${tasks[*]}")"
  else
    python -m agents.evaluation.benchmark --from-zoo --jobs "$JOBS"
  fi
  python -m agents.reporting.results_doc
  exit 0
fi
[ ${#tasks[@]} -gt 0 ] || tasks=($(python -c "import mrenvs; print(' '.join(mrenvs.TASKS))"))
SEEDS=${SEEDS:-5}
declare -A STEPS_SHARED=([target_enclosing]=1000000 [leader_following]=1000000
                         [manipulator_consensus]=1500000 [dislodging]=3000000 [delayed_sync]=600000)
declare -A STEPS_RESIDUAL=([target_enclosing]=300000 [leader_following]=300000
                           [manipulator_consensus]=500000 [dislodging]=300000 [delayed_sync]=300000)
# RecurrentPPO (sb3-contrib, an LSTM policy) costs about three times PPO per step on this machine:
# fewer steps, at most about the wall-clock of the task's shared-PPO run (target_enclosing: 300k
# steps in ~6 minutes vs PPO's 1M in ~8; manipulator_consensus: 200k in 235-307 s vs PPO's 1.5M in
# 802-828 s; dislodging: 500k in 316-357 s vs PPO's 3M in 569-611 s; two trainings at a time)
# delayed_sync: one step at its 10 ms training period is 10 RK4 steps of four arms, ~800 steps/s
# per process here with two trainings at a time, so 1.5M steps (the earlier single-seed run, whose
# best checkpoint was at 150k) would pass the 20-minute cap: 600k for shared PPO, 300k for the
# residual (its best was at 50k of 500k), 200k for RecurrentPPO (~3x PPO's cost per step)
declare -A STEPS_RECURRENT=([target_enclosing]=300000 [leader_following]=300000
                            [manipulator_consensus]=200000 [dislodging]=500000 [delayed_sync]=200000)
# Extra flags of the from-scratch runs (shared PPO and RecurrentPPO), where the defaults did not
# learn within the budget: manipulator_consensus trains in a 500 N m box at 10 ms (the policy's
# actions are rescaled to the same torques in the benchmark's 2000 N m box at 1 ms); delayed_sync
# trains at a 10 ms control period (evaluated at 1 ms); dislodging trains in a 400 N m channel box
# (the steady torques are ~130 N m; the default box is 2000) behind VecNormalize (its observation
# mixes seconds, metres and N m).
# The committed rows were trained at the earlier batch (8 envs, rollouts of 256 steps, minibatches
# of 1024 rows; MAPPO/IPPO 6000 frames from 60 envs in minibatches of 1000, evaluated every 60,000
# frames): pinned here so this script reproduces them; train.py's and agents.training.marl's defaults are now
# the batched ones (python -m benchmarks.training_throughput measures them)
EARLIER_BATCH="--num-envs 8 --hp n_steps=256 --hp batch_size=1024"
EARLIER_MARL_BATCH="--hp on_policy_collected_frames_per_batch=6000 --hp on_policy_n_envs_per_worker=60 --hp on_policy_minibatch_size=1000 --eval-every 60000"
declare -A EXTRA_SCRATCH=([manipulator_consensus]="--env torque_limit=500 --env action_repeat=10 --hp policy_kwargs={\"net_arch\":[64,64],\"log_std_init\":-3.0}"
                          [delayed_sync]="--env action_repeat=10"
                          [dislodging]="--env channel_bound=400 --normalize-obs")
mkdir -p runs
jobs_file=runs/results_jobs.txt
: > "$jobs_file"
for task in "${tasks[@]}"; do
  for method in ppo_shared ppo_residual recurrent_ppo_shared; do
    case $method in
      ppo_shared) algo=ppo; mode=shared; steps=${STEPS_SHARED[$task]}; extra=${EXTRA_SCRATCH[$task]:-};;
      ppo_residual) algo=ppo; mode=residual; steps=${STEPS_RESIDUAL[$task]}; extra="";;
      recurrent_ppo_shared) algo=recurrent_ppo; mode=shared; steps=${STEPS_RECURRENT[$task]}
                            extra=${EXTRA_SCRATCH[$task]:-};;
    esac
    # the recurrent runs take a manipulator policy_kwargs without the LSTM keys: drop that override
    [ "$algo" = recurrent_ppo ] && extra=${extra//--hp policy_kwargs=*/}
    for seed in $(seq 0 $((SEEDS - 1))); do
      run=runs/${task}_${method}_s${seed}
      echo "rm -rf $run; OMP_NUM_THREADS=1 timeout 1200 python train.py --task $task --algo $algo --mode $mode" \
           "--timesteps $steps --seed $seed --eval-every $((steps / 10)) --checkpoint-every $((steps / 10))" \
           "--out $run $EARLIER_BATCH $extra > $run.log 2>&1 || echo '$run: exit status '\$?' (124: the 20-minute cap;" \
           "the last checkpoint is kept)'; python -m agents.policies.zoo export $run" >> "$jobs_file"
    done
  done
done
# The MARL rows: BenchMARL's MAPPO and IPPO (parameter sharing) through agents.training.marl, each run
# stopped by an 8-minute wall-clock budget (timeout 600: BenchMARL's setup and the closing
# evaluation stay inside 10 minutes), the same seeds; MARL=0 skips them, as does a missing marl extra.
# Their per-task flags are the from-scratch SB3 runs' env settings (above; agents.training.marl has no
# observation normalisation) and, on manipulator_consensus, an initial action scale of 0.05 (the
# TanhNormal's biased softplus: SB3's log_std_init -3 there), where BenchMARL's 1.0 swings 500 N m.
declare -A EXTRA_MARL=([manipulator_consensus]="--env torque_limit=500 --env action_repeat=10 --hp scale_mapping=biased_softplus_0.05"
                       [delayed_sync]="--env action_repeat=10"
                       [dislodging]="--env channel_bound=400")
if [ "${MARL:-1}" = 1 ] && python -c "import benchmarl, torchrl" 2>/dev/null; then
  for task in "${tasks[@]}"; do
    for method in mappo_shared ippo_shared; do
      algo=${method%_shared}
      for seed in $(seq 0 $((SEEDS - 1))); do
        run=runs/${task}_${method}_s${seed}
        echo "rm -rf $run; OMP_NUM_THREADS=1 timeout 600 python -m agents.training.marl train --task $task --algo $algo" \
             "--seed $seed --minutes 8 --out $run $EARLIER_MARL_BATCH ${EXTRA_MARL[$task]:-} > $run.log 2>&1 || echo '$run: exit status '\$?' (124:" \
             "killed at 10 minutes)'; python -m agents.policies.zoo export $run" >> "$jobs_file"
      done
    done
  done
elif [ "${MARL:-1}" = 1 ]; then
  echo "skipping the MARL rows: torchrl and benchmarl do not import (the marl extra, see the README)"
fi
# two trainings at a time, each its own shell line of the jobs file
tr '\n' '\0' < "$jobs_file" | xargs -0 -P "$JOBS" -I{} bash -c {}
args=()
for task in "${tasks[@]}"; do args+=("$task"); done
bash "$0" --from-zoo "${args[@]}"
