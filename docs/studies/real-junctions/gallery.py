"""Four real junctions from the city nets SUMO's wheel ships (read where they are installed,
never copied), each as its left task: the reference drivers and two learners (gcn-gat-d3qn
and cgrl, 1000 episodes, seed 0) on its 2000 held-out episodes, and a frame of cgrl's policy.

The junctions are fixed (``GALLERY``), drawn from those of ``sample.py``'s table: two
priority junctions of four arms, one of three, one right-before-left of four, in three nets.
``cgrl-sumo scenario`` writes each task; ``cgrl-sumo sweep`` trains and evaluates them in
one grid (resumable: rerun the same command); ``cgrl-sumo render`` draws the frames.

    python docs/studies/real-junctions/gallery.py /tmp/gallery --csv docs/data/real-junctions-gallery.csv --figures docs/figures
    python docs/studies/real-junctions/gallery.py --results-from docs/data/real-junctions-gallery.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sample import add_rows_arguments, city_nets_dir, print_saved_rows, write_rows  # beside this script

GALLERY = (("DRT/osm.net.xml", "1652675108"), ("DRT/osm.net.xml", "38918537"), ("bs3d/bs.net.xml", "247378385"),
           ("A10KW/osm.net.xml", "2840903189"))
MODELS = ("gcn-gat-d3qn", "cgrl")
DRIVERS = ("constant", "gap", "sumo") + MODELS
COLUMNS = ("net", "junction", "task", "kind", "model", "seed", "collision_pct", "arrival_pct", "avg_reward", "avg_speed",
           "crossing_time", "train_episodes", "eval_episodes", "wall_time")


def scenarios(out: Path) -> list[tuple[str, str, Path]]:
    """(net label, junction, its left task's scenario XML), written once into ``out``."""
    from cgrl_sumo.sim.junctions import write_scenarios

    game = city_nets_dir()
    found = []
    for net, junction in GALLERY:
        folder = out / "scenarios" / f"{net.replace('/', '--')}--{junction}"
        written = sorted(folder.glob("*-left.xml"))
        if not written:
            written = write_scenarios(game / net, junction, folder, ("left",), cars_only=True)
            text = written[0].read_text()  # one grid of four left tasks: each its own task name
            written[0].write_text(text.replace('<scenario task="left">', f'<scenario task="{junction}-left">', 1))
        found.append((net, junction, written[0]))
    return found


def run(out: Path, workers: int, figures: Path | None) -> list[dict]:
    """The sweep of every junction's left task; the frames; one row per junction and driver."""
    from cgrl_sumo.experiments.render import render_episode
    from cgrl_sumo.experiments.sweep import SweepSpec, run_sweep
    from cgrl_sumo.experiments.sweep.results import collect
    from cgrl_sumo.sim.scenario import load_scenario

    tasks = scenarios(out)
    spec = SweepSpec(models=MODELS, tasks=tuple(str(path) for _, _, path in tasks), seeds=(0,), episodes=1000,
                     eval_episodes=2000)
    sweep = run_sweep(spec, out / "sweep", workers=workers)
    results = collect(sweep)  # the sweep's rows, as its results.csv holds them
    rows = []
    for net, junction, path in tasks:
        task = load_scenario(path).task
        rows += [{"net": net, "junction": junction} | r.csv_row() for r in results if r.task == task]
        if figures is not None:
            (cgrl,) = (r for r in results if r.task == task and r.model == "cgrl")
            print(render_episode(figures / f"gallery-{junction}.png", run=cgrl.run_dir))
    return rows


def table(rows: list[dict]) -> str:
    """A line per junction: each driver's C.R. % / A.V. m/s on its 2000 held-out episodes."""
    lines = ["| net | junction | " + " | ".join(f"`{d}` C.R. % / A.V." for d in DRIVERS) + " |",
             "| --- | --- | " + " | ".join("---:" for _ in DRIVERS) + " |"]
    for net, junction in dict.fromkeys((r["net"], r["junction"]) for r in rows):
        by = {r["model"]: r for r in rows if (r["net"], r["junction"]) == (net, junction)}
        cells = [f"{float(by[d]['collision_pct']):.1f} / {float(by[d]['avg_speed']):.2f}" if d in by else "-" for d in DRIVERS]
        lines.append(f"| {net} | {junction} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", help="folder for the scenarios, the sweep and its runs (outside the repository)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--figures", default=None, help="write each junction's frame here (gallery-<junction>.png)")
    add_rows_arguments(parser)
    args = parser.parse_args()
    if print_saved_rows(parser, args, table):
        return
    if args.figures and not Path(args.figures).is_dir():  # before the hour of training, not after it
        parser.error(f"--figures {args.figures}: no such folder")
    rows = run(Path(args.out).resolve(), args.workers, Path(args.figures) if args.figures else None)
    write_rows(args.csv, rows, COLUMNS)
    print(table(rows))


if __name__ == "__main__":
    main()
