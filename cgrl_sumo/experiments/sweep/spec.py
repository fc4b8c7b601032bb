"""A sweep's grid (sweep.json) and its cells."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from cgrl_sumo.config import split_settings
from cgrl_sumo.errors import InputError
from cgrl_sumo.learn.presets import LEARNER_PRESETS, MODELS
from cgrl_sumo.mdp.policies import REFERENCE_POLICIES
from cgrl_sumo.sim.scenario import TASKS

REFERENCES = ("constant",) + REFERENCE_POLICIES


@dataclass(frozen=True)
class SweepSpec:
    """The grid of one sweep; saved as sweep.json."""

    models: tuple[str, ...] = MODELS
    tasks: tuple[str, ...] = TASKS
    seeds: tuple[int, ...] = (0, 1, 2)
    backend: str = "sumo"
    episodes: int = 1000  # training episodes per cell (paper: 1000)
    eval_episodes: int = 2000  # held-out test episodes per cell (paper: 2000)
    preset: str = "default"  # learner preset of every cell
    settings: tuple[str, ...] = ()  # SECTION.FIELD=VALUE applied to every cell
    references: bool = True  # also run constant, gap (and sumo on the SUMO backend) per task
    checkpoint_every: int = 50  # [episodes] a killed cell loses at most this many

    def __post_init__(self) -> None:
        from cgrl_sumo.sim.backends import check_backend
        from cgrl_sumo.sim.scenario import task_name

        for model in self.models:
            if model not in MODELS:
                raise InputError(f"--models: unknown model {model!r} (known: {', '.join(MODELS)})")
        named: dict[str, str] = {}
        for task in self.tasks:  # a bundled task or a valid scenario file, each under its own name
            name = task_name(task)
            if name in named:
                raise InputError(f"--tasks: {named[name]} and {task} are both task {name!r} (the <scenario task=...> "
                                 "attribute, else the file name): their runs and rows would mix; give each its own")
            named[name] = task
        check_backend(self.backend, "--backend")
        if self.preset not in LEARNER_PRESETS:
            raise InputError(f"--preset: unknown preset {self.preset!r} (known: {', '.join(LEARNER_PRESETS)})")
        if not (self.models and self.tasks and self.seeds):
            raise InputError("sweep: empty grid (give at least one model, task and seed)")
        if self.episodes < 1 or self.eval_episodes < 1:
            raise InputError("--episodes/--eval-episodes: must be >= 1")

    def to_json(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


@dataclass(frozen=True)
class Cell:
    """One unit of work: a training run (``model``, ``seed``) or a reference (``policy``)."""

    task: str
    model: str = ""
    seed: int = 0
    policy: str = ""

    @property
    def name(self) -> str:
        """``<task>__<policy>`` or ``<task>__<model>__s<seed>``, by the task's name (a scenario
        path's ``<scenario task=...>``), as its results rows record it."""
        from cgrl_sumo.sim.scenario import task_name

        task = task_name(self.task)
        return f"{task}__{self.policy}" if self.policy else f"{task}__{self.model}__s{self.seed}"


def cells_of(spec: SweepSpec) -> list[Cell]:
    """Training cells first (the long ones), then the references."""
    cells = [Cell(task, model, seed) for seed in spec.seeds for task in spec.tasks for model in spec.models]
    if spec.references:
        policies = [p for p in REFERENCES if p != "sumo" or spec.backend == "sumo"]
        cells += [Cell(task, policy=policy) for task in spec.tasks for policy in policies]
    return cells


def spec_from(grid: dict | None = None, settings: list[str] = (), experiment: Path | str | None = None) -> SweepSpec:
    """A sweep's grid: an experiment file's ``[sweep]`` and settings sections (``experiment``,
    checked: :func:`~cgrl_sumo.config.read_experiment`), then the grid fields given (``grid``:
    a None value is not given), then ``--set`` pairs."""
    from cgrl_sumo.config import SCENARIO_SECTIONS, CausalConfig, LearnerConfig, ModelConfig, experiment_pairs, read_experiment

    classes = {"sweep": SweepSpec, "model": ModelConfig, "learner": LearnerConfig, "causal": CausalConfig} | SCENARIO_SECTIONS
    data = read_experiment(experiment, classes) if experiment else {}
    fields = data.get("sweep", {}) | {k: v for k, v in (grid or {}).items() if v is not None}
    fields["settings"] = experiment_pairs(data, skip=("sweep",)) + list(fields.get("settings", ())) + list(settings)
    return SweepSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()})


def settings_of(spec: SweepSpec) -> tuple[dict, dict]:
    """The grid's ``--set`` pairs as (train settings, scenario overrides)."""
    return split_settings(list(spec.settings), train=True)
