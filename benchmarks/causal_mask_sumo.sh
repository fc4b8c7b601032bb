#!/usr/bin/env bash
# The causal-mask study on SUMO (issue 10): the masks and adjacency rules as sweeps of
# 1000 training + 2000 held-out episodes per cell, then `inspect --relevance` (200
# held-out episodes) on every cgrl / gcn-gat-d3qn run, then one markdown table.
#
#     benchmarks/causal_mask_sumo.sh [SWEEPS_DIR]     # default: sweeps; the Table III sweep
#                                                     # (paper mask, gcn-gat-d3qn) is expected
#                                                     # at SWEEPS_DIR/table3-sumo
# 15 cgrl cells: about 75 minutes on 2 cores, plus ~20 s per relevance report. Resumable:
# rerun the same command; finished cells and reports are skipped. The settings are spelled
# out, so the study does not depend on today's defaults (which are the gate's).
set -euo pipefail
OUT=${1:-sweeps}
S="cgrl-sumo sweep --models cgrl --no-references"
G="--set causal.mask=gate --set causal.lambda_info=0"
$S $G --out "$OUT/mask-gate-noinfo"                                          # the variant, 3 seeds
$S $G --set graph.rule=radius --seeds 0 --out "$OUT/mask-gate-noinfo-radius"  # adjacency ablation
$S --set causal.mask=gate --set causal.lambda_info=1 --tasks left --seeds 0 --out "$OUT/mask-gate"  # with the information terms
for lg in 0.1 0.01; do  # a weaker KL to the prior: room for the TD signal to spread the gates
    $S $G --set causal.lambda_gate=$lg --tasks left --seeds 0 --out "$OUT/mask-gate-noinfo-lg$lg"
done
for run in "$OUT"/{table3-sumo,mask-gate-noinfo,mask-gate-noinfo-radius,mask-gate,mask-gate-noinfo-lg0.1,mask-gate-noinfo-lg0.01}/runs/*__{cgrl,gcn-gat-d3qn}__s*; do
    if [ -f "$run/result.json" ] && [ ! -f "$run/relevance.json" ]; then
        cgrl-sumo inspect "$run" --relevance --episodes 200
    fi
done
python "$(dirname "$0")/causal_mask_table.py" \
    "paper mask, lambda_info 1 (Table III cgrl)=$OUT/table3-sumo:cgrl" \
    "gcn-gat-d3qn (Table III)=$OUT/table3-sumo:gcn-gat-d3qn" \
    "gate, lambda_info 0 (default)=$OUT/mask-gate-noinfo:cgrl" \
    "gate, lambda_info 0, graph.rule=radius=$OUT/mask-gate-noinfo-radius:cgrl" \
    "gate, lambda_info 1=$OUT/mask-gate:cgrl" \
    "gate, lambda_info 0, lambda_gate 0.1=$OUT/mask-gate-noinfo-lg0.1:cgrl" \
    "gate, lambda_info 0, lambda_gate 0.01=$OUT/mask-gate-noinfo-lg0.01:cgrl"
