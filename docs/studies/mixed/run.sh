#!/usr/bin/env bash
# The calibration of the mixed tasks (docs/studies/mixed/README.md): each reference driver on
# the first 200 held-out episodes of every task at each pedestrian rate (persons/s per
# crossing), one JSON a point in OUT, then one line a point: task, rate, policy, C.R. %, its
# part on pedestrians and cyclists, arrival %.
#
#     docs/studies/mixed/run.sh [OUT]      # default /tmp/mixed-calibration; about 5 min on one core
#
# EPISODES (default 200) shortens it.
set -euo pipefail
CGRL_SUMO=${CGRL_SUMO:-cgrl-sumo}
out=${1:-/tmp/mixed-calibration}
mkdir -p "$out"
for task in left-mixed straight-mixed right-mixed; do
  for rate in 0.03 0.05 0.08 0.1; do
    for policy in constant gap sumo; do
      $CGRL_SUMO simulate --scenario "$task" --policy "$policy" --episodes "${EPISODES:-200}" --heldout \
          --set pedestrians.rate="$rate" --json > "$out/$task--$rate--$policy.json"
    done
  done
done
python3 - "$out" <<'PY'
import json, pathlib, sys

for path in sorted(pathlib.Path(sys.argv[1]).glob("*--*--*.json")):
    text = path.read_text().strip()
    if not text:
        continue
    task, rate, policy = path.stem.split("--")
    d = json.loads(text)
    t = d["collision_pct_by_type"]
    print(task, rate, policy, f"C.R. {d['collision_pct']:.1f}", f"pedestrian {t['pedestrian']:.1f}",
          f"two_wheeler {t['two_wheeler']:.1f}", f"arrival {d['arrival_pct']:.1f}")
PY
