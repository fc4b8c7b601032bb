#!/usr/bin/env bash
# The study of issue 18 on the bundled defaults: does choosing the right neighbours help?
# Backbone (gcn-gat-d3qn), gate (the default cgrl), supervised gate and oracle, on the
# paper's box and on the conflict graph, left / straight / right, 3 seeds, 1000 training +
# 2000 held-out episodes per cell; then `inspect --relevance` (200 held-out episodes) on
# every run and one markdown table (benchmarks/causal_premise.py).
#
#     benchmarks/causal_premise.sh [SWEEPS_DIR] [TABLE3_SWEEP]    # default: sweeps
#
# TABLE3_SWEEP: a finished Table III sweep on the same defaults (its run folders kept): its
# gcn-gat-d3qn and cgrl cells are the backbone and the gate on the box, so those 18 cells are
# not trained again (the relevance reports are made in its runs' evaluation/ folders).
#
# 93 cells (75 with TABLE3_SWEEP): an estimated 2.5 hours on 2 cores at earlier days' cell times (not run whole). Resumable: rerun the same command; finished cells
# and relevance reports are skipped. The oracle runs once: its ego row is SUMO's relevant set
# whatever the rule, and the conflict rule's HV-HV edges are the box's, so the oracle on the
# conflict graph is the same observation (tests/causal/test_privileged_masks.py).
set -euo pipefail
OUT=${1:-sweeps}
S="cgrl-sumo sweep --no-references"
C="--set graph.rule=conflict"
# In the order that answers the question soonest: the bound (oracle), the best gate without
# privileged input at evaluation (supervised, weight 5, conflict graph), straight's seeds 3-5
# of the rows it compares (straight needed six seeds to resolve, docs/RESULTS.md), the
# conflict graph's own backbone and gate, then the rest of the grid.
BOX=${2:-$OUT/premise-box}
[ -n "${2:-}" ] || $S --models gcn-gat-d3qn cgrl --out "$BOX"                  # backbone and gate (Table III's cells)
$S --models cgrl --set causal.mask=oracle --out "$OUT/premise-oracle"
$S --models cgrl --set causal.mask=supervised $C --set causal.lambda_supervised=5 --out "$OUT/premise-supervised-conflict-l5"
X="--tasks straight --seeds 3 4 5"
$S $X --models gcn-gat-d3qn cgrl --out "$OUT/premise-box-straight-s345"
$S $X --models cgrl --set causal.mask=oracle --out "$OUT/premise-oracle-straight-s345"
$S $X --models gcn-gat-d3qn $C --out "$OUT/premise-conflict-straight-s345"
$S $X --models cgrl --set causal.mask=supervised $C --set causal.lambda_supervised=5 --out "$OUT/premise-supervised-conflict-l5-straight-s345"
$S --models gcn-gat-d3qn cgrl $C --out "$OUT/premise-conflict"
$S --models cgrl --set causal.mask=supervised --out "$OUT/premise-supervised-box"
$S --models cgrl --set causal.mask=supervised $C --out "$OUT/premise-supervised-conflict"
# the supervised gate's second fix for straight (docs/RESULTS.md): turn indicators
$S --models cgrl --set causal.mask=supervised $C --set graph.intentions=true --out "$OUT/premise-supervised-conflict-intent"
python "$(dirname "$0")/causal_premise.py" \
    "backbone, box=$BOX:gcn-gat-d3qn" "gate (cgrl default), box=$BOX:cgrl" \
    "backbone, box=$OUT/premise-box-straight-s345:gcn-gat-d3qn" "gate (cgrl default), box=$OUT/premise-box-straight-s345:cgrl" \
    "oracle (privileged at evaluation)=$OUT/premise-oracle-straight-s345:cgrl" \
    "backbone, conflict graph=$OUT/premise-conflict-straight-s345:gcn-gat-d3qn" \
    "supervised gate, conflict graph, lambda_supervised 5=$OUT/premise-supervised-conflict-l5-straight-s345:cgrl" \
    "supervised gate, box=$OUT/premise-supervised-box:cgrl" "oracle (privileged at evaluation)=$OUT/premise-oracle:cgrl" \
    "backbone, conflict graph=$OUT/premise-conflict:gcn-gat-d3qn" "gate, conflict graph=$OUT/premise-conflict:cgrl" \
    "supervised gate, conflict graph=$OUT/premise-supervised-conflict:cgrl" \
    "supervised gate, conflict graph, lambda_supervised 5=$OUT/premise-supervised-conflict-l5:cgrl" \
    "supervised gate, conflict graph, turn indicators=$OUT/premise-supervised-conflict-intent:cgrl" \
    --paired "backbone, box" | tee "$OUT/premise-table.md"
