"""``simulate``, ``render``, ``compare``: policies that are not learned, on one backend or both."""

from __future__ import annotations

from cgrl_sumo.cli.common import overrides_of, print_json, scenario_args
from cgrl_sumo.mdp.policies import POLICIES


def add_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="run a scripted or reference policy and print collision/arrival rates, return, speed")
    scenario_args(p)
    p.add_argument("--policy", default="constant", choices=POLICIES,
                   help="constant, accelerate, decelerate, random; references: gap (a gap-acceptance rule on the "
                        "observation), sumo (SUMO's own driver, --backend sumo only)")
    p.add_argument("--demand-sweep", type=float, nargs="+", default=None, metavar="MAIN_RATE",
                   help="run --policies at each main-road rate [veh/s per arm]; the minor rate keeps the scenario's "
                        "minor/main ratio")
    p.add_argument("--policies", nargs="+", default=["constant", "gap", "sumo"], choices=POLICIES,
                   help="with --demand-sweep: the policies to run (default: constant gap sumo)")
    p.add_argument("--tasks", nargs="+", default=None, help="with --demand-sweep: several scenarios, one figure column each")
    p.add_argument("--figure", default=None, help="with --demand-sweep: write the C.R./arrival figure to this PNG")
    p.add_argument("--calibrated", type=float, default=None, metavar="MAIN_RATE",
                   help="with --figure: mark this main-road rate as the calibrated point")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--heldout", action="store_true", help="use the evaluation seeds of 'evaluate --seed SEED' (a baseline on the same episodes)")
    p.add_argument("--gui", action="store_true", help="watch it in sumo-gui (TraCI)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_simulate)


def cmd_simulate(args) -> int:
    overrides = overrides_of(args)
    if args.demand_sweep:
        from cgrl_sumo.experiments.calibration import format_demand_rows, run_demand_sweep

        rows = run_demand_sweep(args.tasks or [args.scenario], args.demand_sweep, args.policies, args.episodes, args.seed,
                                args.backend, overrides, heldout=args.heldout, progress=not args.json, figure=args.figure,
                                calibrated=args.calibrated)
        if args.json:
            print_json(rows)
        else:
            print(format_demand_rows(rows))
            if args.figure:
                print(f"wrote {args.figure}")
        return 0
    from cgrl_sumo.mdp.simulate import format_summary, simulate_policy

    summary = simulate_policy(args.scenario, args.policy, args.episodes, args.seed, args.backend, overrides,
                              heldout=args.heldout, gui=args.gui)
    if args.json:
        print_json(summary | {"policy": args.policy, "backend": args.backend})
    else:
        print(f"{args.policy} policy on {args.scenario} ({args.backend})")
        print(format_summary(summary))
    return 0


def add_render(sub) -> None:
    p = sub.add_parser("render", help="one episode as a GIF (or .mp4, or the last frame as .png): a policy on a scenario, or a run's greedy policy")
    p.add_argument("run", nargs="?", default=None, help="a run folder (its greedy policy and scenario); omit for --policy")
    p.add_argument("--scenario", default="left", help="without a run: bundled task or scenario XML (default: left)")
    p.add_argument("--backend", default=None, help="sumo or highway (default: the run's, or sumo)")
    p.add_argument("--policy", default=None, help=f"without a run: {', '.join(POLICIES)} (default: constant)")
    p.add_argument("--episode-seed", type=int, default=0, help="the episode's seed (reset(seed=...))")
    p.add_argument("--hv-count", type=int, default=None, help="override the HV count")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="scenario overrides (repeatable)")
    p.add_argument("--out", required=True, help="output .gif, .mp4 or .png")
    p.set_defaults(func=cmd_render)


def cmd_render(args) -> int:
    """One episode as frames: a scripted policy on a scenario, or a run's greedy policy."""
    from cgrl_sumo.experiments.render import render_episode

    print(render_episode(args.out, run=args.run, policy=args.policy, scenario=args.scenario, backend=args.backend,
                         episode_seed=args.episode_seed, overrides=overrides_of(args)))
    return 0


def add_compare(sub) -> None:
    p = sub.add_parser("compare", help="the same scripted policy on SUMO and highway-env, side by side")
    scenario_args(p, backend=False)
    p.add_argument("--policy", default="constant", choices=[p for p in POLICIES if p != "sumo"])
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_compare)


def cmd_compare(args) -> int:
    from cgrl_sumo.mdp.simulate import compare_backends, format_comparison

    results = compare_backends(args.scenario, args.policy, args.episodes, args.seed, overrides_of(args))
    if args.json:
        print_json(results)
    else:
        print(f"{args.policy} policy on {args.scenario}, {args.episodes} episodes, same seeds on both backends")
        print(format_comparison(results))
    return 0
