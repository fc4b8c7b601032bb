#!/usr/bin/env bash
# Calibration of the bundled tasks (docs/RESULTS.md, "Calibration"): the demand figure and
# the reference table. Usage: benchmarks/calibration.sh [OUT_DIR] (default /tmp/cgrl-calibration)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-/tmp/cgrl-calibration}
mkdir -p "$out"
# C.R. and arrival rate of constant, gap and sumo against main-road demand (minor = half).
cgrl-sumo simulate --demand-sweep 0.03 0.06 0.1 0.15 0.2 0.25 --tasks left straight right \
    --policies constant gap sumo --episodes 300 --heldout --json \
    --figure docs/figures/demand.png --calibrated 0.1 > "$out/demand.json"
# The calibrated tasks: every reference on the 2000 held-out episodes of `evaluate --seed 0`.
for task in left straight right; do
  for policy in constant gap sumo; do
    cgrl-sumo simulate --scenario "$task" --policy "$policy" --episodes 2000 --heldout --json > "$out/$task-$policy.json"
  done
done
python - "$out" <<'PY'
import json, sys
out = sys.argv[1]
print("| task | policy | C.R. % | arrival % | A.R. | A.V. m/s | crossing s |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for task in ("left", "straight", "right"):
    for policy in ("constant", "gap", "sumo"):
        r = json.load(open(f"{out}/{task}-{policy}.json"))
        print(f"| {task} | {policy} | {r['collision_pct']:.1f} +- {r['collision_pct_ci95']:.1f} | {r['arrival_pct']:.1f} +- {r['arrival_pct_ci95']:.1f} "
              f"| {r['avg_reward']:.2f} +- {r['avg_reward_ci95']:.2f} | {r['avg_speed']:.2f} +- {r['avg_speed_ci95']:.2f} | {r['crossing_time']:.2f} |")
PY
