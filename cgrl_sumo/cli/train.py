"""``train``, ``rllib``, ``evaluate``: a run folder trained, and its greedy policy on held-out seeds."""

from __future__ import annotations

from cgrl_sumo.cli.common import print_json, scenario_args
from cgrl_sumo.config import RunConfig, split_settings
from cgrl_sumo.errors import InputError
from cgrl_sumo.learn.presets import LEARNER_PRESETS, MODELS


def add_train(sub) -> None:
    run = RunConfig()  # the CLI's defaults are the dataclass's
    p = sub.add_parser("train", help=f"train a model (default: {run.model}) on a scenario; resumable")
    scenario_args(p)
    p.add_argument("--model", default=None, help=f"{', '.join(MODELS)} (default: {run.model})")
    p.add_argument("--episodes", type=int, default=None,
                   help=f"training episodes (default {run.episodes}, as the paper; with --resume: extend to this many)")
    p.add_argument("--seed", type=int, default=None, help=f"master seed, 0-499 (evaluation seeds are disjoint; default {run.seed})")
    p.add_argument("--out", default=None, help=f"parent folder of run folders (default: {run.out})")
    p.add_argument("--checkpoint-every", type=int, default=None,
                   help=f"episodes between checkpoints (default {run.checkpoint_every})")
    p.add_argument("--preset", default=None, choices=LEARNER_PRESETS,
                   help="learner preset: default (learns in 1000 episodes, see README) or table2 (the paper's Table II as written)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="an experiment file (TOML): [run], [model], [learner], [causal] and scenario sections, the fields of "
                        "--set; flags and --set apply on top. Every run writes its own as RUN/config.toml")
    p.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue a run where it stopped (--episodes may extend it)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train, scenario=None, backend=None)


def cmd_train(args) -> int:
    from cgrl_sumo.learn.runs import experiment_train_config
    from cgrl_sumo.learn.train import Trainer

    if args.resume:
        if args.config:
            raise InputError("--config: a resumed run keeps its own configuration (RUN/config.toml); give --episodes only")
        trainer = Trainer.resume(args.resume, episodes=args.episodes, progress=not args.no_progress)
    else:
        run = {field: getattr(args, field) for field in ("backend", "scenario", "episodes", "seed", "out", "checkpoint_every", "preset")}
        pairs = list(args.set) + ([f"traffic.hv_count={args.hv_count}"] if args.hv_count is not None else [])
        config, scenario_overrides = experiment_train_config(args.model, run, pairs, args.config)  # bad values: one line, by main
        trainer = Trainer.create(config, scenario_overrides, progress=not args.no_progress)
    run_dir = trainer.run()
    demos = trainer.config.learner.demo_episodes
    print(f"run folder: {run_dir} ({trainer.episode}/{trainer.config.run.episodes} episodes"
          + (f", plus {demos} demonstration episodes of {trainer.config.learner.demo_policy})" if demos else ")"))
    if trainer.episode:
        s = trainer.summary()
        print(f"last {s['episodes']} training episodes: C.R. {s['collision_pct']:.1f} %, arrival {s['arrival_pct']:.1f} %, "
              f"A.R. {s['avg_reward']:.2f}, A.V. {s['avg_speed']:.2f} m/s")
    if trainer.done:
        print("next:")
        print(f"  cgrl-sumo evaluate {run_dir} --episodes 2000     # held-out C.R. / A.R. / A.V.")
        print(f"  cgrl-sumo plot {run_dir} --out {run_dir}/curves.png")
    else:
        print(f"continue: cgrl-sumo train --resume {run_dir}")
    return 0


def add_rllib(sub) -> None:
    run = RunConfig()
    p = sub.add_parser("rllib", help="train a model's graph network with RLlib's DQN or PPO (pip install \"cgrl-sumo[rllib]\"); "
                                     "writes a run folder that evaluate reads; resumable")
    p.add_argument("--algo", default="dqn", choices=("dqn", "ppo"), help="RLlib algorithm (default: dqn)")
    scenario_args(p)
    p.add_argument("--model", default=None, help=f"whose graph network: {', '.join(MODELS)} (default: {run.model})")
    p.add_argument("--episodes", type=int, default=None, help=f"training episodes, counted by RLlib (default {run.episodes})")
    p.add_argument("--seed", type=int, default=None, help=f"master seed (default {run.seed})")
    p.add_argument("--out", default=None, help=f"parent folder of run folders (default: {run.out})")
    p.add_argument("--config", default=None, metavar="FILE", help="an experiment file (TOML), as train's")
    p.add_argument("--env-runners", type=int, default=0,
                   help="RLlib env-runner processes, one SUMO each (default 0: sampling in this process)")
    p.add_argument("--address", default=None, help="a Ray cluster's address (ray start; default: a local cluster)")
    p.add_argument("--eval-episodes", type=int, default=0, help="then evaluate on this many held-out episodes (default 0: no)")
    p.add_argument("--eval-workers", type=int, default=1, help="processes for that evaluation (default 1)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_rllib, scenario=None, backend=None)


def cmd_rllib(args) -> int:
    from cgrl_sumo.learn.runs import experiment_train_config

    run = {field: getattr(args, field) for field in ("backend", "scenario", "episodes", "seed", "out")}
    pairs = list(args.set) + ([f"traffic.hv_count={args.hv_count}"] if args.hv_count is not None else [])
    config, scenario_overrides = experiment_train_config(args.model, run, pairs, args.config)
    from cgrl_sumo.learn.rllib import train_rllib  # RLlib is an optional extra: a missing install is one line

    run_dir = train_rllib(config, args.algo, scenario_overrides, env_runners=args.env_runners, address=args.address,
                          progress=not args.no_progress)
    print(f"run folder: {run_dir}")
    if not args.eval_episodes:
        print(f"next: cgrl-sumo evaluate {run_dir} --episodes 2000     # held-out C.R. / A.R. / A.V.")
        return 0
    from cgrl_sumo.learn.evaluate import evaluate, format_report

    print(format_report(evaluate(run_dir, episodes=args.eval_episodes, workers=args.eval_workers, progress=not args.no_progress)))
    return 0


def add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="greedy policy of a run on held-out seeds: C.R., A.R., A.V. with 95%% CIs")
    p.add_argument("run_dir")
    p.add_argument("--episodes", type=int, default=2000, help="test episodes (paper: 2000)")
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (disjoint from training seeds)")
    p.add_argument("--backend", default=None, help="evaluate on another backend than the one trained on")
    p.add_argument("--workers", type=int, default=1, help="processes to split the episodes over, one SUMO each (default 1)")
    p.add_argument("--scenario", default=None, help="evaluate on another task or scenario XML (the run's scenario overrides carry over)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="scenario override for this evaluation, e.g. traffic.main_rate=0.2 (repeatable; recorded in the file name)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="an experiment file (TOML) of scenario sections ([traffic], [env], ...): other traffic than training's")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_evaluate)


def cmd_evaluate(args) -> int:
    from cgrl_sumo.config import SCENARIO_SECTIONS, experiment_pairs, read_experiment
    from cgrl_sumo.learn.evaluate import evaluate, format_report

    experiment = read_experiment(args.config, SCENARIO_SECTIONS) if args.config else {}
    _, overrides = split_settings(experiment_pairs(experiment) + list(args.set))
    report = evaluate(args.run_dir, episodes=args.episodes, seed=args.seed, backend=args.backend, progress=not args.no_progress,
                      workers=args.workers, scenario=args.scenario, overrides=overrides)
    print_json(report) if args.json else print(format_report(report))
    return 0
