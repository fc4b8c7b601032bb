#!/usr/bin/env bash
# Does choosing the right neighbours help? (docs/studies/neighbours/README.md) The backbone
# (gcn-gat-d3qn), the default cgrl (the gate), the gate trained on SUMO's relevance labels
# (supervised, nothing privileged at evaluation) and the oracle mask (SUMO's relevant HVs as
# the ego's edges at training and evaluation: an upper bound, not a method), on the paper's
# box and the conflict graph; 1000 training + 2000 held-out episodes a cell. Then the table,
# each variant paired by seed with the backbone. Resumable.
#
#     docs/studies/neighbours/premise.sh [SWEEPS_DIR]    # default sweeps; 45 cells, about 75 min on 2 cores
#
# EPISODES, EVAL_EPISODES and SEEDS shorten it.
set -euo pipefail
CGRL_SUMO=${CGRL_SUMO:-cgrl-sumo}
OUT=${1:-sweeps}
read -r -a SEEDS <<< "${SEEDS:-0 1 2}"
S=("$CGRL_SUMO" sweep --no-references --episodes "${EPISODES:-1000}" --eval-episodes "${EVAL_EPISODES:-2000}" --seeds "${SEEDS[@]}")
C=(--set graph.rule=conflict)
"${S[@]}" --models gcn-gat-d3qn cgrl --out "$OUT/premise-box"
"${S[@]}" --models cgrl --set causal.mask=oracle --out "$OUT/premise-oracle"
"${S[@]}" --models cgrl --set causal.mask=supervised "${C[@]}" --set causal.lambda_supervised=5 --out "$OUT/premise-supervised"
"${S[@]}" --models gcn-gat-d3qn "${C[@]}" --out "$OUT/premise-conflict"
$CGRL_SUMO table "backbone, box=$OUT/premise-box:gcn-gat-d3qn" "gate, box=$OUT/premise-box:cgrl" \
    "oracle=$OUT/premise-oracle" "supervised gate, conflict graph=$OUT/premise-supervised" \
    "backbone, conflict graph=$OUT/premise-conflict" --paired "backbone, box"
