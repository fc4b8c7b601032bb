#!/usr/bin/env bash
# The calibration of the mixed tasks (docs/studies/mixed/README.md): each reference driver on
# the first 200 held-out episodes of every task at each pedestrian rate (persons/s per
# crossing), one line each: task, rate, policy, C.R. %, its share on pedestrians and
# cyclists, arrival %.
#
#     docs/studies/mixed/run.sh            # about 5 min on one core; EPISODES shortens it
set -euo pipefail
CGRL_SUMO=${CGRL_SUMO:-cgrl-sumo}
for task in left-mixed straight-mixed right-mixed; do
  for rate in 0.03 0.05 0.08 0.1; do
    for policy in constant gap sumo; do
      $CGRL_SUMO simulate --scenario "$task" --policy "$policy" --episodes "${EPISODES:-200}" --heldout \
          --set pedestrians.rate="$rate" --json |
        python3 -c "import json, sys; d = json.load(sys.stdin); t = d['collision_pct_by_type']
print(sys.argv[1], sys.argv[2], sys.argv[3], f\"C.R. {d['collision_pct']:.1f}\", f\"pedestrian {t['pedestrian']:.1f}\",
      f\"two_wheeler {t['two_wheeler']:.1f}\", f\"arrival {d['arrival_pct']:.1f}\")" "$task" "$rate" "$policy"
    done
  done
done
