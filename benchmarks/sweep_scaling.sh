#!/usr/bin/env bash
# Cells per hour of `cgrl-sumo sweep` with 1 and with 2 workers on the same small grid
# (4 cells: gcn-dqn, gcn-d3qn x left, right; 300 training and 300 evaluation episodes).
# Run it on an otherwise idle machine. Usage: benchmarks/sweep_scaling.sh [OUT_DIR]
set -euo pipefail
out=${1:-/tmp/cgrl-sweep-scaling}
rm -rf "$out"; mkdir -p "$out"
grid=(--models gcn-dqn gcn-d3qn --tasks left right --seeds 0 --episodes 300 --eval-episodes 300 --no-references --no-progress)
for workers in 1 2; do
  start=$(date +%s.%N)
  cgrl-sumo sweep "${grid[@]}" --workers "$workers" --out "$out/w$workers" > /dev/null
  end=$(date +%s.%N)
  python3 - "$workers" "$start" "$end" <<'PY'
import sys
workers, start, end = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
wall = end - start
print(f"workers {workers}: 4 cells in {wall:.0f} s = {4 * 3600 / wall:.1f} cells/hour")
PY
done
