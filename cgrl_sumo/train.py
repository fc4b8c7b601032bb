"""Training runs: self-describing run folders, per-episode CSV, atomic checkpoints, resume.

A run folder ``<out>/<backend>__<task>__<model>__s<seed>`` holds::

    config.json       the full resolved config (run, model, learner, causal, scenario),
                      the package and torch versions
    episodes.csv      one row per episode (see EPISODE_COLUMNS)
    checkpoint.pt     model, target, optimizer, replay buffer, RNG states, counters;
                      written atomically every ``checkpoint_every`` episodes, at the end
                      and on Ctrl-C
    evaluation/       results of ``cgrl-sumo evaluate``

Training episode i uses env seed ``seed * 1_000_000 + i``, so a resumed run replays the
same episodes. Resuming from a checkpoint taken at an episode boundary continues exactly
as an uninterrupted run; after Ctrl-C, the interrupted episode's transitions stay in the
buffer and that episode is run again from its seed.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import time
from collections import deque
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cgrl_sumo import __version__
from cgrl_sumo.config import TrainConfig, build, override, to_dict
from cgrl_sumo.env import BACKENDS, make_env
from cgrl_sumo.errors import InputError
from cgrl_sumo.learner import DQNLearner
from cgrl_sumo.models import learner_preset, preset
from cgrl_sumo.rollout import train_episode_seed
from cgrl_sumo.scenario import Scenario, load_scenario

EPISODE_COLUMNS = (
    "episode", "return", "length", "crashed", "arrived", "mean_speed", "mean_loss", "mean_td_loss",
    "epsilon", "steps", "updates", "wall_time",
)
CAUSAL_COLUMNS = ("mi", "cmi", "sparsity", "vgae")
CHECKPOINT = "checkpoint.pt"


def make_train_config(model: str, run: dict[str, Any], settings: dict[str, Any] | None = None) -> TrainConfig:
    """The model preset, then the run fields, then ``section.field=value`` settings."""
    values: dict[str, Any] = {f"run.{k}": v for k, v in run.items()} | {"run.model": model}
    for chosen in (learner_preset(run.get("preset", "default")), preset(model)):
        for section, fields in chosen.items():
            values |= {f"{section}.{k}": v for k, v in fields.items()}
    values |= settings or {}
    return override(TrainConfig(), values)


def run_name(config: TrainConfig, scenario: Scenario) -> str:
    r = config.run
    model = r.model if r.preset == "default" else f"{r.model}-{r.preset}"
    return f"{r.backend}__{scenario.task}__{model}__s{r.seed}"


def _scenario_of(config: TrainConfig, scenario_overrides: dict) -> Scenario:
    scenario = load_scenario(config.run.scenario)
    return scenario.with_overrides(**scenario_overrides) if scenario_overrides else scenario


def _atomic_torch_save(obj: Any, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: Path) -> dict:
    """Reads a checkpoint; a missing or corrupt file is an InputError naming it."""
    if not path.is_file():
        raise InputError(f"{path}: checkpoint: not found")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as error:
        raise InputError(f"{path}: checkpoint: cannot be read ({type(error).__name__})") from None
    if not isinstance(state, dict) or "learner" not in state or "episode" not in state:
        raise InputError(f"{path}: checkpoint: missing fields 'learner'/'episode' (not a cgrl-sumo checkpoint)")
    return state


def read_run_config(run_dir: Path) -> tuple[TrainConfig, dict]:
    """The TrainConfig and the whole config.json of a run folder."""
    path = Path(run_dir) / "config.json"
    if not path.is_file():
        raise InputError(f"{path}: run folder: config.json not found (not a cgrl-sumo run)")
    try:
        saved = json.loads(path.read_text())
        config = build(TrainConfig, saved["train"])
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise InputError(f"{path}: config: cannot be read ({error})") from None
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
    return config, saved


class Trainer:
    """Runs (or resumes) one training run in its folder."""

    def __init__(self, config: TrainConfig, run_dir: Path, scenario_overrides: dict | None = None, progress: bool = True):
        self.config, self.run_dir, self.progress = config, Path(run_dir), progress
        self.scenario_overrides = scenario_overrides or {}
        if config.run.backend not in BACKENDS:
            raise InputError(f"backend: unknown backend {config.run.backend!r} (known: {', '.join(BACKENDS)})")
        self.scenario = _scenario_of(config, self.scenario_overrides)
        torch.set_num_threads(config.run.torch_threads)
        self.learner = DQNLearner(config.model, config.learner, config.causal, self.scenario.graph.rows, seed=config.run.seed)
        self.episode = 0  # completed episodes
        self.wall_time = 0.0
        self.causal = config.model.causal

    # ------------------------------------------------------------------ folder

    @classmethod
    def create(cls, config: TrainConfig, scenario_overrides: dict | None = None, progress: bool = True) -> "Trainer":
        scenario = _scenario_of(config, scenario_overrides or {})
        run_dir = Path(config.run.out) / run_name(config, scenario)
        if (run_dir / "config.json").exists():
            raise InputError(f"{run_dir}: run folder: exists already; resume it with --resume {run_dir} or pick another --seed/--out")
        trainer = cls(config, run_dir, scenario_overrides, progress)
        run_dir.mkdir(parents=True, exist_ok=True)
        trainer._write_config()
        with open(run_dir / "episodes.csv", "w", newline="") as f:
            csv.writer(f).writerow(trainer.columns)
        return trainer

    @classmethod
    def resume(cls, run_dir: Path, episodes: int | None = None, progress: bool = True) -> "Trainer":
        run_dir = Path(run_dir)
        config, saved = read_run_config(run_dir)
        state = load_checkpoint(run_dir / CHECKPOINT)
        if episodes is not None:
            config = override(config, {"run.episodes": episodes})
        trainer = cls(config, run_dir, saved.get("scenario_overrides", {}), progress)
        try:
            trainer.learner.load_state_dict(state["learner"])
        except (KeyError, RuntimeError, ValueError) as error:
            raise InputError(f"{run_dir / CHECKPOINT}: checkpoint: does not match config.json ({str(error).splitlines()[0]})") from None
        trainer.episode, trainer.wall_time = int(state["episode"]), float(state.get("wall_time", 0.0))
        trainer._truncate_log()
        if episodes is not None:
            trainer._write_config()
        return trainer

    @classmethod
    def open(cls, config: TrainConfig, scenario_overrides: dict | None = None, progress: bool = True) -> "Trainer":
        """Creates the run, or resumes it from its checkpoint when its folder exists (a sweep's
        cell that was killed or rerun). A folder with no checkpoint yet starts afresh."""
        scenario = _scenario_of(config, scenario_overrides or {})
        run_dir = Path(config.run.out) / run_name(config, scenario)
        if (run_dir / CHECKPOINT).is_file():
            return cls.resume(run_dir, progress=progress)
        if (run_dir / "config.json").exists():
            (run_dir / "config.json").unlink()  # killed before its first checkpoint
        return cls.create(config, scenario_overrides, progress)

    @property
    def done(self) -> bool:
        return self.episode >= self.config.run.episodes

    def summary(self, last: int = 100) -> dict[str, float]:
        """C.R. %, arrival %, A.R. and A.V. of the last ``last`` training episodes."""
        import pandas as pd

        log = pd.read_csv(self.run_dir / "episodes.csv").tail(last)
        return {
            "episodes": int(len(log)),
            "collision_pct": 100 * float(log["crashed"].mean()),
            "arrival_pct": 100 * float(log["arrived"].mean()),
            "avg_reward": float(log["return"].mean()),
            "avg_speed": float(log["mean_speed"].mean()),
        }

    @property
    def columns(self) -> tuple[str, ...]:
        return EPISODE_COLUMNS + (CAUSAL_COLUMNS if self.causal else ())

    def _write_config(self) -> None:
        saved = {
            "run_name": self.run_dir.name,
            "train": to_dict(self.config),
            "scenario_path": str(self.scenario.path),
            "scenario_overrides": self.scenario_overrides,
            "scenario": {k: asdict(getattr(self.scenario, k)) for k in ("env", "ego", "traffic", "reward", "graph")}
            | {"task": self.scenario.task, "net_file": str(self.scenario.net_file)},
            "versions": {"cgrl_sumo": __version__, "torch": torch.__version__, "python": platform.python_version()},
        }
        tmp = self.run_dir / "config.json.tmp"
        tmp.write_text(json.dumps(saved, indent=2, default=str))
        os.replace(tmp, self.run_dir / "config.json")

    def _truncate_log(self) -> None:
        """Drops CSV rows after the checkpoint: the resumed run writes them again."""
        path = self.run_dir / "episodes.csv"
        if not path.is_file():
            with open(path, "w", newline="") as f:
                csv.writer(f).writerow(self.columns)
            return
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        # Keep each episode before the checkpoint once, from whole rows only: a kill -9 can
        # leave a last row cut short (its episode number too).
        kept, seen = [rows[0]], set()
        for row in rows[1:]:
            if len(row) != len(rows[0]) or not row[0].isdigit():
                continue
            episode = int(row[0])
            if episode < self.episode and episode not in seen:
                seen.add(episode)
                kept.append(row)
        with open(path.with_name("episodes.csv.tmp"), "w", newline="") as f:
            csv.writer(f).writerows(kept)
        os.replace(path.with_name("episodes.csv.tmp"), path)

    def save_checkpoint(self) -> None:
        _atomic_torch_save(
            {"learner": self.learner.state_dict(), "episode": self.episode, "wall_time": self.wall_time,
             "run_name": self.run_dir.name, "version": __version__},
            self.run_dir / CHECKPOINT,
        )

    # ------------------------------------------------------------------ loop

    def run(self) -> Path:
        config, learner = self.config, self.learner
        env = make_env(backend=config.run.backend, scenario=self.scenario)
        bar = _progress_bar(config.run.episodes, self.episode, self.progress, self.run_dir.name)
        recent_crashes: deque[bool] = deque(maxlen=100)
        log = open(self.run_dir / "episodes.csv", "a", newline="")
        writer = csv.writer(log)
        try:
            while self.episode < config.run.episodes:
                start, updates_before = time.perf_counter(), learner.updates
                row = self._run_episode(env)
                elapsed = time.perf_counter() - start
                self.wall_time += elapsed
                self.episode += 1
                row["wall_time"] = round(self.wall_time, 3)
                writer.writerow([row[c] for c in self.columns])
                log.flush()
                recent_crashes.append(bool(row["crashed"]))
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(
                        ret=f"{row['return']:.2f}", cr=f"{100 * np.mean(recent_crashes):.0f}%",
                        eps=f"{row['epsilon']:.2f}", upd_s=f"{(learner.updates - updates_before) / elapsed:.0f}",
                    )
                if self.episode % config.run.checkpoint_every == 0 or self.episode == config.run.episodes:
                    self.save_checkpoint()
        except KeyboardInterrupt:
            self.save_checkpoint()
            print(f"\ninterrupted: checkpoint saved after {self.episode} episodes; resume with --resume {self.run_dir}")
        finally:
            log.close()
            env.close()
            if bar is not None:
                bar.close()
        return self.run_dir

    def _run_episode(self, env) -> dict[str, Any]:
        learner = self.learner
        obs, _ = env.reset(seed=train_episode_seed(self.config.run.seed, self.episode))
        total, speeds, losses, td_losses, done = 0.0, [], [], [], False
        causal_sums: dict[str, list[float]] = {k: [] for k in CAUSAL_COLUMNS}
        epsilon = learner.epsilon()
        while not done:
            epsilon = learner.epsilon()
            action = learner.act(obs)
            next_obs, reward, terminated, truncated, info = env.step(action)
            stats = learner.observe(obs, action, reward, next_obs, terminated)
            if stats is not None:
                losses.append(stats.loss)
                td_losses.append(stats.td_loss)
                for k, v in stats.causal.items():
                    causal_sums[k].append(v)
            total += reward
            speeds.append(info["speed"])
            obs, done = next_obs, terminated or truncated
        row = {
            "episode": self.episode, "return": round(total, 4), "length": len(speeds),
            "crashed": int(info["crashed"]), "arrived": int(info["arrived"]),
            "mean_speed": round(float(np.mean(speeds)), 4),
            "mean_loss": round(float(np.mean(losses)), 6) if losses else "",
            "mean_td_loss": round(float(np.mean(td_losses)), 6) if td_losses else "",
            "epsilon": round(epsilon, 4), "steps": learner.env_steps, "updates": learner.updates,
        }
        for k, values in causal_sums.items():
            row[k] = round(float(np.mean(values)), 6) if values else ""
        return row


def _progress_bar(total: int, initial: int, enabled: bool, name: str):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="ep", dynamic_ncols=True)

