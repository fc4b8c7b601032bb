#!/usr/bin/env bash
# The causal masks on SUMO (docs/studies/mask-collapse/README.md): the paper's mask and the
# gate, with and without the information terms, as sweeps of 1000 training + 2000 held-out
# episodes per cell; then `inspect --relevance` (200 held-out episodes) on every run; then
# the C.R. / A.V. table. The settings are spelled out, so the study does not depend on the
# defaults. Resumable: rerun the same command; finished cells and reports are skipped.
#
#     docs/studies/mask-collapse/sumo.sh [SWEEPS_DIR]    # default sweeps; 24 cells, about 40 min on 2 cores
#
# EPISODES, EVAL_EPISODES and SEEDS shorten it.
set -euo pipefail
CGRL_SUMO=${CGRL_SUMO:-cgrl-sumo}
OUT=${1:-sweeps}
read -r -a SEEDS <<< "${SEEDS:-0 1 2}"
S=("$CGRL_SUMO" sweep --models cgrl --no-references --episodes "${EPISODES:-1000}" --eval-episodes "${EVAL_EPISODES:-2000}" --seeds "${SEEDS[@]}")
"${S[@]}" --set causal.mask=paper --set causal.lambda_info=1 --out "$OUT/mask-paper"          # the paper's CGRL
"${S[@]}" --set causal.mask=gate --set causal.lambda_info=1 --out "$OUT/mask-gate-info"      # the gate with the information terms
"${S[@]}" --set causal.mask=gate --set causal.lambda_info=0 --out "$OUT/mask-gate"           # the default cgrl
for run in "$OUT"/mask-*/runs/*__s*; do
    if [ -f "$run/result.json" ] && [ ! -f "$run/relevance.json" ]; then
        $CGRL_SUMO inspect "$run" --relevance --episodes 200
    fi
done
$CGRL_SUMO table "paper mask=$OUT/mask-paper" "gate, information terms=$OUT/mask-gate-info" "gate (default)=$OUT/mask-gate" \
    --paired "paper mask"
