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
                         [manipulator_consensus]=1500000 [dislodging]=3000000 [delayed_sync]=1500000)
declare -A STEPS_RESIDUAL=([target_enclosing]=300000 [leader_following]=300000
                           [manipulator_consensus]=500000 [dislodging]=300000 [delayed_sync]=500000)
# Extra flags of the shared-PPO runs, where the defaults did not learn within the budget:
# manipulator_consensus trains in a 500 N m box at 10 ms (the policy's actions are rescaled
# to the same torques in the benchmark's 2000 N m box at 1 ms); delayed_sync trains at a
# 10 ms control period (evaluated at 1 ms); dislodging trains in a 400 N m channel box (the
# steady torques are ~130 N m; the default box is 2000) behind VecNormalize (its observation
# mixes seconds, metres and N m).
declare -A EXTRA_SHARED=([manipulator_consensus]="--env torque_limit=500 --env action_repeat=10 --hp policy_kwargs={\"net_arch\":[64,64],\"log_std_init\":-3.0}"
                         [delayed_sync]="--env action_repeat=10"
                         [dislodging]="--env channel_bound=400 --normalize-obs")
declare -A EXTRA_EXPERTS=([manipulator_consensus]="expert:post_T=hold,expert:controller=pd_ct,")
mkdir -p runs
for task in "${tasks[@]}"; do
  for mode in shared residual; do
    extra=""
    if [ "$mode" = shared ]; then steps=${STEPS_SHARED[$task]}; extra=${EXTRA_SHARED[$task]:-}
    else steps=${STEPS_RESIDUAL[$task]}; fi
    run=runs/${task}_ppo_${mode}
    rm -rf "$run"
    start=$SECONDS
    timeout 1800 python train.py --task "$task" --algo ppo --mode "$mode" --timesteps "$steps" \
      --seed 0 --eval-every $((steps / 10)) --checkpoint-every $((steps / 10)) --out "$run" $extra \
      || echo "$run: exited with status $? (124: stopped by the 30-minute cap; the last checkpoint is kept)"
    echo "$run $((SECONDS - start)) s" | tee -a runs/walltime.txt
  done
done
for task in "${tasks[@]}"; do
  policies="expert,${EXTRA_EXPERTS[$task]:-}ppo:runs/${task}_ppo_shared,ppo:runs/${task}_ppo_residual,random,zero"
  python -m agents.benchmark --tasks "$task" --policies "$policies" --episodes 20 --out "docs/results/$task"
done
python -m agents.results_doc
