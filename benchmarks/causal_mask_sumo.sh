#!/usr/bin/env bash
# The causal-mask study on SUMO (issue 10): the masks and adjacency rules as sweeps of
# 1000 training + 2000 held-out episodes per cell, then `inspect --relevance` (200
# held-out episodes) on every run, then one markdown table.
#
#     benchmarks/causal_mask_sumo.sh [SWEEPS_DIR]     # default: sweeps; the Table III sweep
#                                                     # is expected at SWEEPS_DIR/table3-sumo
# About 80 minutes on 2 cores (25 cells) plus ~15 for the relevance reports. Resumable:
# rerun the same command; finished cells and reports are skipped.
set -euo pipefail
OUT=${1:-sweeps}
S="cgrl-sumo sweep --no-references"
G="--set causal.mask=gate --set causal.lambda_info=0"
$S --models cgrl $G --out "$OUT/mask-gate-noinfo"
$S --models cgrl $G --set graph.rule=radius --out "$OUT/mask-gate-noinfo-radius"
$S --models gcn-gat-d3qn --set graph.rule=radius --seeds 0 --out "$OUT/gcn-gat-radius"
$S --models cgrl --set causal.mask=gate --tasks left --seeds 0 1 --out "$OUT/mask-gate"
$S --models cgrl --set causal.lambda_info=0 --tasks left --seeds 0 1 --out "$OUT/mask-paper-noinfo"
for run in "$OUT"/{table3-sumo,mask-*,gcn-gat-radius}/runs/*__{cgrl,gcn-gat-d3qn}__s*; do
    [ -f "$run/result.json" ] && [ ! -f "$run/relevance.json" ] && cgrl-sumo inspect "$run" --relevance --episodes 200
done
python "$(dirname "$0")/causal_mask_table.py" \
    "paper mask (Table III)=$OUT/table3-sumo:cgrl" \
    "gcn-gat-d3qn (Table III)=$OUT/table3-sumo:gcn-gat-d3qn" \
    "gate, lambda_info 0=$OUT/mask-gate-noinfo:cgrl" \
    "gate, lambda_info 0, radius=$OUT/mask-gate-noinfo-radius:cgrl" \
    "gcn-gat-d3qn, radius=$OUT/gcn-gat-radius:gcn-gat-d3qn" \
    "gate, lambda_info 1=$OUT/mask-gate:cgrl" \
    "paper mask, lambda_info 0=$OUT/mask-paper-noinfo:cgrl"
