"""Which part of CGRL's objective makes its causal mask collapse, on the constructed star
task of :mod:`cgrl_sumo.learn.causal.probe` (only some neighbours enter the return).

    python docs/studies/mask-collapse/constructed.py [--seeds 0 1 2] [--steps 300] [--json out.json]

For each mask (paper, gate) and each objective (the TD-like fit alone; the paper's full
objective; without the information terms; the information terms alone), trains the probe
on every seed and prints a markdown table of the AUC of A_c[ego, j] (relevant vs other
HVs), the spread (std) and mean of A_c over edges, mean +- std over seeds. One thread.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from cgrl_sumo.config import CausalConfig
from cgrl_sumo.learn.causal.probe import probe_mask

OBJECTIVES = {  # name: (beta, CausalConfig overrides)
    "fit only (beta 0)": (0.0, {}),
    "paper objective": (1.0, {}),
    "without information terms (lambda_info 0)": (1.0, {"lambda_info": 0.0}),
    "information terms only": (1.0, {"lambda_vgae": 0.0, "lambda_sparsity": 0.0, "lambda_gate": 0.0}),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows, start = [], time.perf_counter()
    for mask in ("paper", "gate"):
        for objective, (beta, overrides) in OBJECTIVES.items():
            config = CausalConfig(mask=mask, **overrides)
            reports = [probe_mask(config, beta=beta, steps=args.steps, seed=seed) for seed in args.seeds]
            row = {"mask": mask, "objective": objective, "seeds": args.seeds}
            for key in ("auc", "a_c_std", "a_c_mean", "mse", "z_c_norm", "z_c_spread"):
                values = np.array([r[key] for r in reports])
                row[key], row[key + "_sd"] = float(values.mean()), float(values.std())
            rows.append(row)
            print(f"{mask} / {objective}: AUC {row['auc']:.3f}, A_c std {row['a_c_std']:.3f}, mean {row['a_c_mean']:.3f}", flush=True)
    print(f"\n{len(args.seeds)} seeds, {args.steps} steps of batch 64, {time.perf_counter() - start:.0f} s\n")
    print("| mask | objective | AUC A_c[ego, j] | A_c std | A_c mean | fit MSE | mean ||z_c|| | std of z_c across vehicles |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['mask']} | {r['objective']} | {r['auc']:.3f} +- {r['auc_sd']:.3f} | {r['a_c_std']:.3f} | {r['a_c_mean']:.3f} "
              f"| {r['mse']:.3f} | {r['z_c_norm']:.3f} | {r['z_c_spread']:.3f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
