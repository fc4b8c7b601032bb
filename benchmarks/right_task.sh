#!/usr/bin/env bash
# The right-turn runs of docs/RESULTS.md: gcn-gat-d3qn and cgrl, 1000 training episodes,
# 2000 held-out evaluation episodes, the constant scripted policy on the same seeds, and
# one cross-backend evaluation. About 15 minutes per model and seed on one core; run two
# of these at once on a 2-core machine (one libsumo per process).
#   bash benchmarks/right_task.sh OUT_DIR [SEEDS...]
set -euo pipefail
out=${1:-results}; shift || true
seeds=${*:-0}
mkdir -p "$out"
# Table II exactly (target sync every 5000 updates, epsilon 0.1, lr 1e-4).
for model in gcn-gat-d3qn cgrl; do
  cgrl-sumo train --model $model --scenario right --episodes 1000 --seed 0 --out "$out/table2" --no-progress
  cgrl-sumo evaluate "$out/table2/sumo__right__${model}__s0" --episodes 2000 --json --no-progress > "$out/eval_table2_$model.json"
done
# The budget-adjusted learner: the target can sync within 1000 short episodes.
tuned="--set learner.target_update=500 --set learner.lr=5e-4 --set learner.epsilon_start=1.0 --set learner.epsilon=0.05 --set learner.epsilon_decay_steps=3000"
for seed in $seeds; do for model in gcn-gat-d3qn cgrl; do
  cgrl-sumo train --model $model --scenario right --episodes 1000 --seed $seed --out "$out/tuned" $tuned --no-progress
  cgrl-sumo evaluate "$out/tuned/sumo__right__${model}__s$seed" --episodes 2000 --json --no-progress > "$out/eval_tuned_${model}_s$seed.json"
done; done
cgrl-sumo simulate --scenario right --policy constant --episodes 2000 --heldout --json > "$out/constant_right_heldout.json"
cgrl-sumo evaluate "$out/tuned/sumo__right__cgrl__s0" --backend highway --episodes 300 --json --no-progress > "$out/eval_tuned_cgrl_s0_on_highway.json"
cgrl-sumo plot "$out"/tuned/sumo__right__* --out "$out/curves_right_tuned.png"
cgrl-sumo inspect "$out/tuned/sumo__right__cgrl__s0" --episode-seed 500000003 --step 2 --out "$out/inspect_right_cgrl.png"
