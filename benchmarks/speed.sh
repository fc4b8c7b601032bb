#!/usr/bin/env bash
# Speed figures of docs/RESULTS.md, on an otherwise idle machine.
set -euo pipefail
cgrl-sumo bench env --json                                   # SUMO: env decision steps/s vs raw SUMO stepping
cgrl-sumo bench env --backend highway --steps 300 --json     # highway-env, same measure
cgrl-sumo bench learner --json                               # ms per update, every model, 1 thread, and PyG sparse
cgrl-sumo bench learner --threads 2 --models gcn-gat-d3qn cgrl --no-pyg --json
for task in left straight right; do for policy in constant accelerate; do
  cgrl-sumo compare --scenario $task --policy $policy --episodes 100
done; cgrl-sumo compare --scenario $task --policy constant --episodes 20 --hv-count 0; done
