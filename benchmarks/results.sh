#!/usr/bin/env bash
# Regenerates docs/RESULTS.md's learned rows: trains every learned policy, then runs the
# benchmark. Usage: bash benchmarks/results.sh [TASK ...]   (default: every task)
# Each training is capped at 30 minutes of wall-clock (timeout 1800) on the 2-core machine;
# its wall time is appended to runs/walltime.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
tasks=("$@")
[ ${#tasks[@]} -gt 0 ] || tasks=($(python -c "import mrenvs; print(' '.join(mrenvs.TASKS))"))
declare -A STEPS_SHARED=([target_enclosing]=1000000 [leader_following]=1000000
                         [manipulator_consensus]=2000000 [dislodging]=1000000 [delayed_sync]=2000000)
declare -A STEPS_RESIDUAL=([target_enclosing]=300000 [leader_following]=300000
                           [manipulator_consensus]=500000 [dislodging]=300000 [delayed_sync]=500000)
mkdir -p runs
for task in "${tasks[@]}"; do
  for mode in shared residual; do
    if [ "$mode" = shared ]; then steps=${STEPS_SHARED[$task]}; else steps=${STEPS_RESIDUAL[$task]}; fi
    run=runs/${task}_ppo_${mode}
    rm -rf "$run"
    start=$SECONDS
    timeout 1800 python train.py --task "$task" --algo ppo --mode "$mode" --timesteps "$steps" \
      --seed 0 --eval-every $((steps / 10)) --checkpoint-every $((steps / 10)) --out "$run" \
      || echo "$run: stopped by the 30-minute cap (the last checkpoint is kept)"
    echo "$run $((SECONDS - start)) s" | tee -a runs/walltime.txt
  done
done
policies="expert,ppo:runs/TASK_ppo_shared,ppo:runs/TASK_ppo_residual,random,zero"
for task in "${tasks[@]}"; do
  python -m agents.benchmark --tasks "$task" --policies "${policies//TASK/$task}" \
    --episodes 20 --out "docs/results/$task"
done
python -m agents.results_doc
