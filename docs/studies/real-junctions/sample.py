"""Junctions drawn at random from the city nets SUMO's wheel ships (read where they are
installed, never copied): for each, ``cgrl-sumo scenario`` writes its tasks (the junction's
pedestrians and cyclists, the vehicle mix and the roads' speeds; its arms cut to ``--radius``
metres), and the ``constant``, ``gap`` and ``sumo`` drivers run the held-out episodes of
every task.

A junction is a candidate when ``cgrl-sumo junctions`` lists it (unsignalized, regulated,
three car arms or more, a movement from a minor arm). The draw is seeded (``--seed``, printed).
Each junction runs in a process of its own (one libsumo each); an exception is recorded with
its first line, not raised; a finished junction is not rerun.

    python docs/studies/real-junctions/sample.py /tmp/real-junctions --csv docs/data/real-junctions-sample.csv
    python docs/studies/real-junctions/sample.py --results-from docs/data/real-junctions-sample.csv
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

POLICIES = ("constant", "gap", "sumo")
COLUMNS = ("net", "junction", "type", "arms", "task", "origin", "destination", "policy", "episodes", "collision_pct",
           "arrival_pct", "avg_speed", "error", "collision_pct_pedestrian", "collision_pct_two_wheeler", "pedestrians", "cyclists",
           "speed_limit")


def city_nets_dir() -> Path:
    """Where SUMO's wheel installed its city nets (read in place, never copied)."""
    import sumo

    return Path(sumo.__file__).parent / "tools" / "game"


def city_nets() -> list[Path]:
    return sorted(city_nets_dir().rglob("*.net.xml*"))


def label(net: Path) -> str:
    """A net's name in the tables: its folder under tools/game and its file (two are osm.net.xml)."""
    return f"{net.parent.name}/{net.name}"


def candidates(nets: list[Path]) -> list[tuple[Path, str, str, int]]:
    """(net, junction, type, arms) of every junction that can be a task, net by net."""
    from cgrl_sumo.errors import InputError
    from cgrl_sumo.sim.junctions import task_junctions

    found = []
    for net in nets:
        try:
            found += [(net, j.id, j.type, len(j.arms)) for j in task_junctions(net)]
        except InputError:  # a file sumolib cannot read as a road net
            continue
    return found


def run_junction(net: str, junction: str, kind: str, arms: int, out: str, episodes: int, radius: float | None = None) -> list[dict]:
    """Write the junction's tasks, run every driver on each; one row per (task, driver), or one
    row with the reason when no task could be written. Runs in its own process."""
    from cgrl_sumo.errors import InputError
    from cgrl_sumo.mdp.simulate import simulate_policy, try_episodes
    from cgrl_sumo.sim.junctions import LADDER_SHARE, write_scenarios
    from cgrl_sumo.sim.scenario import TASKS, load_scenario

    folder = Path(out) / label(Path(net)).replace("/", "--") / junction.replace("/", "_")
    base = {"net": label(Path(net)), "junction": junction, "type": kind, "arms": arms}
    skipped: list[tuple[str, str]] = []
    try:
        written = sorted(p for p in folder.glob("*.xml") if not p.name.endswith(".net.xml")) or [
            p for p in write_scenarios(Path(net), junction, folder, TASKS, skipped, radius=radius, check=try_episodes)]
    except InputError as error:
        return [base | {"task": "", "origin": "", "destination": "", "policy": "", "episodes": 0, "collision_pct": "",
                        "arrival_pct": "", "avg_speed": "", "error": str(error).split(": ", 2)[-1]}]
    rows = [base | {"task": task, "origin": "", "destination": "", "policy": "", "episodes": 0, "collision_pct": "",
                    "arrival_pct": "", "avg_speed": "", "error": "not written: " + reason.split(": ", 2)[-1]} for task, reason in skipped]
    for path in written:
        scenario = load_scenario(path)
        for policy in POLICIES:
            row = base | {"task": scenario.task, "origin": scenario.ego.origin, "destination": scenario.ego.destination,
                          "policy": policy, "episodes": episodes, "pedestrians": int(scenario.pedestrians.enabled),
                          "cyclists": int(scenario.cyclists.enabled), "speed_limit": round(max(scenario.ego.target_speeds) / LADDER_SHARE, 2)}
            try:
                s = simulate_policy(scenario, policy, episodes, heldout=True)
                row |= {"collision_pct": round(s["collision_pct"], 2), "arrival_pct": round(s["arrival_pct"], 2),
                        "avg_speed": round(s["avg_speed"], 3), "error": "",
                        "collision_pct_pedestrian": round(s["collision_pct_by_type"]["pedestrian"], 2),
                        "collision_pct_two_wheeler": round(s["collision_pct_by_type"]["two_wheeler"], 2)}
            except Exception as error:  # noqa: BLE001  (the point: any exception is a row, not a crash)
                first = str(error).strip().splitlines()[0] if str(error).strip() else ""
                row |= {"collision_pct": "", "arrival_pct": "", "avg_speed": "", "error": f"{type(error).__name__}: {first}"}
            rows.append(row)
    return rows


def table(rows: list[dict]) -> str:
    """A line per junction and task: its road users (P pedestrians, C cyclists) and speed
    limit, each driver's C.R. (of it, on pedestrians), and whether SUMO's driver collides no
    more than ``constant`` (within the two rates' 95 % intervals)."""
    lines = ["| net | junction | type | arms | task | users | limit m/s | `constant` C.R. % (persons) | `gap` C.R. % (persons) "
             "| `sumo` C.R. % (persons) | sumo <= constant | note |",
             "| --- | --- | --- | ---: | --- | --- | ---: | ---: | ---: | ---: | --- | --- |"]
    keys = list(dict.fromkeys((r["net"], r["junction"], r["task"]) for r in rows))
    for net, junction, task in keys:
        mine = [r for r in rows if (r["net"], r["junction"], r["task"]) == (net, junction, task)]
        first = mine[0]
        by = {r["policy"]: r for r in mine if r["policy"]}
        notes = sorted({r["error"] for r in mine if r["error"]})
        cells = [f"{float(by[p]['collision_pct']):.1f} ({float(by[p].get('collision_pct_pedestrian') or 0):.1f})"
                 if p in by and by[p]["collision_pct"] != "" else "-" for p in POLICIES]
        users = "".join(k for k, key in (("P", "pedestrians"), ("C", "cyclists")) if str(first.get(key, "")) == "1") or "-"
        limit = f"{float(first['speed_limit']):g}" if first.get("speed_limit") not in (None, "") else "-"
        verdict = ""
        if all(p in by and by[p]["collision_pct"] != "" for p in ("constant", "sumo")):
            n = int(by["sumo"]["episodes"])
            sumo, constant = float(by["sumo"]["collision_pct"]) / 100, float(by["constant"]["collision_pct"]) / 100
            width = 1.96 * np.sqrt(sumo * (1 - sumo) / n + constant * (1 - constant) / n)
            verdict = "yes" if sumo <= constant + width else "**no**"
        lines.append(f"| {net} | {junction} | {first['type']} | {first['arms']} | {task or '-'} | {users} | {limit} | " + " | ".join(cells)
                     + f" | {verdict} | {'; '.join(notes)} |")
    return "\n".join(lines)


def add_rows_arguments(parser: argparse.ArgumentParser) -> None:
    """The real-junction scripts' --csv and --results-from (gallery.py's too)."""
    parser.add_argument("--csv", default=None, help="write the rows here")
    parser.add_argument("--results-from", default=None, metavar="CSV", help="print the table of rows written before; run nothing")


def print_saved_rows(parser: argparse.ArgumentParser, args, table) -> bool:
    """With --results-from: prints ``table`` of its rows and says so (run nothing); without
    it, the output folder must be given."""
    if args.results_from:
        with open(args.results_from, newline="") as f:
            print(table(list(csv.DictReader(f))))
        return True
    if not args.out:
        parser.error("give the output folder, or --results-from")
    return False


def write_rows(path: str | None, rows: list[dict], columns) -> None:
    """The rows as a CSV at ``path`` (--csv), columns in that order; nothing without a path."""
    if path:
        with open(path, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", help="folder for the written scenarios and results (outside the repository)")
    parser.add_argument("--junctions", type=int, default=20)
    parser.add_argument("--episodes", type=int, default=200, help="held-out episodes per task and driver")
    parser.add_argument("--seed", type=int, default=0, help="the draw's seed")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--radius", type=float, default=100.0, help="[m] cut each junction's arms this far out (scenario --radius)")
    add_rows_arguments(parser)
    args = parser.parse_args()
    if print_saved_rows(parser, args, table):
        return
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pool_of = candidates(city_nets())
    rng = np.random.default_rng(args.seed)
    drawn = [pool_of[k] for k in sorted(rng.choice(len(pool_of), size=min(args.junctions, len(pool_of)), replace=False))]
    print(f"seed {args.seed}: {len(drawn)} of {len(pool_of)} candidate junctions in {len({c[0] for c in pool_of})} nets", flush=True)
    rows, start = [], time.perf_counter()
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=context, max_tasks_per_child=1) as pool:
        futures = {}
        for net, junction, kind, arms in drawn:
            done = out / f"{label(net).replace('/', '--')}--{junction.replace('/', '_')}.json"
            if done.is_file():
                rows += json.loads(done.read_text())
                continue
            futures[pool.submit(run_junction, str(net), junction, kind, arms, str(out), args.episodes, args.radius)] = done
        for future in as_completed(futures):
            found = future.result()
            futures[future].write_text(json.dumps(found))
            rows += found
            print(f"{len(rows)} rows, {time.perf_counter() - start:.0f} s: {found[0]['net']} {found[0]['junction']}", flush=True)
    order = {(label(n), j): k for k, (n, j, _, _) in enumerate(drawn)}
    rows.sort(key=lambda r: (order[(r["net"], r["junction"])], r["task"], r["policy"]))
    write_rows(args.csv, rows, COLUMNS)
    print(table(rows))


if __name__ == "__main__":
    main()
