#!/usr/bin/env bash
# The levers (docs/studies/learners-frontier/README.md): gcn-gat-d3qn and cgrl on left and
# straight, 1000 training + 2000 held-out episodes, one sweep per lever on top of the
# defaults; then every lever's runs against the defaults, paired by seed. Resumable.
# docs/data/*-1000-sumo.csv hold the rows these sweeps gave.
#
#     docs/studies/learners-frontier/levers.sh [SWEEPS_DIR]    # default sweeps; 4 cells a lever a seed, 1-3 min each
#
# EPISODES, EVAL_EPISODES and SEEDS (default 0 1 2) shorten or widen it. The levers avg5,
# lrdecay, guide and the resets use options retired from the learner: run this script at
# commit fc11c2c, which has them (the other levers run at any commit).
set -euo pipefail
CGRL_SUMO=${CGRL_SUMO:-cgrl-sumo}
OUT=${1:-sweeps}
read -r -a SEEDS <<< "${SEEDS:-0 1 2}"
LEVERS=(
    "defaults|"
    "avg5|--set learner.target_average=5"
    "lrdecay|--set learner.lr_decay_steps=9000"
    "intentions|--set graph.intentions=true"
    "guide|--set learner.guide=1"
    "rr4|--set learner.gradient_steps=4 --set learner.target_update=2000"
    "rr4-reset3k|--set learner.gradient_steps=4 --set learner.target_update=2000 --set learner.reset_every=3000"
    "rr2-reset3k|--set learner.gradient_steps=2 --set learner.target_update=1000 --set learner.reset_every=3000"
)
labels=()
for lever in "${LEVERS[@]}"; do
    name=${lever%%|*}
    read -r -a settings <<< "${lever#*|}"
    $CGRL_SUMO sweep --models gcn-gat-d3qn cgrl --tasks left straight --seeds "${SEEDS[@]}" --no-references \
        --episodes "${EPISODES:-1000}" --eval-episodes "${EVAL_EPISODES:-2000}" "${settings[@]}" --out "$OUT/lever-$name"
    labels+=("$name=$OUT/lever-$name")
done
$CGRL_SUMO table "${labels[@]}" --paired defaults
