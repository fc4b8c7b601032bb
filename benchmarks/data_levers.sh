#!/usr/bin/env bash
# How much the learner gets out of the paper's 1000 episodes (issue 17, docs/RESULTS.md
# "More learning from the same data"): the replay ratio (updates per env step, the target
# period scaled with it so that it stays the same in env steps) and the batch size, on top of
# today's defaults. gcn-gat-d3qn, left and straight, seed 0, 1000 training episodes, 2000
# held-out episodes, one `cgrl-sumo sweep` per variant (2 workers); a finished cell is skipped.
# The row to compare with is the same cell of docs/table3-sumo-rerun.csv (today's defaults).
# GROUP "schedule" screens the learning schedule instead, on the same cells: the exploration
# decay, the learning rate, the target period and a soft (Polyak) target (screened before only on the paper's
# observation, docs/RESULTS.md "The levers, one seed"). GROUP "aux" weighs the auxiliary
# collision-outcome loss (learner.aux_collision). GROUP "average" the Averaged-DQN target over
# the last 3 and 5 target networks (learner.target_average); GROUP "lrdecay" a learning rate
# falling linearly to 5e-5 over a 1000-episode run's ~9000 env steps, from 5e-4 and from 1e-3.
#
#     benchmarks/data_levers.sh [OUT_DIR] [MODEL] [GROUP]    # default /tmp/cgrl-data-levers gcn-gat-d3qn data
# Prints one markdown row per variant and task.
set -euo pipefail
OUT=${1:-/tmp/cgrl-data-levers}
MODEL=${2:-gcn-gat-d3qn}
GROUP=${3:-data}
mkdir -p "$OUT"
case "$GROUP" in
    data) VARIANTS=(
        "gs2|--set learner.gradient_steps=2 --set learner.target_update=1000"
        "gs4|--set learner.gradient_steps=4 --set learner.target_update=2000"
        "batch256|--set learner.batch_size=256"
    ) ;;
    schedule) VARIANTS=(
        "eps1500|--set learner.epsilon_decay_steps=1500"
        "lr1e-3|--set learner.lr=1e-3"
        "lr2.5e-4|--set learner.lr=2.5e-4"
        "tu1000|--set learner.target_update=1000"
        "soft|--set learner.tau=0.005 --set learner.target_update=1"
    ) ;;
    aux) VARIANTS=(
        "aux1|--set learner.aux_collision=1"
        "aux5|--set learner.aux_collision=5"
    ) ;;
    average) VARIANTS=(
        "avg3|--set learner.target_average=3"
        "avg5|--set learner.target_average=5"
    ) ;;
    lrdecay) VARIANTS=(
        "lrdecay|--set learner.lr_decay_steps=9000"
        "lr1e-3-decay|--set learner.lr=1e-3 --set learner.lr_decay_steps=9000"
    ) ;;
    *) echo "data_levers.sh: GROUP must be data, schedule, aux, average or lrdecay, got '$GROUP'" >&2; exit 2 ;;
esac
for v in "${VARIANTS[@]}"; do
    name=${v%%|*}
    # shellcheck disable=SC2086
    cgrl-sumo sweep --models "$MODEL" --tasks left straight --seeds 0 --no-references --workers 2 \
        --no-progress --out "$OUT/$MODEL-$name" ${v#*|} > "$OUT/$MODEL-$name.log" 2>&1
done
echo "| variant | settings | task | C.R. % | A.V. m/s | arrival % | cell s |"
echo "| --- | --- | --- | --- | --- | --- | --- |"
for v in "${VARIANTS[@]}"; do
    for result in "$OUT/$MODEL-${v%%|*}"/runs/*/result.json; do
        python - "${v%%|*}" "${v#*|}" "$result" <<'PY'
import json, sys
r = json.load(open(sys.argv[3]))
print(f"| {sys.argv[1]} | `{sys.argv[2]}` | {r['task']} | {r['collision_pct']:.2f} | {r['avg_speed']:.2f} | "
      f"{r['arrival_pct']:.1f} | {r['wall_time']:.0f} |")
PY
    done
done
