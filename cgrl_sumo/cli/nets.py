"""``build-net``, ``junctions``, ``scenario``: the nets and the tasks written from them."""

from __future__ import annotations

from cgrl_sumo.cli.common import print_json
from cgrl_sumo.errors import InputError
from cgrl_sumo.sim.scenario import TASKS


def add_build_net(sub) -> None:
    p = sub.add_parser("build-net", help="rebuild the bundled net (or yours) from plain-XML sources with netconvert")
    p.add_argument("--prefix", default=None, help="sources PREFIX.nod.xml, PREFIX.edg.xml[, PREFIX.typ.xml] (default: networks/intersection)")
    p.add_argument("--output", default=None, help="output .net.xml (default: PREFIX.net.xml, with --mixed PREFIX-mixed.net.xml)")
    p.add_argument("--mixed", action="store_true", help="the mixed tasks' net: sidewalks on every arm and the crossings of "
                                                        "PREFIX.crossings.xml")
    p.set_defaults(func=cmd_build_net)


def cmd_build_net(args) -> int:
    from pathlib import Path

    from cgrl_sumo.sim.network import build_net
    from cgrl_sumo.sim.scenario import NETWORK_DIR

    output = args.output
    installed = any(part.endswith("-packages") for part in NETWORK_DIR.parts)
    if output is None and args.prefix is None and installed:
        output = Path.cwd() / f"intersection{'-mixed' if args.mixed else ''}.net.xml"  # an installed wheel: never write into site-packages
    output = build_net(args.prefix, output, args.mixed) if args.prefix else build_net(output=output, mixed=args.mixed)
    print(f"wrote {output}")
    return 0


def add_junctions(sub) -> None:
    p = sub.add_parser("junctions", help="the junctions of a net that can be tasks: type, and per arm its bearing, priority, "
                                         "lanes, speed limit, length and the left/straight/right movements from it")
    p.add_argument("net", help="a SUMO .net.xml (an OpenStreetMap import included)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_junctions)


def cmd_junctions(args) -> int:
    from pathlib import Path

    from cgrl_sumo.sim.junctions import format_junctions, task_junctions

    net = Path(args.net)
    if not net.is_file():
        raise InputError(f"{net}: net: not found")
    found = task_junctions(net)
    if args.json:
        print_json({"net": str(net), "junctions": [j.to_json() for j in found]})
    else:
        print(format_junctions(net, found), end="")
    return 0


def add_scenario(sub) -> None:
    p = sub.add_parser("scenario", help="write a scenario XML per task at a junction of a net (from cgrl-sumo junctions), in the "
                                        "bundled tasks' schema: the ego on a minor arm, the junction as it is in its net")
    p.add_argument("net", help="a SUMO .net.xml")
    p.add_argument("--junction", required=True, help="the junction's id")
    p.add_argument("--out", required=True, help="folder for the scenario files")
    p.add_argument("--task", default="all", choices=(*TASKS, "all"), help="which task (default: all the junction has)")
    p.add_argument("--radius", type=float, default=None,
                   help="[m] also cut the junction's arms up to this far out into a net of their own, beside the scenarios, "
                        "which then use it (its right of way checked against the city's, link by link)")
    p.add_argument("--cars-only", action="store_true", help="the car tasks' traffic: no pedestrians, cyclists or vehicle mix, "
                                                            "the bundled speeds (default: the road users and speeds of the net)")
    p.set_defaults(func=cmd_scenario)


def cmd_scenario(args) -> int:
    from pathlib import Path

    from cgrl_sumo.sim.junctions import cut_name, write_scenarios

    net = Path(args.net)
    if not net.is_file():
        raise InputError(f"{net}: net: not found")
    tasks, skipped = (TASKS, []) if args.task == "all" else ((args.task,), None)
    from cgrl_sumo.mdp.simulate import try_episodes

    written = write_scenarios(net, args.junction, Path(args.out), tasks, skipped, radius=args.radius, cars_only=args.cars_only,
                              check=try_episodes)
    for task, reason in skipped or []:
        print(f"skipped {task}: {reason}")
    if args.radius is not None:
        print(f"wrote {Path(args.out) / cut_name(args.junction)} (junction {args.junction} and its arms up to {args.radius:g} m)")
    for path in written:
        print(f"wrote {path}")
        print(f"  cgrl-sumo simulate --scenario {path} --policy gap --episodes 20")
        print(f"  cgrl-sumo train --scenario {path}")
    from cgrl_sumo.sim.scenario import load_scenario

    if args.radius is None and any(load_scenario(path).pedestrians.enabled for path in written):
        print("note: with pedestrians every reset reloads the net; on a city net, --radius 100 (its arms cut into a net of "
              "their own) makes an episode many times faster")
    return 0
