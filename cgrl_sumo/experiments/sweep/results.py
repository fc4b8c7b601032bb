"""A cell's typed result row, results.csv, and table3.md with the paper's numbers beside."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict, dataclass, fields
from functools import partial
from pathlib import Path

import numpy as np

from cgrl_sumo.errors import InputError
from cgrl_sumo.experiments.sweep.spec import REFERENCES, Cell, SweepSpec
from cgrl_sumo.files import write_json, write_text
from cgrl_sumo.sim.scenario import BUNDLED_TASKS, TASKS
from cgrl_sumo.stats import mean_ci

RESULT = "result.json"
IMPORTED = "imported"  # rows of results.csv files run elsewhere, one JSON per cell (--results-from)
RESULT_COLUMNS = (
    "kind", "model", "task", "seed", "backend", "collision_pct", "arrival_pct", "avg_reward", "avg_speed",
    "crossing_time", "train_episodes", "eval_episodes", "wall_time",
)
COMPUTE_COLUMNS = ("kernel", "cpu")  # how a learner cell was computed (empty in rows written before they were kept)
# a learner's demonstration episodes (learner.demo_episodes), its budget beside train_episodes
# (0 in rows written before it was kept)
BUDGET_COLUMNS = ("demo_episodes",)
# the C.R. by the kind of road user hit (config.road_users.KINDS; empty in rows written before it was kept)
BY_TYPE_COLUMNS = ("collision_pct_car", "collision_pct_heavy", "collision_pct_two_wheeler", "collision_pct_pedestrian")
# Table III of the paper (highway-env): C.R. %, A.R., A.V. m/s per task.
PAPER_TABLE3 = {
    "gcn-dqn": ((27.40, 4.79, 7.71), (15.45, 5.48, 7.69), (12.40, 5.86, 8.60)),
    "gcn-double-dqn": ((24.65, 4.96, 7.72), (18.40, 5.27, 7.75), (12.05, 6.05, 8.45)),
    "gcn-dueling-dqn": ((23.25, 5.05, 7.70), (16.60, 5.39, 7.71), (9.80, 6.74, 8.37)),
    "gcn-d3qn": ((22.35, 5.13, 7.76), (14.20, 5.56, 7.73), (9.20, 6.98, 8.41)),
    "gat-d3qn": ((19.40, 5.25, 7.74), (17.00, 5.35, 7.78), (11.35, 6.21, 8.28)),
    "gcn-gat-d3qn": ((20.15, 5.36, 7.87), (14.45, 5.64, 7.85), (10.25, 6.46, 8.31)),
    "cgrl": ((13.50, 5.96, 7.81), (11.35, 6.12, 7.84), (7.00, 7.42, 8.46)),
}


@dataclass(frozen=True)
class ResultRow:
    """One finished cell: a learner (``model``, ``seed``) or a reference driver (``policy``)
    on a task, evaluated on the held-out seeds. Saved as the cell's JSON; results.csv keeps
    the earlier layout (a reference's policy under ``model``, its seed empty)."""

    kind: str  # "model" or "reference"
    task: str
    backend: str
    collision_pct: float
    arrival_pct: float
    avg_reward: float
    avg_speed: float
    crossing_time: float | None  # [s] None when no episode crossed
    train_episodes: int
    eval_episodes: int
    wall_time: float  # [s] training over every attempt plus the evaluation
    model: str = ""  # the learner's preset; "" for a reference
    policy: str = ""  # the reference driver; "" for a learner
    seed: int | None = None  # None for a reference
    run_dir: str = ""
    kernel: str = ""  # the fused kernel's name, "pure" for the pure PyTorch path, "" for a reference
    cpu: str = ""  # the CPU's model name
    demo_episodes: int = 0  # the demonstrator's episodes a learner trained on beside its own train_episodes
    # the C.R. by the kind of road user hit [%] (their sum is collision_pct); None where not recorded
    collision_pct_car: float | None = None
    collision_pct_heavy: float | None = None
    collision_pct_two_wheeler: float | None = None
    collision_pct_pedestrian: float | None = None

    @property
    def label(self) -> str:
        """The table row's name: the model, or the reference's policy."""
        return self.model or self.policy

    @classmethod
    def from_json(cls, data: dict) -> ResultRow:
        """A cell's JSON, also as written before the typed row (a reference's policy under
        ``model``, its seed ``""``)."""
        data = dict(data)
        if data.get("kind") == "reference" and not data.get("policy"):
            data["policy"], data["model"] = data.get("model", ""), ""
        if data.get("seed") in ("", None):
            data["seed"] = None
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})

    def to_json(self) -> dict:
        return asdict(self)

    def csv_row(self) -> dict:
        return {**asdict(self), "model": self.label, "seed": "" if self.seed is None else self.seed}


def collect(out: Path) -> list[ResultRow]:
    """Every finished cell of a sweep folder, its imported rows included."""
    paths = (sorted((out / "runs").glob(f"*/{RESULT}")) + sorted((out / "references").glob("*.json"))
             + sorted((out / IMPORTED).glob("*.json")))
    return [ResultRow.from_json(json.loads(p.read_text())) for p in paths]


_NUMBERS = ("collision_pct", "arrival_pct", "avg_reward", "avg_speed", "crossing_time", "wall_time")


def read_results_csv(path: Path, spec: SweepSpec, cells: list[Cell]) -> dict[Cell, ResultRow]:
    """The rows of a results.csv run elsewhere (another machine, an earlier run) that are cells of this grid,
    checked against it: its backend, training and held-out episode counts must be the grid's
    (a row that differs is one line naming the file, line and field). Rows of other models,
    tasks or seeds are left out. The CSV does not record the grid's preset or ``--set``
    pairs: those are the user's to match (the same command, run elsewhere)."""
    from cgrl_sumo.sim.scenario import task_name

    by_key = {(task_name(c.task), c.policy or c.model, None if c.policy else c.seed): c for c in cells}
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in RESULT_COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise InputError(f"{path}: column {missing[0]!r}: missing (expected a sweep's results.csv)")
            raw = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise InputError(f"{path}: --results-from: cannot be read ({getattr(error, 'strerror', None) or error})") from None
    found: dict[Cell, ResultRow] = {}
    for line, data in enumerate(raw, start=2):  # line 1 is the header
        number = partial(_number, path, line, data)
        if data["kind"] not in ("model", "reference"):
            raise InputError(f"{path}: line {line}: kind: {data['kind']!r} (expected model or reference)")
        seed = None if data["kind"] == "reference" else number("seed", int)
        cell = by_key.get((data["task"], data["model"], seed))
        if cell is None:
            continue
        expected = {"backend": spec.backend, "eval_episodes": spec.eval_episodes,
                    "train_episodes": 0 if cell.policy else spec.episodes}
        for field, value in expected.items():
            got = data[field] if field == "backend" else number(field, int)
            if got != value:
                raise InputError(f"{path}: line {line}: {field}: {got!r}, this grid's is {value!r}")
        if cell in found:
            raise InputError(f"{path}: line {line}: a second row for cell {cell.name}")
        row = {"kind": data["kind"], "task": data["task"], "backend": data["backend"], "seed": seed,
               "train_episodes": number("train_episodes", int), "eval_episodes": number("eval_episodes", int),
               "demo_episodes": number("demo_episodes", int) if data.get("demo_episodes") else 0,
               **{k: number(k) for k in _NUMBERS},
               **{k: number(k) for k in BY_TYPE_COLUMNS if data.get(k) not in (None, "")}}
        row["policy" if cell.policy else "model"] = data["model"]
        found[cell] = ResultRow.from_json(row)
    if raw and not found:  # most likely the wrong file, or another grid's tasks
        tasks, models = (", ".join(sorted({str(r.get(key)) for r in raw})) for key in ("task", "model"))
        raise InputError(f"{path}: --results-from: none of its {len(raw)} rows is a cell of this grid (its tasks: {tasks}; "
                         f"models: {models}; the grid's tasks: {', '.join(sorted({key[0] for key in by_key}))})")
    return found


def _number(path: Path, line: int, data: dict, field: str, kind=float):
    value = data[field]
    if value == "" and field == "crossing_time":  # no episode crossed
        return None
    try:
        return kind(value)
    except (TypeError, ValueError):  # TypeError: a short line (csv gives None)
        raise InputError(f"{path}: line {line}: {field}: {value!r} is not a number") from None


def write_imported(out: Path, rows: dict[Cell, ResultRow]) -> None:
    """The imported rows as IMPORTED/<cell>.json, so a rerun without --results-from still
    counts their cells finished; an existing file is kept."""
    for cell, row in rows.items():
        path = out / IMPORTED / f"{cell.name}.json"
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            write_json(path, row.to_json())


def write_results(out: Path, spec: SweepSpec) -> None:
    rows = collect(out)
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=RESULT_COLUMNS + COMPUTE_COLUMNS + BUDGET_COLUMNS + BY_TYPE_COLUMNS, extrasaction="ignore",
                            lineterminator="\n")
    writer.writeheader()
    for row in sorted(rows, key=lambda r: (r.kind, r.label, r.task, str(r.seed))):
        writer.writerow(row.csv_row())
    write_text(out / "results.csv", text.getvalue())
    imported = sum(json.loads(p.read_text()).get("kind") == "model" for p in (out / IMPORTED).glob("*.json"))
    write_text(out / "table3.md", table3_markdown(rows, spec, imported))


METRICS = (("collision_pct", "C.R. %", min), ("avg_reward", "A.R.", max), ("avg_speed", "A.V. m/s", max))


def _digits(key: str) -> int:
    return 1 if key == "collision_pct" else 2


def table3_markdown(rows: list[ResultRow], spec: SweepSpec, imported: int = 0) -> str:
    """Rows the models (and references), column groups the tasks: C.R. % / A.R. / A.V.; then
    arrival rates and the paper's own Table III. ``imported``: how many of the learner rows
    came from a results.csv run elsewhere (said in the header)."""
    tasks = [t for t in BUNDLED_TASKS if any(r.task == t for r in rows)] + sorted({r.task for r in rows} - set(BUNDLED_TASKS))
    learners = [r for r in rows if r.kind == "model"]
    models = [m for m in spec.models if any(r.model == m for r in learners)]
    references = sorted({r.policy for r in rows if r.kind == "reference"},
                        key=lambda p: REFERENCES.index(p) if p in REFERENCES else 99)
    lines = _table3_header(spec, tasks, learners, imported=imported)
    lines += _learner_lines(learners, models, tasks)
    lines += _reference_lines([r for r in rows if r.kind == "reference"], references, tasks)
    lines += _arrival_lines(rows, models + references, tasks)
    lines += _by_type_lines(rows, models + references, tasks)
    lines += _ranking_lines(learners)
    lines += _paper_lines()
    return "\n".join(lines) + "\n"


def _ranking_lines(learners: list[ResultRow]) -> list[str]:
    """rliable's IQM and CGRL's probability of improvement (:mod:`~cgrl_sumo.experiments.ranking`),
    where the models have 2+ seeds on every task; nothing otherwise."""
    from cgrl_sumo.experiments.ranking import ranking_markdown

    rows = [r.csv_row() for r in learners]
    try:
        text = ranking_markdown(rows, of="cgrl", strict=False)
    except InputError:  # one seed, or no task every model finished
        return []
    return ["", "Which model is better, and how sure (rliable):", "", *text.rstrip("\n").splitlines()]


def _table3_header(spec: SweepSpec, tasks: list[str], rows: list[ResultRow], imported: int = 0) -> list[str]:
    finished = len(rows)
    expected = len(spec.models) * len(spec.tasks) * len(spec.seeds)
    demos = sorted({r.demo_episodes for r in rows if r.demo_episodes})
    return [
        f"# Table III on the {spec.backend} backend",
        "",
        f"{spec.episodes} training episodes per cell"
        + (f" plus {'/'.join(map(str, demos))} demonstration episodes" if demos else "")
        + f", {spec.eval_episodes} held-out test episodes, "
        f"seeds {', '.join(map(str, spec.seeds))}, learner preset `{spec.preset}`"
        + (f", settings {' '.join(spec.settings)}" if spec.settings else "")
        + f". {finished} of {expected} learner cells finished"
        + (f" ({imported} of them imported from a results.csv run elsewhere)" if imported else "")
        + ("" if finished == expected else " (an entry without +- is one seed; rerun the same command to finish the rest)")
        + ". Mean +- 95% CI over seeds (Student t); best learner per column in bold; "
        "reference drivers below the rule (one run on the same held-out seeds).",
        "",
        "| model | " + " | ".join(f"{task} {label}" for task in tasks for _, label, _ in METRICS) + " |",
        "| --- |" + " --- |" * (len(tasks) * len(METRICS)),
    ]


def _learner_lines(learners: list[ResultRow], models: list[str], tasks: list[str]) -> list[str]:
    stats: dict[tuple[str, str, str], tuple[float, float, int]] = {}
    for model in models:
        for task in tasks:
            mine = [r for r in learners if r.model == model and r.task == task]
            for key, _, _ in METRICS:
                if mine:
                    mean, ci = mean_ci([float(getattr(r, key)) for r in mine])
                    stats[(model, task, key)] = (mean, ci, len(mine))
    best = {}
    for task in tasks:
        for key, _, pick in METRICS:
            values = [stats[(m, task, key)][0] for m in models if (m, task, key) in stats]
            if values:
                best[(task, key)] = pick(values)
    lines = []
    for model in models:
        cells = []
        for task in tasks:
            for key, _, _ in METRICS:
                if (model, task, key) not in stats:
                    cells.append("-")
                    continue
                mean, ci, n = stats[(model, task, key)]
                text = f"{mean:.{_digits(key)}f}" + (f" +- {ci:.{_digits(key)}f}" if n > 1 else "")
                cells.append(f"**{text}**" if abs(mean - best[(task, key)]) < 1e-9 else text)
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    return lines


def _reference_lines(references: list[ResultRow], policies: list[str], tasks: list[str]) -> list[str]:
    lines = []
    for policy in policies:
        cells = []
        for task in tasks:
            mine = [r for r in references if r.policy == policy and r.task == task]
            cells += [f"{float(getattr(mine[0], key)):.{_digits(key)}f}" if mine else "-" for key, _, _ in METRICS]
        lines.append(f"| *{policy}* (reference) | " + " | ".join(cells) + " |")
    return lines


def _arrival_lines(rows: list[ResultRow], labels: list[str], tasks: list[str]) -> list[str]:
    lines = ["", "Arrival rate % (mean over seeds), which the paper does not report:", "",
             "| model | " + " | ".join(tasks) + " |", "| --- |" + " --- |" * len(tasks)]
    for label in labels:
        cells = []
        for task in tasks:
            mine = [float(r.arrival_pct) for r in rows if r.label == label and r.task == task]
            cells.append(f"{sum(mine) / len(mine):.1f}" if mine else "-")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def _by_type_lines(rows: list[ResultRow], labels: list[str], tasks: list[str]) -> list[str]:
    """The C.R. by the kind of road user hit (mean over seeds), on the tasks where anything but
    a car was hit; nothing on car-only tasks."""
    mixed = [t for t in tasks if any(r.task == t and (r.collision_pct_two_wheeler or r.collision_pct_pedestrian or 0) > 0
                                     for r in rows)]
    if not mixed:
        return []
    lines = ["", "C.R. % by the road user hit, car / heavy / two-wheeler / pedestrian (mean over seeds):", "",
             "| model | " + " | ".join(mixed) + " |", "| --- |" + " --- |" * len(mixed)]
    for label in labels:
        cells = []
        for task in mixed:
            mine = [r for r in rows if r.label == label and r.task == task and r.collision_pct_car is not None]
            cells.append(" / ".join(f"{np.mean([getattr(r, k) for r in mine]):.1f}" for k in BY_TYPE_COLUMNS) if mine else "-")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def _paper_lines() -> list[str]:
    lines = ["", "The paper's Table III (highway-env, its own traffic; not the same task), for comparison:", "",
             "| model | " + " | ".join(f"{task} {label}" for task in TASKS for _, label, _ in METRICS) + " |",
             "| --- |" + " --- |" * 9]
    for model, groups in PAPER_TABLE3.items():
        lines.append(f"| {model} | " + " | ".join(f"{v:.2f}" for group in groups for v in group) + " |")
    return lines


def table3_brief(rows: list[ResultRow], spec: SweepSpec) -> str:
    """Table III in brief (the README's): per task the C.R. with its 95 % CI over seeds and the
    mean A.V.; the reference drivers below, SUMO's marked privileged."""
    tasks = [t for t in BUNDLED_TASKS if any(r.task == t for r in rows)] + sorted({r.task for r in rows} - set(BUNDLED_TASKS))
    learners = [r for r in rows if r.kind == "model"]
    models = [m for m in spec.models if any(r.model == m for r in learners)]
    lines = ["| model | " + " | ".join(f"{t} C.R. % | {t} A.V." for t in tasks) + " |", "| --- |" + " --- |" * (2 * len(tasks))]
    for model in models:
        cells = []
        for task in tasks:
            mine = [r for r in learners if r.model == model and r.task == task]
            if not mine:
                cells += ["-", "-"]
                continue
            mean, ci = mean_ci([float(r.collision_pct) for r in mine])
            cells += [f"{mean:.1f}" + (f" +- {ci:.1f}" if len(mine) > 1 else ""), f"{np.mean([float(r.avg_speed) for r in mine]):.2f}"]
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    references = [r for r in rows if r.kind == "reference"]
    for policy in sorted({r.policy for r in references}, key=lambda p: REFERENCES.index(p) if p in REFERENCES else 99):
        cells = []
        for task in tasks:
            mine = [r for r in references if r.policy == policy and r.task == task]
            cells += [f"{float(mine[0].collision_pct):.1f}", f"{float(mine[0].avg_speed):.2f}"] if mine else ["-", "-"]
        label = f"*{policy}*" + (" (privileged)" if policy == "sumo" else "")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
