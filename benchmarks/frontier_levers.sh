#!/usr/bin/env bash
# The single-seed lever screen of issue 17 (docs/RESULTS.md, "Learners at the frontier"):
# gcn-gat-d3qn on left, seed 0, 1000 training episodes, 500 held-out episodes, one
# `cgrl-sumo sweep` cell per lever on top of today's defaults. Two variants run at a time
# (one Ray cluster each, one worker); a finished variant is skipped by its sweep.
#
#     benchmarks/frontier_levers.sh [OUT_DIR]     # default /tmp/cgrl-levers; ~3-5 min per variant
# Prints one markdown row per variant.
set -euo pipefail
OUT=${1:-/tmp/cgrl-levers}
mkdir -p "$OUT"
VARIANTS=(
    "base|"
    "lr1e-3|--set learner.lr=1e-3"
    "lr2.5e-4|--set learner.lr=2.5e-4"
    "tu250|--set learner.target_update=250"
    "tu1000|--set learner.target_update=1000"
    "n5|--set learner.n_step=5"
    "eps6000|--set learner.epsilon_decay_steps=6000"
    "rc30|--set learner.collision_penalty=-28"
    "gamma99|--set learner.gamma=0.99"
    "hidden128|--set model.hidden=128"
    "per|--set learner.prioritized=true"
    "egoframe|--set graph.frame=ego"
    "map|--set graph.map_features=true"
    "intentions|--set graph.intentions=true"
    "map-ego|--set graph.frame=ego --set graph.map_features=true"
    "all3|--set graph.frame=ego --set graph.map_features=true --set graph.intentions=true"
    "conflict|--set graph.rule=conflict"
    "conflict-map|--set graph.rule=conflict --set graph.map_features=true"
    "conflict-map-ego|--set graph.rule=conflict --set graph.map_features=true --set graph.frame=ego"
)
run() {  # NAME SETTINGS...
    local name=$1; shift
    # shellcheck disable=SC2086
    cgrl-sumo sweep --models gcn-gat-d3qn --tasks left --seeds 0 --eval-episodes 500 --no-references \
        --workers 1 --no-progress --out "$OUT/$name" $@ > "$OUT/$name.log" 2>&1
}
export -f run
export OUT
printf '%s\n' "${VARIANTS[@]}" | xargs -P 2 -I{} bash -c 'v="{}"; run "${v%%|*}" ${v#*|}'
echo "| variant | settings | C.R. % | arrival % | A.R. | A.V. m/s | cell s |"
echo "| --- | --- | --- | --- | --- | --- | --- |"
for v in "${VARIANTS[@]}"; do
    python - "${v%%|*}" "${v#*|}" "$OUT/${v%%|*}"/runs/*/result.json <<'PY'
import json, sys
r = json.load(open(sys.argv[3]))
print(f"| {sys.argv[1]} | `{sys.argv[2] or 'defaults'}` | {r['collision_pct']:.1f} | {r['arrival_pct']:.1f} | {r['avg_reward']:.2f} | "
      f"{r['avg_speed']:.2f} | {r['wall_time']:.0f} |")
PY
done
