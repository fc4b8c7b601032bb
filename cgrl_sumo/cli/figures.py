"""``plot``, ``frontier``, ``budget``, ``inspect``: figures of runs and sweeps."""

from __future__ import annotations

import sys

from cgrl_sumo.cli.common import print_json
from cgrl_sumo.errors import InputError
from cgrl_sumo.sim.scenario import TASKS


def add_plot(sub) -> None:
    p = sub.add_parser("plot", help="training curves (reward and loss, smoothed) of runs, or of a sweep folder (the paper's Fig. 3, "
                                    "and rliable's performance profiles of C.R. beside it as OUT-profile.png), as a PNG")
    p.add_argument("run_dirs", nargs="+")
    p.add_argument("--out", default=None, help="PNG path (default: <first run>/curves.png)")
    p.add_argument("--window", type=int, default=50, help="smoothing window in episodes")
    p.set_defaults(func=cmd_plot)


def cmd_plot(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.plot import plot_runs, plot_sweep

    first = Path(args.run_dirs[0])
    out = Path(args.out) if args.out else first / "curves.png"
    if (first / "sweep.json").is_file():  # a sweep folder: the paper's Fig. 3, and rliable's profiles beside it
        print(f"wrote {plot_sweep(first, out, window=args.window)}")
        from cgrl_sumo.experiments.ranking import profile_figure
        from cgrl_sumo.experiments.tables import read_rows

        try:
            print(f"wrote {profile_figure(read_rows(first), out.with_name(f'{out.stem}-profile.png'))}")
        except InputError as error:  # fewer than 2 seeds of every model on every task: no profile to draw
            print(f"no performance profiles: {error}", file=sys.stderr)
    else:
        print(f"wrote {plot_runs([Path(d) for d in args.run_dirs], out, window=args.window)}")
    return 0


def add_frontier(sub) -> None:
    from cgrl_sumo.experiments.frontier import DISTANCES, HORIZONS

    p = sub.add_parser("frontier", help="C.R. against A.V. and arrival: the gap rule over a grid, constant, sumo and "
                       "every learner of the sweeps, on the same held-out episodes (frontier-<task>.png/.md)")
    p.add_argument("sweeps", nargs="*", help="sweep folders, or LABEL=FOLDER (their results.csv)")
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    p.add_argument("--episodes", type=int, default=2000, help="held-out episodes per rule point (the sweep's --eval-episodes)")
    p.add_argument("--out", default="docs/figures", help="folder of the figures and tables")
    p.add_argument("--cache", default=None, help="folder of the rule points' JSON (default: runs/frontier-cache); a rerun reuses them")
    p.add_argument("--workers", type=int, default=1, help="processes for the rule points, one SUMO each")
    p.add_argument("--backend", default="sumo")
    p.add_argument("--distances", nargs="+", type=float, default=list(DISTANCES), help="[m] the gap rule's safe distances")
    p.add_argument("--horizons", nargs="+", type=float, default=list(HORIZONS), help="[s] the gap rule's horizons")
    p.add_argument("--route-rule", action="store_true",
                   help="also the gap rule predicting each HV along its lane (prediction=route: the net's routes through the "
                        "junction), its points and front drawn beside the constant-velocity rule's")
    p.add_argument("--rules-from", default=None, metavar="DIR",
                   help="read the rule and reference points from the frontier-<task>.md tables in DIR instead of computing them")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_frontier)


def cmd_frontier(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.frontier import frontier

    for figure in frontier(args.sweeps, Path(args.out), args.tasks, args.episodes, Path(args.cache) if args.cache else None,
                           args.workers, args.backend, tuple(args.distances), tuple(args.horizons), progress=not args.no_progress,
                           route=args.route_rule, rules_from=Path(args.rules_from) if args.rules_from else None):
        print(f"wrote {figure} and {figure.with_suffix('.md')}")
    return 0


def add_budget(sub) -> None:
    p = sub.add_parser("budget", help="held-out C.R. and A.V. against training episodes, from the snapshots runs kept "
                       "(train/sweep --set run.snapshots=\"250 500\"); PNG and a table beside it")
    p.add_argument("runs", nargs="*", help="run folders or sweep folders")
    p.add_argument("--episodes", type=int, default=2000, help="held-out episodes per point (cached in each run's evaluation/)")
    p.add_argument("--csv", default=None, help="also write the points here, one row per run and budget")
    p.add_argument("--results-from", default=None, metavar="CSV", help="draw the points of a --csv written before; run nothing")
    p.add_argument("--workers", type=int, default=1, help="processes per evaluation, one SUMO each")
    p.add_argument("--out", default="budget.png", help="PNG path; the table is written beside it as .md")
    p.add_argument("--tasks", nargs="+", help="only the runs of these tasks (the scenario's task name; default: all)")
    p.add_argument("--models", nargs="+", help="only the runs of these models (default: all)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_budget)


def cmd_budget(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.budget import budget

    if not args.runs and not args.results_from:
        raise InputError("budget: give run or sweep folders, or --results-from CSV")
    figure = budget(args.runs, Path(args.out), args.episodes, args.workers, progress=not args.no_progress,
                    tasks=args.tasks, models=args.models, csv_out=Path(args.csv) if args.csv else None,
                    results_from=Path(args.results_from) if args.results_from else None)
    print(f"wrote {figure} and {figure.with_suffix('.md')}")
    return 0


def add_inspect(sub) -> None:
    p = sub.add_parser("inspect", help="PNG of one state's observed adjacency beside CGRL's causal adjacency")
    p.add_argument("run_dir")
    p.add_argument("--episode-seed", type=int, default=0, help="env seed of the episode to play")
    p.add_argument("--step", type=int, default=2, help="decisions to play (greedy) before drawing")
    p.add_argument("--out", default=None, help="PNG path (default: RUN_DIR/inspect_seed<S>_step<K>.png, or RUN_DIR/relevance.png)")
    p.add_argument("--relevance", action="store_true",
                   help="ROC AUC of A_c, GATv2 attention and inverse distance against SUMO's relevant HVs (leader, junction foes)")
    p.add_argument("--episodes", type=int, default=200, help="with --relevance: held-out episodes (default 200)")
    p.add_argument("--seed", type=int, default=0, help="with --relevance: evaluation seed")
    p.add_argument("--json", action="store_true", help="with --relevance: print the report as JSON")
    p.set_defaults(func=cmd_inspect)


def cmd_inspect(args) -> int:
    if args.relevance:
        from cgrl_sumo.experiments.relevance import format_report, inspect_relevance, public

        report, out = inspect_relevance(args.run_dir, episodes=args.episodes, seed=args.seed, out=args.out)
        if args.json:
            print_json(public(report))
        else:
            print(format_report(report))
            print(f"wrote {out} and {out.with_suffix('.json')}")
        return 0
    from cgrl_sumo.experiments.inspect import inspect_state

    print(f"wrote {inspect_state(args.run_dir, args.episode_seed, args.step, args.out)}")
    return 0
