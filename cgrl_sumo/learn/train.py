"""Training runs: the loop that fills a run folder (:mod:`cgrl_sumo.learn.runs` reads and writes it).

Training episode i uses env seed ``seed * 1_000_000 + i``, so a resumed run replays the
same episodes. Resuming from a checkpoint taken at an episode boundary continues exactly
as an uninterrupted run; after Ctrl-C, the interrupted episode's transitions stay in the
buffer and that episode is run again from its seed.
"""

from __future__ import annotations

import csv
import math
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cgrl_sumo.config import DEMO_SPEED_BAND, PRIVILEGED_MASKS, TrainConfig, override
from cgrl_sumo.errors import InputError
from cgrl_sumo.files import replace_with
from cgrl_sumo.learn.learner import DQNLearner
from cgrl_sumo.learn.nn.fused import fused_kernel
from cgrl_sumo.learn.runs import (
    CHECKPOINT,
    CONFIG,
    EPISODE_COLUMNS,
    LOG,
    FolderLock,
    columns_of,
    load_checkpoint,
    privileged_env,
    read_run_config,
    run_name,
    run_scenario,
    save_checkpoint,
    scenario_of,
    snapshot_path,
    start_log,
    truncate_log,
    write_config,
)
from cgrl_sumo.learn.tensorboard import EventWriter
from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.rollout import LoopTimer, demo_episode_seed, episode_steps, frozen_setup, train_episode_seed
from cgrl_sumo.sim.backends import check_backend
from cgrl_sumo.sim.control import ACCELERATE, CONSTANT, DECELERATE
from cgrl_sumo.version import __version__

DEMONSTRATIONS = "demonstrations.json"  # a run's demonstration episodes (learner.demo_episodes), in its folder


class Trainer:
    """Runs (or resumes) one training run in its folder."""

    def __init__(self, config: TrainConfig, run_dir: Path, scenario_overrides: dict | None = None, progress: bool = True,
                 scenario=None):
        """``scenario``: the one to train on (a resumed run's, from its config.json); else built from the config."""
        self.config, self.run_dir, self.progress = config, Path(run_dir), progress
        self.scenario_overrides = scenario_overrides or {}
        check_backend(config.run.backend)
        if config.learner.demo_episodes and config.learner.demo_policy == "sumo" and config.run.backend != "sumo":
            raise InputError(f"learner.demo_policy=sumo: SUMO's driver demonstrates on the sumo backend only, not on {config.run.backend}")
        if config.model.causal and config.causal.mask in PRIVILEGED_MASKS and config.run.backend != "sumo":
            raise InputError(f"causal.mask={config.causal.mask}: reads SUMO's relevance labels, which the {config.run.backend} "
                             "backend does not have; use --backend sumo")
        self.scenario = scenario if scenario is not None else scenario_of(config, self.scenario_overrides)
        torch.set_num_threads(config.run.torch_threads)
        from cgrl_sumo.mdp.graph import feature_names

        self.learner = DQNLearner(config.model, config.learner, config.causal, self.scenario.graph.rows, seed=config.run.seed,
                                  n_features=len(feature_names(self.scenario.graph)))
        self.episode = 0  # completed episodes
        self.wall_time = 0.0  # [s] training time over every attempt (kept in the checkpoint)
        self.lock: FolderLock | None = None  # held from create/resume to the end of run()
        self.timer: LoopTimer | None = None  # set to time the loop's parts (bench cell); None times nothing

    # ------------------------------------------------------------------ folder

    @classmethod
    def create(cls, config: TrainConfig, scenario_overrides: dict | None = None, progress: bool = True) -> Trainer:
        scenario = scenario_of(config, scenario_overrides or {})
        run_dir = Path(config.run.out) / run_name(config, scenario)
        if (run_dir / CONFIG).exists():
            raise InputError(f"{run_dir}: run folder: exists already; resume it with --resume {run_dir} or pick another --seed/--out")
        trainer = cls(config, run_dir, scenario_overrides, progress)
        lock = FolderLock(run_dir)  # atomic: of two trains started together, one gets it
        if (run_dir / CONFIG).exists():  # created by a writer that finished between the two checks
            lock.release()
            raise InputError(f"{run_dir}: run folder: exists already; resume it with --resume {run_dir} or pick another --seed/--out")
        trainer.lock = lock
        write_config(run_dir, config, trainer.scenario, trainer.scenario_overrides)
        start_log(run_dir, trainer.columns)
        return trainer

    @classmethod
    def resume(cls, run_dir: Path, episodes: int | None = None, progress: bool = True) -> Trainer:
        run_dir = Path(run_dir)
        config, saved = read_run_config(run_dir)
        lock = FolderLock(run_dir)  # before the checkpoint is read: a live writer may be replacing it
        try:
            state = load_checkpoint(run_dir / CHECKPOINT)
        except InputError:
            lock.release()
            raise
        if episodes is not None:
            config = override(config, {"run.episodes": episodes})
        trainer = cls(config, run_dir, saved.get("scenario_overrides", {}), progress, scenario=run_scenario(saved))
        trainer.lock = lock
        try:
            trainer.learner.load_state_dict(state["learner"])
        except (KeyError, RuntimeError, ValueError) as error:
            lock.release()
            raise InputError(f"{run_dir / CHECKPOINT}: checkpoint: does not match config.json ({str(error).splitlines()[0]})") from None
        trainer.episode, trainer.wall_time = int(state["episode"]), float(state.get("wall_time", 0.0))
        truncate_log(run_dir, trainer.columns, trainer.episode)
        if episodes is not None:
            write_config(run_dir, trainer.config, trainer.scenario, trainer.scenario_overrides)
        return trainer

    @classmethod
    def open(cls, config: TrainConfig, scenario_overrides: dict | None = None, progress: bool = True) -> Trainer:
        """Creates the run, or resumes it from its checkpoint when its folder exists (a sweep's
        cell that was killed or rerun). A folder with no checkpoint yet starts afresh."""
        scenario = scenario_of(config, scenario_overrides or {})
        run_dir = Path(config.run.out) / run_name(config, scenario)
        if (run_dir / CHECKPOINT).is_file():
            return cls.resume(run_dir, progress=progress)
        if (run_dir / CONFIG).exists():
            FolderLock(run_dir).release()  # not while another writer holds it
            (run_dir / CONFIG).unlink()  # killed before its first checkpoint
        return cls.create(config, scenario_overrides, progress)

    @property
    def done(self) -> bool:
        return self.episode >= self.config.run.episodes

    def summary(self, last: int = 100) -> dict[str, float]:
        """C.R. %, arrival %, A.R. and A.V. of the last ``last`` training episodes (read with
        csv: importing pandas for it took 0.3-0.7 s of every training process)."""
        with (self.run_dir / LOG).open(newline="") as f:
            log = list(csv.DictReader(f))[-last:]
        mean = lambda column: float(np.mean([float(row[column]) for row in log])) if log else math.nan
        return {
            "episodes": len(log),
            "collision_pct": 100 * mean("crashed"),
            "arrival_pct": 100 * mean("arrived"),
            "avg_reward": mean("return"),
            "avg_speed": mean("mean_speed"),
        }

    @property
    def columns(self) -> tuple[str, ...]:
        return columns_of(self.config)

    def save_checkpoint(self) -> None:
        save_checkpoint(
            {"learner": self.learner.state_dict(), "episode": self.episode, "wall_time": self.wall_time,
             "run_name": self.run_dir.name, "version": __version__},
            self.run_dir,
        )

    def save_snapshot(self) -> Path:
        """The online network's weights now, for budget curves (:func:`snapshot_path`)."""
        path = snapshot_path(self.run_dir, self.episode)
        path.parent.mkdir(exist_ok=True)
        replace_with(path, lambda tmp: torch.save({"learner": {"q_online": self.learner.q_online.state_dict()},
                                                   "episode": self.episode, "version": __version__}, tmp))
        return path

    # ------------------------------------------------------------------ loop

    def run(self) -> Path:
        config, learner = self.config, self.learner
        fused_kernel()  # a first run builds it: said before the progress bar starts, not in its middle
        env = make_env(backend=config.run.backend, scenario=self.scenario, **privileged_env(config))
        bar = _progress_bar(config.run.episodes, self.episode, self.progress, self.run_dir.name)
        recent_crashes: deque[str] = deque(maxlen=100)  # the kind hit, "" without a collision
        recent_arrivals: deque[bool] = deque(maxlen=100)
        log = open(self.run_dir / LOG, "a", newline="")
        writer = csv.writer(log)
        board = EventWriter(self.run_dir)  # TensorBoard scalars beside episodes.csv
        try:
            with frozen_setup():  # the set-up's objects out of the collector's passes the loop triggers
                if config.learner.demo_episodes and not learner.buffer.reserved:  # before the first episode, once
                    self._demonstrate(env)
                    self.save_checkpoint()
                while self.episode < config.run.episodes:
                    start, updates_before = time.perf_counter(), learner.updates
                    row = self._run_episode(env)
                    elapsed = time.perf_counter() - start
                    self.wall_time += elapsed
                    self.episode += 1
                    row["wall_time"] = round(self.wall_time, 3)
                    writer.writerow([row[c] for c in self.columns])
                    log.flush()
                    recent_crashes.append((row["collided_with"] or "unknown") if row["crashed"] else "")
                    recent_arrivals.append(bool(row["arrived"]))
                    board.add_scalars(self.episode, _board_scalars(row, recent_crashes, recent_arrivals,
                                                                   (learner.updates - updates_before) / elapsed))
                    board.flush()
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(
                            ret=f"{row['return']:.2f}", cr=f"{100 * np.mean([bool(kind) for kind in recent_crashes]):.0f}%",
                            eps=f"{row['epsilon']:.2f}", upd_s=f"{(learner.updates - updates_before) / elapsed:.0f}",
                        )
                    if self.episode in config.run.snapshots:
                        self.save_snapshot()
                    if self.episode % config.run.checkpoint_every == 0 or self.episode == config.run.episodes:
                        self.save_checkpoint()
        except KeyboardInterrupt:
            self.save_checkpoint()
            print(f"\ninterrupted: checkpoint saved after {self.episode} episodes; resume with --resume {self.run_dir}")
        finally:
            log.close()
            board.close()
            env.close()
            if bar is not None:
                bar.close()
            if self.lock is not None:
                self.lock.release()
        return self.run_dir

    def _demonstrate(self, env) -> dict[str, Any]:
        """learner.demo_episodes episodes of the demonstrator on the run's own demonstration
        seeds, with the training reward, into the replay buffer; then the pretraining updates.
        Their record is the run folder's demonstrations.json (the budget beside the agent's)."""
        from cgrl_sumo.files import write_json
        from cgrl_sumo.mdp.policies import GapAcceptance, make_policy

        c = self.config.learner
        teacher = c.demo_policy == "sumo"  # SUMO's driver: the ladder action read off its speed
        # SUMO's driver ignores the actions it is handed
        policy = make_policy("constant") if teacher else GapAcceptance(self.scenario, horizon=c.demo_gap_horizon,
                                                                        safe_distance=c.demo_gap_distance)
        crashes, transitions, start = 0, 0, time.perf_counter()
        if teacher:
            env.unwrapped.backend.set_ego_driver("sumo")
        try:
            for k in range(c.demo_episodes):
                seed = demo_episode_seed(self.config.run.seed, k)
                for step in episode_steps(env, policy, seed, np.random.default_rng(seed)):
                    crashed = bool(step.info["crashed"])
                    action = ladder_action(step.obs_info["speed"], step.info["speed"]) if teacher else step.action
                    self.learner.observe_demo(step.obs, action, step.reward, step.next_obs, step.terminated, step.truncated, crashed)
                    transitions += 1
                    crashes += crashed
        finally:
            if teacher:
                env.unwrapped.backend.set_ego_driver("agent")
        self.learner.pretrain_on_demos()
        record = {"policy": c.demo_policy, "episodes": c.demo_episodes, "transitions": transitions,
                  "collision_pct": 100.0 * crashes / c.demo_episodes, "pretrain_updates": c.demo_pretrain,
                  "wall_time": round(time.perf_counter() - start, 3)}
        self.wall_time += record["wall_time"]
        write_json(self.run_dir / DEMONSTRATIONS, record)
        if self.progress:
            print(f"demonstrations: {c.demo_episodes} episodes of {c.demo_policy} ({transitions} transitions, "
                  f"C.R. {record['collision_pct']:.1f} %), then {c.demo_pretrain} pretraining updates", flush=True)
        return record

    def _run_episode(self, env) -> dict[str, Any]:
        learner = self.learner
        total, speeds, losses, td_losses = 0.0, [], [], []
        causal_sums: dict[str, list[float]] = {k: [] for k in self.columns[len(EPISODE_COLUMNS):] if k != "collided_with"}
        epsilon, info = learner.epsilon(), {}
        seed = train_episode_seed(self.config.run.seed, self.episode)
        labels = self.config.model.causal and self.config.causal.mask == "supervised"  # stored with each transition
        timer = self.timer
        for step in episode_steps(env, lambda obs, rng: learner.act(obs), seed, learner.rng, timer):
            epsilon = learner.epsilon()  # the rate this action was drawn with (env_steps moves in observe)
            # the env's reward: the learner adds the collision penalty to what it stores (the replay only)
            transition = (step.obs, step.action, step.reward, step.next_obs, step.terminated, step.truncated,
                          step.obs_info.get("relevant") if labels else None, bool(step.info["crashed"]))
            stats = learner.observe(*transition) if timer is None else timer.call("learn", learner.observe, *transition)
            if stats is not None:
                losses.append(stats.loss)
                td_losses.append(stats.td_loss)
                for k, v in stats.causal.items():
                    causal_sums[k].append(v)
            total += step.reward
            speeds.append(step.info["speed"])
            info = step.info
        row = {
            "episode": self.episode, "return": round(total, 4), "length": len(speeds),
            "crashed": int(info["crashed"]), "collided_with": info.get("collided_with") or "", "arrived": int(info["arrived"]),
            "mean_speed": round(float(np.mean(speeds)), 4),
            "mean_loss": round(float(np.mean(losses)), 6) if losses else "",
            "mean_td_loss": round(float(np.mean(td_losses)), 6) if td_losses else "",
            "epsilon": round(epsilon, 4), "steps": learner.env_steps, "updates": learner.updates,
        }
        for k, values in causal_sums.items():
            row[k] = round(float(np.mean(values)), 6) if values else ""
        if learner.constraint is not None:  # the multiplier after this episode's dual step
            row["multiplier"] = round(learner.multiplier, 6)
        return row


def ladder_action(before: float, after: float) -> int:
    """The ladder action a speed change over one decision reads as (SUMO's driver as a
    demonstrator): accelerate or decelerate beyond DEMO_SPEED_BAND, else keep the speed."""
    if after > before + DEMO_SPEED_BAND:
        return ACCELERATE
    if after < before - DEMO_SPEED_BAND:
        return DECELERATE
    return CONSTANT


def _board_scalars(row: dict, crashes: deque, arrivals: deque, updates_per_s: float) -> dict[str, float | None]:
    """The TensorBoard scalars of one episode (step: episodes done)."""
    number = lambda value: None if value == "" else float(value)
    scalars = {
        "train/return": float(row["return"]),
        "train/collision_pct_last100": 100 * float(np.mean([bool(kind) for kind in crashes])),
        "train/arrival_pct_last100": 100 * float(np.mean(arrivals)),
        "train/td_loss": number(row["mean_td_loss"]),
        "train/loss": number(row["mean_loss"]),
        "train/epsilon": float(row["epsilon"]),
        "train/updates_per_s": updates_per_s,
        "train/mean_speed": float(row["mean_speed"]),
    }
    kinds = {kind for kind in crashes if kind}
    if kinds - {"car"}:  # road users besides cars: the C.R. by the kind hit
        from cgrl_sumo.config import KINDS

        scalars |= {f"train/collision_pct_last100/{kind}": 100 * sum(k == kind for k in crashes) / len(crashes) for kind in KINDS}
    if "multiplier" in row:  # learner.target_collision_pct's Lagrange multiplier
        scalars["train/collision_multiplier"] = float(row["multiplier"])
    if "sparsity" in row:  # CGRL: ||A_c|| / ||A|| (the mean gate) and the spread of p_ij
        scalars |= {"causal/ac_mean": number(row["sparsity"]), "causal/ac_spread": number(row["spread"]),
                    "causal/vgae": number(row["vgae"]), "causal/mi": number(row["mi"]), "causal/cmi": number(row["cmi"])}
    return scalars


def _progress_bar(total: int, initial: int, enabled: bool, name: str):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="ep", dynamic_ncols=True)

