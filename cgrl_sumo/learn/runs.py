"""Run folders: everything that is written to or read from one, in one place.

A run folder ``<out>/<backend>__<task>__<model>__s<seed>`` holds::

    config.json       the full resolved config (run, model, learner, causal), the scenario's
                      path, overrides and resolved values, the package and torch versions
    episodes.csv      one row per training episode (EPISODE_COLUMNS, CGRL adds CAUSAL_COLUMNS)
    checkpoint.pt     model, target, optimizer, replay buffer, RNG states, counters;
                      written atomically (a kill -9 mid-write leaves the previous one)
    evaluation/       results of ``cgrl-sumo evaluate``

The trainer (:mod:`cgrl_sumo.learn.train`) keeps only the training loop; evaluation, inspection
and the sweep read runs through this module.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import platform
from dataclasses import asdict
from pathlib import Path
from typing import Any

from cgrl_sumo.config import PRIVILEGED_MASKS, SCENARIO_SECTIONS, GraphConfig, LearnerConfig, TrainConfig, build, json_ready, override, to_dict
from cgrl_sumo.errors import InputError
from cgrl_sumo.files import replace_with, write_text
from cgrl_sumo.learn.presets import MODEL_PRESETS, learner_preset, preset
from cgrl_sumo.sim.scenario import Scenario, load_scenario
from cgrl_sumo.version import __version__

EPISODE_COLUMNS = (
    "episode", "return", "length", "crashed", "arrived", "mean_speed", "mean_loss", "mean_td_loss",
    "epsilon", "steps", "updates", "wall_time",
)
CAUSAL_COLUMNS = ("mi", "cmi", "sparsity", "vgae", "spread")
CHECKPOINT = "checkpoint.pt"
CONFIG = "config.json"
EXPERIMENT = "config.toml"  # the run as an experiment file (train --config)
LOG = "episodes.csv"


def make_train_config(model: str, run: dict[str, Any], settings: dict[str, Any] | None = None) -> TrainConfig:
    """The learner preset, the model preset, the run fields, then ``section.field=value`` settings."""
    values: dict[str, Any] = {f"run.{k}": v for k, v in run.items()} | {"run.model": model}
    for chosen in (learner_preset(run.get("preset", "default")), preset(model)):
        for section, fields in chosen.items():
            values |= {f"{section}.{k}": v for k, v in fields.items()}
    values |= settings or {}
    return override(TrainConfig(), values)


def experiment_train_config(model: str | None = None, run: dict[str, Any] | None = None, pairs: list[str] = (),
                            experiment: Path | str | None = None) -> tuple[TrainConfig, dict]:
    """The TrainConfig and scenario overrides of a run: an experiment file's sections
    (``experiment``, checked: :func:`~cgrl_sumo.config.read_experiment`), then the model and
    run fields given (``run``: a None value is not given), then ``--set`` pairs, each on top of
    the one before."""
    from cgrl_sumo.config import CausalConfig, LearnerConfig, ModelConfig, RunConfig, experiment_pairs, read_experiment, split_settings

    classes = {"run": RunConfig, "model": ModelConfig, "learner": LearnerConfig, "causal": CausalConfig} | SCENARIO_SECTIONS
    data = read_experiment(experiment, classes) if experiment else {}
    fields = data.get("run", {}) | {k: v for k, v in (run or {}).items() if v is not None}
    model = model or fields.get("model", RunConfig().model)  # make_train_config sets run.model to it
    settings, scenario_overrides = split_settings(experiment_pairs(data, skip=("run",)) + list(pairs), train=True)
    return make_train_config(model, fields, settings), scenario_overrides


def model_name(config: TrainConfig) -> str:
    """The model the resolved flags describe: a preset name when they match one (so a
    ``cgrl`` preset with ``model.causal=false`` is named ``gcn-gat-d3qn``), else the flags."""
    flags = (config.model.encoder, config.model.dueling, config.learner.double, config.model.causal)
    privileged = f"-{config.causal.mask}" if config.model.causal and config.causal.mask in PRIVILEGED_MASKS else ""
    for name, fields in MODEL_PRESETS.items():
        model, learner = fields["model"], fields["learner"]
        if (model["encoder"], model["dueling"], learner["double"], model.get("causal", False)) == flags:
            return name + privileged  # cgrl-oracle, cgrl-supervised: labelled wherever the run is named
    encoder, dueling, double, causal = flags
    head = "d3qn" if dueling and double else "dueling-dqn" if dueling else "double-dqn" if double else "dqn"
    return f"{encoder}{'-causal' if causal else ''}-{head}"


def run_name(config: TrainConfig, scenario: Scenario) -> str:
    """``<backend>__<task>__<model>[-<preset>]__s<seed>``, from the resolved config."""
    r = config.run
    model = model_name(config) + ("" if r.preset == "default" else f"-{r.preset}")
    return f"{r.backend}__{scenario.task}__{model}__s{r.seed}"


def scenario_of(config: TrainConfig, scenario_overrides: dict) -> Scenario:
    scenario = load_scenario(config.run.scenario)
    return scenario.with_overrides(**scenario_overrides) if scenario_overrides else scenario


def run_scenario(saved: dict, path: str | Path | None = None) -> Scenario:
    """The scenario a run was trained on (its file and overrides, from config.json), or
    ``path`` with the run's overrides. Its ``<graph>`` is always the one the run trained with
    (config.json's values; fields added since read as their defaults, the paper's
    observation), so the network's input stays what it learned on when a scenario file
    changes (the bundled tasks' observation did)."""
    scenario = load_scenario(path if path is not None else saved["scenario_path"])
    graph = (saved.get("scenario") or {}).get("graph")
    if isinstance(graph, dict):
        scenario = dataclasses.replace(scenario, graph=build(GraphConfig, graph, prefix="graph."))
    overrides = saved.get("scenario_overrides") or {}
    return scenario.with_overrides(**overrides) if overrides else scenario


def write_config(run_dir: Path, config: TrainConfig, scenario: Scenario, scenario_overrides: dict) -> None:
    import torch

    from cgrl_sumo.learn.nn.fused import kernel_record

    saved = {
        "run_name": run_dir.name,
        "train": to_dict(config),
        "scenario_path": str(scenario.path),
        "scenario_overrides": scenario_overrides,
        "scenario": {k: asdict(getattr(scenario, k)) for k in SCENARIO_SECTIONS}
        | {"task": scenario.task, "net_file": str(scenario.net_file), "junction": scenario.junction, "arm_length": scenario.arm_length},
        "versions": {"cgrl_sumo": __version__, "torch": torch.__version__, "python": platform.python_version()},
        "compute": kernel_record(),  # fused or pure, the kernel, the CPU, torch's MKL and vector ISA
    }
    write_text(run_dir / CONFIG, json.dumps(saved, indent=2, default=str))
    write_text(run_dir / EXPERIMENT, experiment_of(config, scenario, scenario_overrides))


def experiment_of(config: TrainConfig, scenario: Scenario, scenario_overrides: dict) -> str:
    """The run as an experiment file: ``cgrl-sumo train --config`` reads it back to the same run
    (its run fields, every model, learner and causal field resolved, and the scenario fields it
    overrode)."""
    from cgrl_sumo.config import experiment_text
    from cgrl_sumo.sim.scenario import BUNDLED_TASKS

    sections = {name: json_ready(asdict(getattr(config, name))) for name in ("run", "model", "learner", "causal")}
    if config.run.scenario not in BUNDLED_TASKS:  # a file: where it is, wherever the experiment file is read from
        sections["run"]["scenario"] = str(scenario.path)
    for key in scenario_overrides:  # the value the scenario resolved it to, typed
        section, _, field = key.partition("__")
        sections.setdefault(section, {})[field] = json_ready(getattr(getattr(scenario, section), field))
    return experiment_text(sections, header=f"cgrl-sumo {__version__}: `cgrl-sumo train --config THIS_FILE --out FOLDER` "
                                            "repeats this run")


# Fields added after runs were written with the behaviour they now make optional: a
# config.json without them reads as the version that wrote it, not as today's default.
LEGACY_FIELDS = {
    "causal": {"mask": "paper", "lambda_info": 1.0},
    "model": {"readout": "mean"},
    "learner": {"n_step": 1, "gradient_steps": 1, "collision_penalty": 0.0},
}


def read_run_config(run_dir: Path) -> tuple[TrainConfig, dict]:
    """The TrainConfig and the whole config.json of a run folder."""
    path = Path(run_dir) / CONFIG
    if not path.is_file():
        raise InputError(f"{path}: run folder: config.json not found (not a cgrl-sumo run)")
    try:
        saved = json.loads(path.read_text())
        train = dict(saved["train"])
        for section, fields in LEGACY_FIELDS.items():
            if isinstance(train.get(section), dict):
                train[section] = fields | train[section]
        if isinstance(train.get("learner"), dict):  # renamed fields under their names, retired ones at no effect dropped
            try:
                train["learner"] = LearnerConfig.from_saved(train["learner"])
            except KeyError as error:
                name = error.args[0]
                raise InputError(f"learner.{name}: {LearnerConfig.moved(name)}; this run was trained with it") from None
        config = build(TrainConfig, train)
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise InputError(f"{path}: config: cannot be read ({error})") from None
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
    return config, saved


def privileged_env(config: TrainConfig, training: bool = True) -> dict:
    """make_env's privileged options of a run: SUMO's relevance labels for the supervised
    mask (training only) and the oracle's edges (training and evaluation)."""
    mask = config.causal.mask if config.model.causal else ""
    return {"relevance": training and mask == "supervised", "oracle_edges": mask == "oracle"}


def snapshot_path(run_dir: Path, episode: int) -> Path:
    """Where a run keeps its online weights after ``episode`` episodes (``run.snapshots``)."""
    return Path(run_dir) / "snapshots" / f"episode-{episode:06d}.pt"


def save_checkpoint(state: dict, run_dir: Path) -> None:
    """Atomic: written beside, then renamed over the previous checkpoint."""
    import torch

    path = Path(run_dir) / CHECKPOINT
    replace_with(path, lambda tmp: torch.save(state, tmp))


def _safe_globals() -> list:
    """What a checkpoint may hold besides tensors and plain Python values: numpy arrays (the
    replay buffer), their dtypes, and ``bytes`` (an empty array's data). Nothing that can run code."""
    import numpy as np

    core = np._core if hasattr(np, "_core") else np.core  # numpy 2 renamed it
    dtypes = [getattr(np.dtypes, name) for name in ("Float32DType", "Float64DType", "UInt8DType", "Int64DType", "BoolDType")
              if hasattr(np, "dtypes")]  # numpy >= 1.25 pickles a dtype through its class
    return [core.multiarray._reconstruct, np.ndarray, np.dtype, bytes, *dtypes]


def load_checkpoint(path: Path) -> dict:
    """Reads a checkpoint as data: torch's ``weights_only`` unpickler with numpy's arrays
    allowed, so a file that holds anything else (code, other classes) is refused before any
    of it runs. A missing, corrupt or foreign file is an InputError naming it."""
    import pickle

    import torch

    if not path.is_file():
        raise InputError(f"{path}: checkpoint: not found")
    allowed = _safe_globals()
    try:
        with torch.serialization.safe_globals(allowed):
            state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        try:  # a readable file that holds other globals, or not a torch file at all
            names = torch.serialization.get_unsafe_globals_in_checkpoint(path)
        except Exception:
            raise InputError(f"{path}: checkpoint: cannot be read ({type(error).__name__})") from None
        known = {f"{g.__module__}.{g.__qualname__}" for g in allowed}
        foreign = [name for name in names if name not in known]
        raise InputError(f"{path}: checkpoint: holds something other than arrays and numbers"
                         f"{f' ({foreign[0]})' if foreign else ''}; refused, nothing in it was run") from None
    except Exception as error:
        raise InputError(f"{path}: checkpoint: cannot be read ({type(error).__name__})") from None
    if not isinstance(state, dict) or "learner" not in state or "episode" not in state:
        raise InputError(f"{path}: checkpoint: missing fields 'learner'/'episode' (not a cgrl-sumo checkpoint)")
    return state


def columns_of(config: TrainConfig) -> tuple[str, ...]:
    """episodes.csv's columns: CGRL adds its causal terms, the supervised mask its BCE,
    demonstrations their margin loss ("demo"), the collision-rate constraint its multiplier
    ("multiplier"); the last column is the kind of road user hit ("collided_with", config.road_users.KINDS,
    empty without a collision), after every other so that a log of a version without it resumes."""
    aux = ("demo",) if config.learner.demo_episodes > 0 else ()
    aux += ("multiplier",) if config.learner.target_collision_pct > 0 else ()
    if not config.model.causal:
        return EPISODE_COLUMNS + aux + ("collided_with",)
    return EPISODE_COLUMNS + CAUSAL_COLUMNS + (("supervised",) if config.causal.mask == "supervised" else ()) + aux + ("collided_with",)


def start_log(run_dir: Path, columns: tuple[str, ...]) -> None:
    with open(Path(run_dir) / LOG, "w", newline="") as f:
        csv.writer(f).writerow(columns)


def truncate_log(run_dir: Path, columns: tuple[str, ...], episodes: int) -> None:
    """Keeps each episode before ``episodes`` once, from whole rows only (a kill -9 can leave
    the last row cut short, its episode number too): the resumed run writes the rest again."""
    path = Path(run_dir) / LOG
    if not path.is_file():
        start_log(run_dir, columns)
        return
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0] if rows else list(columns)
    if header != list(columns)[: len(header)]:
        raise InputError(f"{path}: columns: {','.join(header)} differ from this version's {','.join(columns)} (start a new run)")
    kept, seen = [list(columns)], set()
    for row in rows[1:]:
        if len(row) != len(header) or not row[0].isdigit():
            continue
        row = row + [""] * (len(columns) - len(header))  # a log from a version with fewer columns: new ones empty
        episode = int(row[0])
        if episode < episodes and episode not in seen:
            seen.add(episode)
            kept.append(row)
    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as f:
            csv.writer(f).writerows(kept)

    replace_with(path, write)


LOCK = ".lock"


class FolderLock:
    """One writer per folder: an exclusive ``flock`` on ``<folder>/.lock``, taken before
    anything in the folder is read for writing and held while the process works in it. The
    OS drops it when the process ends, however it ends, so a killed run still resumes. The
    file holds the holder's pid, for the message a second writer gets."""

    def __init__(self, folder: Path, what: str = "run folder"):
        import fcntl

        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._file = open(self.folder / LOCK, "a+")
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.seek(0)
            holder = self._file.read().strip() or "?"
            self._file.close()
            raise InputError(f"{self.folder}: {what}: in use by process {holder} (one writer per folder; "
                             "wait for it to finish or stop it)") from None
        self._file.seek(0)
        self._file.truncate()
        self._file.write(f"{os.getpid()}\n")
        self._file.flush()

    def release(self) -> None:
        if not self._file.closed:
            self._file.close()  # closing the descriptor drops the flock
