"""The frontier of what the observation allows: per task, C.R. against A.V. (and
arrival) of the ``gap`` rule over a grid of its safe distance and horizon, of ``constant``
and ``sumo``, and of every learner cell of one or more sweeps with its seed spread, all on
the same held-out episodes (the seeds of ``evaluate --seed 0``).

The rule's points are cached as one JSON each under ``cache`` (a rerun computes only the
missing ones, so the command resumes), each with a digest of the scenario file and its net:
a point cached for another version of either is computed again. They run over ``workers`` spawned processes, one SUMO
each (default ``runs/frontier-cache``). ``cgrl-sumo frontier SWEEP ... --out docs/figures`` writes ``frontier-<task>.png`` and
``frontier-<task>.md`` (every point as a table row); with ``--backend highway``,
``frontier-highway-<task>.*``, and only the sweeps' rows evaluated on highway-env.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from cgrl_sumo.errors import InputError
from cgrl_sumo.files import write_json, write_text
from cgrl_sumo.sim.scenario import TASKS, load_scenario, task_name

RULES = ("gap", "gap-route")  # the gap rule predicting HVs at constant velocity, and along their lanes
DISTANCES = (2.0, 3.0, 4.5, 6.0)  # [m] the gap rule's safe distance
HORIZONS = (2.5, 4.0, 6.0)  # [s] its prediction horizon
KEYS = ("collision_pct", "collision_pct_ci95", "arrival_pct", "avg_speed", "avg_reward")


@dataclass(frozen=True)
class Point:
    """One policy's reading on a task: a rule setting, a reference or a learner over seeds."""

    kind: str  # "gap", "reference", "learner" or "paper" (its Table III; its seeds not given: 0)
    label: str
    collision_pct: float
    avg_speed: float
    arrival_pct: float
    collision_spread: float = 0.0  # learners: half the min-max range over seeds; the rule: the 95 % CI
    speed_spread: float = 0.0
    seeds: int = 1
    eval_episodes: int = 0


def _rule_job(task: str, policy: str, distance: float, horizon: float, episodes: int, backend: str) -> dict:
    """One rule point (top level: it runs in a spawned process)."""
    from cgrl_sumo.mdp.simulate import simulate_policy

    options = {"horizon": horizon, "safe_distance": distance} if policy in RULES else {}
    if policy == "gap-route":  # the gap rule predicting each HV along its lane (GapAcceptance's prediction="route")
        options["prediction"] = "route"
    summary = simulate_policy(task, "gap" if policy in RULES else policy, episodes, 0, backend, heldout=True, **options)
    return {k: summary[k] for k in KEYS} | {"task": task, "policy": policy, "distance": distance, "horizon": horizon,
                                             "episodes": episodes, "backend": backend}


def _job_name(task: str, policy: str, distance: float, horizon: float, episodes: int, backend: str) -> str:
    setting = f"_d{distance:g}_h{horizon:g}" if policy in RULES else ""
    return f"{backend}__{task_name(task)}__{policy}{setting}__n{episodes}.json"


def scenario_digest(task: str) -> str:
    """What a cached point was computed on: the scenario file and its net, hashed (an edited
    scenario or net, or another file of the same task name, is not the cached one)."""
    scenario = load_scenario(task)
    return hashlib.sha256(scenario.path.read_bytes() + b"\0" + scenario.net_file.read_bytes()).hexdigest()[:16]


def _cached(path: Path, digest: str) -> dict | None:
    """The point cached at ``path`` for the scenario of ``digest``, else None."""
    try:
        point = json.loads(path.read_text())
        return point if point.get("scenario_digest") == digest else None
    except (OSError, ValueError, AttributeError):
        return None  # absent, unreadable or not a point: computed again


def rule_points(tasks: list[str], episodes: int, cache: Path, backend: str = "sumo", distances=DISTANCES, horizons=HORIZONS,
                workers: int = 1, progress: bool = True, route: bool = False) -> dict[str, list[dict]]:
    """The rule grid and the references per task, computed where not cached for the task's
    scenario as it is now; ``route``: the grid of the route-predicting rule too."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    cache.mkdir(parents=True, exist_ok=True)
    digests = {task: scenario_digest(task) for task in tasks}
    jobs = []
    for task in tasks:
        jobs += [(task, rule, d, h, episodes, backend) for rule in RULES[: 1 + route] for d in distances for h in horizons]
        jobs += [(task, p, 0.0, 0.0, episodes, backend) for p in ("constant", "sumo") if p != "sumo" or backend == "sumo"]
    points = {job: _cached(cache / _job_name(*job), digests[job[0]]) for job in jobs}
    todo = [job for job in jobs if points[job] is None]
    stale = sum((cache / _job_name(*job)).is_file() for job in todo)
    if progress and todo:
        print(f"frontier: {len(jobs) - len(todo)} of {len(jobs)} points cached, {len(todo)} to run on {workers} process(es)"
              + (f" ({stale} of them cached for another version of the scenario or its net: computed again)" if stale else ""),
              file=sys.stderr, flush=True)

    def save(job, point):
        points[job] = point | {"scenario_digest": digests[job[0]]}
        write_json(cache / _job_name(*job), points[job])

    if workers == 1:
        for k, job in enumerate(todo):
            save(job, _rule_job(*job))
            if progress:
                print(f"frontier: {k + 1}/{len(todo)} {_job_name(*job)}", file=sys.stderr, flush=True)
    elif todo:
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(_rule_job, *job): job for job in todo}
            for k, future in enumerate(as_completed(futures)):
                save(futures[future], future.result())
                if progress:
                    print(f"frontier: {k + 1}/{len(todo)} {_job_name(*futures[future])}", file=sys.stderr, flush=True)
    by_task: dict[str, list[dict]] = {}
    for job in jobs:
        by_task.setdefault(job[0], []).append(points[job])
    return by_task


def learner_points(sweeps: list[tuple[str, Path]], task: str, backend: str = "sumo") -> list[Point]:
    """Every learner of the sweeps on a task, evaluated on ``backend``, mean over its finished
    seeds, spread = half the min-max range."""
    points = []
    for label, sweep in sweeps:
        path = sweep / "results.csv"
        if not path.is_file():
            raise InputError(f"{path}: sweep: results.csv not found (run the sweep first)")
        with path.open() as stream:
            rows = [r for r in csv.DictReader(stream) if r["kind"] == "model" and r["task"] == task_name(task)
                    and r["backend"] == backend]
        for model in dict.fromkeys(r["model"] for r in rows):
            mine = [r for r in rows if r["model"] == model]
            cr = [float(r["collision_pct"]) for r in mine]
            av = [float(r["avg_speed"]) for r in mine]
            arrival = [float(r["arrival_pct"]) for r in mine]
            points.append(Point("learner", f"{label}: {model}" if label else model, sum(cr) / len(cr), sum(av) / len(av),
                                sum(arrival) / len(arrival), (max(cr) - min(cr)) / 2, (max(av) - min(av)) / 2, len(mine),
                                int(mine[0]["eval_episodes"])))
    return points


def paper_points(task: str) -> list[Point]:
    """The paper's Table III CGRL and GCN-GAT-D3QN on a bundled task (highway-env, its own
    traffic): drawn beside highway-env's front; the paper gives no spread and no arrival rate (NaN: blank in the table)."""
    from cgrl_sumo.experiments.sweep.results import PAPER_TABLE3

    if task_name(task) not in TASKS:
        return []
    column = TASKS.index(task_name(task))
    return [Point("paper", f"paper: {model} (its traffic)", PAPER_TABLE3[model][column][0], PAPER_TABLE3[model][column][2],
                  math.nan, collision_spread=math.nan, speed_spread=math.nan, seeds=0, eval_episodes=2000)
            for model in ("gcn-gat-d3qn", "cgrl")]


def rule_front(points: list[Point]) -> list[Point]:
    """The non-dominated rule points (no other is both safer and faster), by speed."""
    front = [p for p in points if not any(q.collision_pct <= p.collision_pct and q.avg_speed >= p.avg_speed
                                          and (q.collision_pct, q.avg_speed) != (p.collision_pct, p.avg_speed) for q in points)]
    return sorted(front, key=lambda p: p.avg_speed)


def front_at(front: list[Point], speed: float) -> float:
    """The front's C.R. at an A.V., linearly between its points (NaN outside them)."""
    for a, b in zip(front, front[1:]):
        if a.avg_speed <= speed <= b.avg_speed:
            t = (speed - a.avg_speed) / (b.avg_speed - a.avg_speed) if b.avg_speed > a.avg_speed else 0.0
            return a.collision_pct + t * (b.collision_pct - a.collision_pct)
    return math.nan


def _points_of(rows: list[dict]) -> tuple[list[Point], list[Point]]:
    rules, references = [], []
    for r in rows:
        if r["policy"] in RULES:
            rules.append(Point(r["policy"], f"{r['policy']} {r['distance']:g} m / {r['horizon']:g} s", r["collision_pct"],
                               r["avg_speed"], r["arrival_pct"], r["collision_pct_ci95"], 0.0, 1, r["episodes"]))
        else:
            references.append(Point("reference", r["policy"], r["collision_pct"], r["avg_speed"], r["arrival_pct"],
                                    r["collision_pct_ci95"], 0.0, 1, r["episodes"]))
    return rules, references


def plot_frontier(task: str, rules: list[Point], references: list[Point], learners: list[Point], out: Path,
                  backend: str = "sumo", paper: list[Point] = ()) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cgrl_sumo.experiments.plot import save_figure

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    route = [p for p in rules if p.kind == "gap-route"]
    rules = [p for p in rules if p.kind == "gap"]
    front, route_front = rule_front(rules), rule_front(route)
    for ax, (key, name) in zip(axes, (("avg_speed", "A.V. m/s"), ("arrival_pct", "arrival %"))):
        ax.scatter([getattr(p, key) for p in rules], [p.collision_pct for p in rules], c="0.55", s=18, label="gap rule (distance / horizon)")
        for p in rules:
            ax.annotate(p.label.removeprefix("gap "), (getattr(p, key), p.collision_pct), fontsize=6, color="0.4",
                        xytext=(3, 2), textcoords="offset points")
        if route:
            ax.scatter([getattr(p, key) for p in route], [p.collision_pct for p in route], s=18, facecolors="none",
                       edgecolors="0.3", label="gap rule, HVs along their lanes (prediction=route)")
            for p in route:
                ax.annotate(p.label.removeprefix("gap-route "), (getattr(p, key), p.collision_pct), fontsize=6, color="0.25",
                            xytext=(3, -7), textcoords="offset points")
        if key == "avg_speed":
            ax.plot([p.avg_speed for p in front], [p.collision_pct for p in front], color="0.55", lw=1, ls="--", label="the rule's front")
            if route:
                ax.plot([p.avg_speed for p in route_front], [p.collision_pct for p in route_front], color="0.3", lw=1, ls=":",
                        label="the route rule's front")
        for p, marker in zip(references, ("s", "D")):
            ax.scatter(getattr(p, key), p.collision_pct, marker=marker, s=40, color="k", label=p.label, zorder=3)
        colours = [c for k, c in enumerate(plt.cm.tab10.colors) if k != 7] + list(plt.cm.Dark2.colors)  # never the rule's grey
        for p, colour in zip(learners, colours * 3):
            xerr = p.speed_spread if key == "avg_speed" else None
            ax.errorbar(getattr(p, key), p.collision_pct, xerr=xerr, yerr=p.collision_spread, fmt="o", ms=5, capsize=2, color=colour,
                        label=f"{p.label} ({p.seeds} seed{'s' if p.seeds > 1 else ''}, n={p.eval_episodes})", zorder=4)
        if key == "avg_speed":
            for p, marker in zip(paper, ("^", "*")):
                ax.scatter(p.avg_speed, p.collision_pct, marker=marker, s=60, facecolors="none", edgecolors="k", label=p.label, zorder=3)
        ax.set(xlabel=name, ylabel="C.R. %", title=f"{task_name(task)} ({backend}): C.R. against {name}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, loc="upper left")
    episodes = rules[0].eval_episodes if rules else 0
    fig.suptitle(f"{task_name(task)} on {backend}: the gap rule's grid and references on {episodes} held-out episodes, learners on the first n "
                 "of the same (mean over seeds, bars half the seed range)", fontsize=9)
    return save_figure(fig, out, dpi=110)


def frontier_table(task: str, rules: list[Point], references: list[Point], learners: list[Point], backend: str = "sumo",
                   paper: list[Point] = ()) -> str:
    front = rule_front([p for p in rules if p.kind == "gap"])
    route_front = rule_front([p for p in rules if p.kind == "gap-route"])
    lines = [f"# Frontier on {task_name(task)} ({backend})", "",
             "C.R. / A.V. / arrival on the held-out episodes of `evaluate --seed 0`; `front C.R.` is the gap rule's "
             "front at the point's A.V. (linear between its points; blank outside them)"
             + ("; `route front C.R.` that of the gap rule predicting HVs along their lanes (`gap-route`)." if route_front else "."), "",
             "| policy | kind | seeds | episodes | C.R. % | +- | A.V. m/s | arrival % | front C.R. at its A.V. |"
             + (" route front C.R. |" if route_front else ""),
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |" + (" --- |" if route_front else "")]
    for p in references + sorted(rules, key=lambda p: (p.kind, p.avg_speed)) + learners + list(paper):
        cells = (p.collision_spread, p.arrival_pct, front_at(front, p.avg_speed), front_at(route_front, p.avg_speed))
        spread, arrival, front_cr, route_cr = ("" if math.isnan(v) else f"{v:.{digits}f}" for v, digits in zip(cells, (2, 1, 2, 2)))
        lines.append(f"| {p.label} | {p.kind} | {p.seeds or ''} | {p.eval_episodes} | {p.collision_pct:.2f} | {spread} | "
                     f"{p.avg_speed:.2f} | {arrival} | {front_cr} |" + (f" {route_cr} |" if route_front else ""))
    return "\n".join(lines) + "\n"


def published_rule_points(table: Path, kind: str = "gap") -> list[Point]:
    """The rows of one rule (``kind``: ``gap`` or ``gap-route``) of a table :func:`frontier_table`
    wrote (``frontier-<task>.md``): its points to their two decimals, so its front can be read
    without the rule cache."""
    points = []
    for line in Path(table).read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 8 and cells[1] == kind:
            points.append(Point(cells[1], cells[0], float(cells[4]), float(cells[6]), float(cells[7]), float(cells[5]), 0.0, 1,
                                int(cells[3])))
    return points


def published_points(table: Path) -> tuple[list[Point], list[Point]]:
    """(rule points of both rules, references) of a table :func:`frontier_table` wrote, to its
    two decimals: a figure redrawn with other learners needs no rule cache."""
    if not Path(table).is_file():
        raise InputError(f"{table}: --rules-from: no such frontier table (cgrl-sumo frontier writes frontier-<task>.md)")
    references = []
    for line in Path(table).read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 8 and cells[1] == "reference":
            references.append(Point("reference", cells[0], float(cells[4]), float(cells[6]), float(cells[7]), float(cells[5]), 0.0, 1,
                                    int(cells[3])))
    return published_rule_points(table, "gap") + published_rule_points(table, "gap-route"), references


def frontier(sweeps: list[str], out: Path, tasks: list[str] | None = None, episodes: int = 2000, cache: Path | None = None,
             workers: int = 1, backend: str = "sumo", distances=DISTANCES, horizons=HORIZONS, progress: bool = True,
             route: bool = False, rules_from: Path | None = None) -> list[Path]:
    """Writes frontier-<task>.png and .md for each task (frontier-<backend>-<task> off SUMO; only
    the sweeps' rows evaluated on ``backend`` drawn); returns the figures' paths. ``route``:
    the grid of the gap rule predicting HVs along their lanes too (``gap-route``).
    ``rules_from``: a folder of frontier tables written before, whose rule and reference
    points are read instead of computed (the same scenarios and held-out episodes)."""
    from cgrl_sumo.sim.backends import check_backend
    from cgrl_sumo.sim.scenario import resolve_path

    check_backend(backend, "--backend")
    if workers < 1 or episodes < 1:
        raise InputError("--workers/--episodes: must be >= 1")
    for task in tasks or TASKS:
        resolve_path(task)
    labelled = []
    for item in sweeps:
        label, sep, path = item.partition("=")
        labelled.append((label if sep else "", Path(path if sep else item)))
    for _, path in labelled:
        if not (path / "results.csv").is_file():
            raise InputError(f"{path / 'results.csv'}: sweep: results.csv not found (run the sweep first)")
        with (path / "results.csv").open() as stream:
            backends = {r["backend"] for r in csv.DictReader(stream) if r["kind"] == "model"}
        if progress and backend not in backends:  # drawn without learners: say why
            print(f"frontier: {path}: no learner evaluated on {backend} (its rows: {', '.join(sorted(backends)) or 'none'})",
                  file=sys.stderr, flush=True)
    tasks = list(tasks or TASKS)
    stem_of = lambda task: task_name(task) if backend == "sumo" else f"{backend}-{task_name(task)}"  # beside SUMO's in one folder
    if rules_from is not None:
        published = {task: published_points(Path(rules_from) / f"frontier-{stem_of(task)}.md") for task in tasks}
    else:
        cache = Path(cache) if cache else Path("runs") / "frontier-cache"  # beside the runs: never in the figures' folder
        rows = rule_points(tasks, episodes, cache, backend, distances, horizons, workers, progress, route)
        published = {task: _points_of(rows[task]) for task in tasks}
    written = []
    Path(out).mkdir(parents=True, exist_ok=True)
    for task in tasks:
        rules, references = published[task]
        learners = learner_points(labelled, task, backend)
        stem = stem_of(task)
        paper = paper_points(task) if backend == "highway" else []  # the paper's simulator, not its traffic
        write_text(Path(out) / f"frontier-{stem}.md", frontier_table(task, rules, references, learners, backend, paper))
        written.append(plot_frontier(task, rules, references, learners, Path(out) / f"frontier-{stem}.png", backend, paper))
    return written
