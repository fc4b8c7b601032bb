#!/usr/bin/env bash
# The calibration of the bundled tasks: the demand figure, then each reference driver on the
# 2000 held-out episodes of `evaluate --seed 0` (docs/studies/calibration/README.md).
#
#     docs/studies/calibration/run.sh [FIGURE]     # default docs/figures/demand.png; about 40 min on one core
#
# EPISODES (default 300 per demand point) and HELDOUT (default 2000) shorten it.
set -euo pipefail
CGRL_SUMO=${CGRL_SUMO:-cgrl-sumo}
figure=${1:-docs/figures/demand.png}
# C.R. and arrival rate of constant, gap and sumo against the main-road demand (minor = half)
$CGRL_SUMO simulate --demand-sweep 0.03 0.06 0.1 0.15 0.2 0.25 --tasks left straight right \
    --policies constant gap sumo --episodes "${EPISODES:-300}" --heldout --figure "$figure" --calibrated 0.1
# the calibrated tasks: every reference on the held-out episodes
for task in left straight right; do
  for policy in constant gap sumo; do
    $CGRL_SUMO simulate --scenario "$task" --policy "$policy" --episodes "${HELDOUT:-2000}" --heldout
  done
done
