#!/usr/bin/env bash
# The single-seed learner ablation behind the defaults (docs/RESULTS.md, "Why the learners
# stayed at constant"): gcn-gat-d3qn on left, seed 0, 1000 training episodes, 500 held-out
# episodes, one `cgrl-sumo sweep` cell per variant. Every variant spells out n_step and
# collision_penalty, so the table does not depend on today's defaults (3-step, -18).
#
#     benchmarks/learner_ablation.sh [OUT_DIR]     # default /tmp/cgrl-ablation; ~4 min per
#                                                  # variant (gradient_steps 4: ~13 min)
# Prints one markdown row per variant; a finished variant is skipped by its sweep.
set -euo pipefail
OUT=${1:-/tmp/cgrl-ablation}
mkdir -p "$OUT"
PAPER="--set learner.n_step=1 --set learner.collision_penalty=0"
variant() {  # NAME SWEEP_FOLDER SETTINGS...
    local name=$1 dir="$OUT/$2"; shift 2
    cgrl-sumo sweep --models gcn-gat-d3qn --tasks left --seeds 0 --eval-episodes 500 --no-references \
        --workers 1 --no-progress --out "$dir" "$@" > /dev/null
    python - "$name" "$dir"/runs/*/result.json <<'PY'
import json, sys
r = json.load(open(sys.argv[2]))
print(f"| {sys.argv[1]} | {r['collision_pct']:.1f} | {r['arrival_pct']:.1f} | {r['avg_reward']:.2f} | {r['avg_speed']:.2f} |")
PY
}
echo "| variant | C.R. % | arrival % | A.R. (paper reward) | A.V. m/s |"
echo "| --- | --- | --- | --- | --- |"
variant "1-step, r_c -2 (previous defaults)" previous $PAPER
variant "ego+mean readout" ego-mean $PAPER --set model.readout=ego-mean
variant "ego+mean readout, radius graph" ego-mean-radius $PAPER --set model.readout=ego-mean --set graph.rule=radius
variant "4 gradient steps per env step" gradient-steps-4 $PAPER --set learner.gradient_steps=4
variant "3-step" n3 --set learner.n_step=3 --set learner.collision_penalty=0
variant "3-step, ego+mean readout" n3-ego-mean --set learner.n_step=3 --set learner.collision_penalty=0 --set model.readout=ego-mean
variant "trains on r_c -10" rc10 --set learner.n_step=1 --set learner.collision_penalty=-8
variant "3-step, trains on r_c -10" n3-rc10 --set learner.n_step=3 --set learner.collision_penalty=-8
variant "3-step, trains on r_c -10, ego+mean" n3-rc10-ego-mean --set learner.n_step=3 --set learner.collision_penalty=-8 --set model.readout=ego-mean
variant "3-step, trains on r_c -20 (defaults)" n3-rc20 --set learner.n_step=3 --set learner.collision_penalty=-18
