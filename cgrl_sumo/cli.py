"""``cgrl-sumo``: the command line.

Bad input (a scenario, a model or task name, a run folder, a checkpoint) prints one line
naming the file and field to stderr and exits with code 2, with no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings

from cgrl_sumo.config import RunConfig, split_settings
from cgrl_sumo.errors import ConfigError, InputError
from cgrl_sumo.learn.presets import LEARNER_PRESETS, MODELS
from cgrl_sumo.mdp.policies import POLICIES
from cgrl_sumo.sim.scenario import TASKS


def _print_json(obj) -> None:
    """One JSON object; NaN and inf (e.g. no crossing observed) become null."""
    from cgrl_sumo.files import json_clean

    print(json.dumps(json_clean(obj), indent=2, default=str))


def _scenario_args(parser: argparse.ArgumentParser, backend: bool = True) -> None:
    parser.add_argument("--scenario", default="left", help="bundled task (left, straight, right) or a scenario XML path (default: left)")
    if backend:
        parser.add_argument("--backend", default="sumo", help="simulator: sumo (default) or highway")
    parser.add_argument("--hv-count", type=int, default=None, help="override the scenario's HV count (same as --set traffic.hv_count=N)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                        help="any config field: scenario sections (env, ego, traffic, reward, graph), e.g. traffic.main_rate=0.2, "
                             "and for train also run, model, learner, causal (repeatable)")


def _settings(args, train: bool = False) -> tuple[dict, dict]:
    """``--set`` pairs (and ``--hv-count``) split into train settings and scenario overrides."""
    settings, scenario = split_settings(args.set, train)
    if getattr(args, "hv_count", None) is not None:
        scenario["traffic__hv_count"] = args.hv_count
    return settings, scenario


def _overrides(args) -> dict:
    return _settings(args)[1]


# --------------------------------------------------------------------------- commands


def cmd_build_net(args) -> int:
    from pathlib import Path

    from cgrl_sumo.sim.network import build_net
    from cgrl_sumo.sim.scenario import NETWORK_DIR

    output = args.output
    installed = any(part.endswith("-packages") for part in NETWORK_DIR.parts)
    if output is None and args.prefix is None and installed:
        output = Path.cwd() / "intersection.net.xml"  # an installed wheel: never write into site-packages
    output = build_net(args.prefix, output) if args.prefix else build_net(output=output)
    print(f"wrote {output}")
    return 0


def cmd_build_kernel(args) -> int:
    """Builds the fused kernel ahead of time (containers, clusters, CI), or says why it cannot."""
    from cgrl_sumo.learn.nn import fused

    module = fused.fused_kernel()
    record = fused.kernel_record()
    if module is None:
        raise InputError(f"build-kernel: the fused kernel cannot be used here: {record['cause']}")
    print(f"fused kernel {record['kernel']} ready in {fused.build_root() / record['kernel']} (flags {' '.join(fused.CFLAGS)}; "
          f"CPU {record['cpu']}, torch {record['torch']}, MKL {record['mkl']})")
    return 0


def cmd_simulate(args) -> int:
    overrides = _overrides(args)
    if args.demand_sweep:
        from cgrl_sumo.experiments.calibration import format_demand_rows, run_demand_sweep

        rows = run_demand_sweep(args.tasks or [args.scenario], args.demand_sweep, args.policies, args.episodes, args.seed,
                                args.backend, overrides, heldout=args.heldout, progress=not args.json, figure=args.figure,
                                calibrated=args.calibrated)
        if args.json:
            _print_json(rows)
        else:
            print(format_demand_rows(rows))
            if args.figure:
                print(f"wrote {args.figure}")
        return 0
    from cgrl_sumo.mdp.simulate import format_summary, simulate_policy

    summary = simulate_policy(args.scenario, args.policy, args.episodes, args.seed, args.backend, overrides,
                              heldout=args.heldout, gui=args.gui)
    if args.json:
        _print_json(summary | {"policy": args.policy, "backend": args.backend})
    else:
        print(f"{args.policy} policy on {args.scenario} ({args.backend})")
        print(format_summary(summary))
    return 0


def cmd_compare(args) -> int:
    from cgrl_sumo.mdp.simulate import compare_backends, format_comparison

    results = compare_backends(args.scenario, args.policy, args.episodes, args.seed, _overrides(args))
    if args.json:
        _print_json(results)
    else:
        print(f"{args.policy} policy on {args.scenario}, {args.episodes} episodes, same seeds on both backends")
        print(format_comparison(results))
    return 0


def cmd_bench(args) -> int:
    from cgrl_sumo.experiments import bench

    if args.what == "env" and args.split:
        if args.backend != "sumo":
            raise InputError("bench env --split: the split times the SUMO backend's parts (--backend sumo)")
        results = [bench.env_split(scenario=args.scenario, steps=args.steps, seed=args.seed, overrides=_overrides(args))]
        text = [bench.format_env_split(results[0])]
    elif args.what == "env":
        results = [bench.bench_env(backend=args.backend, scenario=args.scenario, steps=args.steps, seed=args.seed,
                                   overrides=_overrides(args))]
        text = [bench.format_env(results[0])]
    elif args.what == "cell":
        results = [bench.bench_cell(model=model, scenario=args.scenario, episodes=args.episodes, eval_episodes=args.eval_episodes,
                                    seed=args.seed, env_steps=args.steps) for model in args.models or ["gcn-gat-d3qn"]]
        text = [bench.format_cell(result, args.steps) for result in results]
    elif args.what == "render":
        results = [bench.bench_render(backend=args.backend, scenario=args.scenario, frames=args.steps // 5, seed=args.seed)]
        text = [bench.format_render(results[0])]
    elif args.what == "soak":
        results = [bench.soak(backend=args.backend, scenario=args.scenario, resets=args.resets, every=max(1, args.resets // 5))]
        text = [bench.format_soak(results[0])]
    else:
        results = [bench.bench_learner(models=args.models, batch_size=args.batch_size, repeats=args.repeats, pyg=not args.no_pyg,
                                       threads=args.threads, backend=args.backend, scenario=args.scenario,
                                       saturated=args.saturated, overrides=_overrides(args))]
        text = [bench.format_learner(results[0])]
    for result, lines in zip(results, text):
        _print_json(result) if args.json else print(lines)
    return 0


def cmd_junctions(args) -> int:
    from pathlib import Path

    from cgrl_sumo.sim.junctions import format_junctions, task_junctions

    net = Path(args.net)
    if not net.is_file():
        raise InputError(f"{net}: net: not found")
    found = task_junctions(net)
    if args.json:
        _print_json({"net": str(net), "junctions": [j.to_json() for j in found]})
    else:
        print(format_junctions(net, found), end="")
    return 0


def cmd_scenario(args) -> int:
    from pathlib import Path

    from cgrl_sumo.sim.junctions import cut_name, write_scenarios

    net = Path(args.net)
    if not net.is_file():
        raise InputError(f"{net}: net: not found")
    tasks, skipped = (TASKS, []) if args.task == "all" else ((args.task,), None)
    written = write_scenarios(net, args.junction, Path(args.out), tasks, skipped, radius=args.radius)
    for task, reason in skipped or []:
        print(f"skipped {task}: {reason}")
    if args.radius is not None:
        print(f"wrote {Path(args.out) / cut_name(args.junction)} (junction {args.junction} and its arms up to {args.radius:g} m)")
    for path in written:
        print(f"wrote {path}")
        print(f"  cgrl-sumo simulate --scenario {path} --policy gap --episodes 20")
        print(f"  cgrl-sumo train --scenario {path}")
    return 0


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


def cmd_sweep(args) -> int:
    from cgrl_sumo.experiments.sweep import run_sweep
    from cgrl_sumo.experiments.sweep.spec import spec_from

    grid = {field: getattr(args, field) for field in ("models", "tasks", "seeds", "backend", "episodes", "eval_episodes", "preset",
                                                       "checkpoint_every")}
    grid["references"] = False if args.no_references else None
    spec = spec_from(grid, args.set, args.config)
    out = run_sweep(spec, args.out, address=args.address, workers=args.workers, progress=not args.no_progress,
                    results_from=args.results_from)
    print((out / "table3.md").read_text())
    return 0


def cmd_sweep_compare(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.tables import compare_table
    from cgrl_sumo.files import write_text

    text = compare_table(Path(args.a), Path(args.b), tuple(args.names))
    if args.out:
        write_text(Path(args.out), text)
    print(text, end="")
    return 0


def cmd_table(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.tables import paired_table, parse_source, summary_table, table3_from_csv
    from cgrl_sumo.files import write_text

    if args.table3:
        if len(args.sources) != 1 or args.paired or args.rank:
            raise InputError("--table3: takes one results CSV and no --paired or --rank (its table holds the ranking)")
        text = table3_from_csv(Path(args.sources[0]))
    elif args.rank or args.profile:
        from cgrl_sumo.experiments.ranking import profile_figure, ranking_markdown
        from cgrl_sumo.experiments.tables import labelled_rows

        rows = labelled_rows([parse_source(text) for text in args.sources])
        of = args.of or ("cgrl" if any(row["model"] == "cgrl" for row in rows) else None)
        text = ranking_markdown(rows, of=of) if args.rank else ""
        if args.profile:
            print(f"wrote {profile_figure(rows, Path(args.profile))}")
    else:
        sources = [parse_source(text) for text in args.sources]
        text = summary_table(sources) + (f"\n{paired_table(sources, args.paired)}" if args.paired else "")
    if args.out:
        write_text(Path(args.out), text)
    print(text, end="")
    return 0


def cmd_evaluate(args) -> int:
    from cgrl_sumo.config import SCENARIO_SECTIONS, experiment_pairs, read_experiment
    from cgrl_sumo.learn.evaluate import evaluate, format_report

    experiment = read_experiment(args.config, SCENARIO_SECTIONS) if args.config else {}
    _, overrides = split_settings(experiment_pairs(experiment) + list(args.set))
    report = evaluate(args.run_dir, episodes=args.episodes, seed=args.seed, backend=args.backend, progress=not args.no_progress,
                      workers=args.workers, scenario=args.scenario, overrides=overrides)
    _print_json(report) if args.json else print(format_report(report))
    return 0


def cmd_plot(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.plot import plot_runs, plot_sweep

    first = Path(args.run_dirs[0])
    out = Path(args.out) if args.out else first / "curves.png"
    if (first / "sweep.json").is_file():  # a sweep folder: the paper's Fig. 3, and rliable's profiles beside it
        print(f"wrote {plot_sweep(first, out, window=args.window)}")
        from cgrl_sumo.experiments.ranking import profile_figure
        from cgrl_sumo.experiments.tables import read_rows

        try:
            print(f"wrote {profile_figure(read_rows(first), out.with_name(f'{out.stem}-profile.png'))}")
        except InputError as error:  # fewer than 2 seeds of every model on every task: no profile to draw
            print(f"no performance profiles: {error}", file=sys.stderr)
    else:
        print(f"wrote {plot_runs([Path(d) for d in args.run_dirs], out, window=args.window)}")
    return 0


def cmd_frontier(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.frontier import frontier

    for figure in frontier(args.sweeps, Path(args.out), args.tasks, args.episodes, Path(args.cache) if args.cache else None,
                           args.workers, args.backend, tuple(args.distances), tuple(args.horizons), progress=not args.no_progress,
                           route=args.route_rule, rules_from=Path(args.rules_from) if args.rules_from else None):
        print(f"wrote {figure} and {figure.with_suffix('.md')}")
    return 0


def cmd_budget(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.budget import budget

    if not args.runs and not args.results_from:
        raise InputError("budget: give run or sweep folders, or --results-from CSV")
    figure = budget(args.runs, Path(args.out), args.episodes, args.workers, progress=not args.no_progress,
                    tasks=args.tasks, models=args.models, csv_out=Path(args.csv) if args.csv else None,
                    results_from=Path(args.results_from) if args.results_from else None)
    print(f"wrote {figure} and {figure.with_suffix('.md')}")
    return 0


def cmd_inspect(args) -> int:
    if args.relevance:
        from cgrl_sumo.experiments.relevance import format_report, inspect_relevance, public

        report, out = inspect_relevance(args.run_dir, episodes=args.episodes, seed=args.seed, out=args.out)
        if args.json:
            _print_json(public(report))
        else:
            print(format_report(report))
            print(f"wrote {out} and {out.with_suffix('.json')}")
        return 0
    from cgrl_sumo.experiments.inspect import inspect_state

    print(f"wrote {inspect_state(args.run_dir, args.episode_seed, args.step, args.out)}")
    return 0


def cmd_render(args) -> int:
    """One episode as frames: a scripted policy on a scenario, or a run's greedy policy."""
    from cgrl_sumo.experiments.render import render_episode

    print(render_episode(args.out, run=args.run, policy=args.policy, scenario=args.scenario, backend=args.backend,
                         episode_seed=args.episode_seed, overrides=_overrides(args)))
    return 0


# --------------------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cgrl-sumo",
        description="Causal graph RL (CGRL) for an unsignalized intersection on SUMO (and highway-env).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_build_net(sub)
    _add_build_kernel(sub)
    _add_simulate(sub)
    _add_render(sub)
    _add_compare(sub)
    _add_bench(sub)
    _add_junctions(sub)
    _add_scenario(sub)
    _add_train(sub)
    _add_sweep(sub)
    _add_rllib(sub)
    _add_evaluate(sub)
    _add_plot(sub)
    _add_frontier(sub)
    _add_budget(sub)
    _add_inspect(sub)
    _add_table(sub)
    return parser


def _add_build_net(sub) -> None:
    p = sub.add_parser("build-net", help="rebuild the bundled net (or yours) from plain-XML sources with netconvert")
    p.add_argument("--prefix", default=None, help="sources PREFIX.nod.xml, PREFIX.edg.xml[, PREFIX.typ.xml] (default: networks/intersection)")
    p.add_argument("--output", default=None, help="output .net.xml (default: PREFIX.net.xml)")
    p.set_defaults(func=cmd_build_net)


def _add_build_kernel(sub) -> None:
    p = sub.add_parser("build-kernel", help="build the fused C++ kernel now (once per machine; TORCH_EXTENSIONS_DIR sets "
                                            "where), instead of at the first training run")
    p.set_defaults(func=cmd_build_kernel)


def _add_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="run a scripted or reference policy and print collision/arrival rates, return, speed")
    _scenario_args(p)
    p.add_argument("--policy", default="constant", choices=POLICIES,
                   help="constant, accelerate, decelerate, random; references: gap (a gap-acceptance rule on the "
                        "observation), sumo (SUMO's own driver, --backend sumo only)")
    p.add_argument("--demand-sweep", type=float, nargs="+", default=None, metavar="MAIN_RATE",
                   help="run --policies at each main-road rate [veh/s per arm]; the minor rate keeps the scenario's "
                        "minor/main ratio")
    p.add_argument("--policies", nargs="+", default=["constant", "gap", "sumo"], choices=POLICIES,
                   help="with --demand-sweep: the policies to run (default: constant gap sumo)")
    p.add_argument("--tasks", nargs="+", default=None, help="with --demand-sweep: several scenarios, one figure column each")
    p.add_argument("--figure", default=None, help="with --demand-sweep: write the C.R./arrival figure to this PNG")
    p.add_argument("--calibrated", type=float, default=None, metavar="MAIN_RATE",
                   help="with --figure: mark this main-road rate as the calibrated point")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--heldout", action="store_true", help="use the evaluation seeds of 'evaluate --seed SEED' (a baseline on the same episodes)")
    p.add_argument("--gui", action="store_true", help="watch it in sumo-gui (TraCI)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_simulate)


def _add_render(sub) -> None:
    p = sub.add_parser("render", help="one episode as a GIF (or .mp4, or the last frame as .png): a policy on a scenario, or a run's greedy policy")
    p.add_argument("run", nargs="?", default=None, help="a run folder (its greedy policy and scenario); omit for --policy")
    p.add_argument("--scenario", default="left", help="without a run: bundled task or scenario XML (default: left)")
    p.add_argument("--backend", default=None, help="sumo or highway (default: the run's, or sumo)")
    p.add_argument("--policy", default=None, help=f"without a run: {', '.join(POLICIES)} (default: constant)")
    p.add_argument("--episode-seed", type=int, default=0, help="the episode's seed (reset(seed=...))")
    p.add_argument("--hv-count", type=int, default=None, help="override the HV count")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="scenario overrides (repeatable)")
    p.add_argument("--out", required=True, help="output .gif, .mp4 or .png")
    p.set_defaults(func=cmd_render)


def _add_compare(sub) -> None:
    p = sub.add_parser("compare", help="the same scripted policy on SUMO and highway-env, side by side")
    _scenario_args(p, backend=False)
    p.add_argument("--policy", default="constant", choices=[p for p in POLICIES if p != "sumo"])
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_compare)


def _add_bench(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks: 'env' (decision steps/s vs raw SUMO), 'learner' (update ms per model), "
                                     "'render' (frames/s), 'cell' (where a sweep cell's seconds go), 'soak' (many resets: "
                                     "memory, files)")
    p.add_argument("what", choices=["env", "learner", "render", "cell", "soak"])
    _scenario_args(p)
    p.add_argument("--steps", type=int, default=2000, help="env, and bench env after a cell: decision steps to time (default 2000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--models", nargs="*", default=None, help="learner: models to time (default: all); cell: default gcn-gat-d3qn")
    p.add_argument("--episodes", type=int, default=100, help="cell: training episodes (default 100; a Table III cell has 1000)")
    p.add_argument("--eval-episodes", type=int, default=200, help="cell: held-out episodes (default 200; Table III: 2000)")
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--repeats", type=int, default=50, help="learner: timed updates per model")
    p.add_argument("--no-pyg", action="store_true", help="learner: skip the PyG sparse baseline")
    p.add_argument("--saturated", action="store_true",
                   help="learner: synthetic graphs of 8-15 present vehicles (15 HVs kept in the scene) instead of "
                        "the task's own transitions")
    p.add_argument("--threads", type=int, default=None, help="learner: torch threads (default: the trainer's, 1)")
    p.add_argument("--resets", type=int, default=10_000, help="soak: resets of one env (default 10000)")
    p.add_argument("--split", action="store_true", help="env: where a decision's time goes (SUMO's steps, the start state, "
                                                        "the rest of the steps' loop, the observation, the rest)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)


def _add_junctions(sub) -> None:
    p = sub.add_parser("junctions", help="the junctions of a net that can be tasks: type, and per arm its bearing, priority, "
                                         "lanes, speed limit, length and the left/straight/right movements from it")
    p.add_argument("net", help="a SUMO .net.xml (an OpenStreetMap import included)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_junctions)


def _add_scenario(sub) -> None:
    p = sub.add_parser("scenario", help="write a scenario XML per task at a junction of a net (from cgrl-sumo junctions), in the "
                                        "bundled tasks' schema: the ego on a minor arm, the junction as it is in its net")
    p.add_argument("net", help="a SUMO .net.xml")
    p.add_argument("--junction", required=True, help="the junction's id")
    p.add_argument("--out", required=True, help="folder for the scenario files")
    p.add_argument("--task", default="all", choices=(*TASKS, "all"), help="which task (default: all the junction has)")
    p.add_argument("--radius", type=float, default=None,
                   help="[m] also cut the junction's arms up to this far out into a net of their own, beside the scenarios, "
                        "which then use it (its right of way checked against the city's, link by link)")
    p.set_defaults(func=cmd_scenario)


def _add_train(sub) -> None:
    run = RunConfig()  # the CLI's defaults are the dataclass's
    p = sub.add_parser("train", help=f"train a model (default: {run.model}) on a scenario; resumable")
    _scenario_args(p)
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


def _add_rllib(sub) -> None:
    run = RunConfig()
    p = sub.add_parser("rllib", help="train a model's graph network with RLlib's DQN or PPO (pip install \"cgrl-sumo[rllib]\"); "
                                     "writes a run folder that evaluate reads; resumable")
    p.add_argument("--algo", default="dqn", choices=("dqn", "ppo"), help="RLlib algorithm (default: dqn)")
    _scenario_args(p)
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


def _add_sweep(sub) -> None:
    from cgrl_sumo.experiments.sweep import SweepSpec

    grid = SweepSpec()  # the sweep's defaults are its dataclass's
    p = sub.add_parser("sweep", help="the paper's Table III: models x tasks x seeds, each trained and evaluated, on Ray; resumable")
    p.add_argument("--models", nargs="+", default=None, help="default: all seven")
    p.add_argument("--tasks", nargs="+", default=None, help=f"bundled tasks or scenario XML paths (default: {' '.join(grid.tasks)})")
    p.add_argument("--seeds", nargs="+", type=int, default=None, help=f"default: {' '.join(map(str, grid.seeds))}")
    p.add_argument("--backend", default=None, help="sumo (default) or highway")
    p.add_argument("--episodes", type=int, default=None, help=f"training episodes per cell (paper and default: {grid.episodes})")
    p.add_argument("--eval-episodes", type=int, default=None, help=f"held-out test episodes per cell (paper and default: {grid.eval_episodes})")
    p.add_argument("--preset", default=None, choices=LEARNER_PRESETS, help="learner preset of every cell (default: default)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="applied to every cell (repeatable)")
    p.add_argument("--config", default=None, metavar="FILE",
                   help="an experiment file (TOML): [sweep] (the grid: models, tasks, seeds, episodes, ...), [model], [learner], "
                        "[causal] and scenario sections; flags and --set apply on top")
    p.add_argument("--out", default="sweeps/table3", help="output folder (default: sweeps/table3)")
    p.add_argument("--address", default=None, help="join an existing Ray cluster (default: RAY_ADDRESS, else a local cluster)")
    p.add_argument("--workers", type=int, default=None, help="CPUs of the local cluster (default: all cores)")
    p.add_argument("--checkpoint-every", type=int, default=None, help=f"episodes between a cell's checkpoints (default {grid.checkpoint_every})")
    p.add_argument("--no-references", action="store_true", help="skip the constant/gap/sumo reference cells")
    p.add_argument("--results-from", action="append", default=[], metavar="CSV",
                   help="results.csv of the same grid run elsewhere (another machine, or an earlier run): its cells count as "
                        "finished and are not rerun; backend and episode counts are checked (repeatable)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_sweep)
    actions = p.add_subparsers(dest="sweep_action", metavar="[compare]")
    c = actions.add_parser("compare", help="two runs of one grid side by side: the cells the same to the digit, the means "
                                           "inside each other's CI")
    c.add_argument("a", help="a sweep folder or a results CSV")
    c.add_argument("b", help="the other")
    c.add_argument("--names", nargs=2, default=["A", "B"], help="column names of the two (default: A B)")
    c.add_argument("--out", default=None, help="also write the table to this markdown file")
    c.set_defaults(func=cmd_sweep_compare)


def _add_table(sub) -> None:
    p = sub.add_parser("table", help="mean +- 95%% CI over seeds per label, model and task, from sweeps or results CSVs; "
                                     "with --paired, the differences to one label paired by seed")
    p.add_argument("sources", nargs="+", metavar="[LABEL=]PATH[:MODEL]",
                   help="a sweep folder or results CSV, optionally labelled and cut to one model; a label given twice is one group")
    p.add_argument("--paired", default=None, metavar="LABEL", help="also each group's C.R. and A.V. minus this label's, by seed")
    p.add_argument("--table3", action="store_true", help="the paper's Table III layout of one sweep's results CSV (as table3.md)")
    p.add_argument("--rank", action="store_true",
                   help="rliable's statistics instead: IQM of C.R. and A.V. over seeds and tasks with stratified-bootstrap "
                        "intervals, and the probability that --of improves on each other model")
    p.add_argument("--of", default=None, help="with --rank: the model whose probability of improvement is given (default: cgrl, "
                                              "when its rows are there; with labels, LABEL:MODEL)")
    p.add_argument("--profile", default=None, metavar="FIGURE", help="write rliable's performance profiles of C.R. (a PNG)")
    p.add_argument("--out", default=None, help="also write the table(s) to this markdown file")
    p.set_defaults(func=cmd_table)


def _add_evaluate(sub) -> None:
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


def _add_plot(sub) -> None:
    p = sub.add_parser("plot", help="training curves (reward and loss, smoothed) of runs, or of a sweep folder (the paper's Fig. 3, "
                                    "and rliable's performance profiles of C.R. beside it as OUT-profile.png), as a PNG")
    p.add_argument("run_dirs", nargs="+")
    p.add_argument("--out", default=None, help="PNG path (default: <first run>/curves.png)")
    p.add_argument("--window", type=int, default=50, help="smoothing window in episodes")
    p.set_defaults(func=cmd_plot)


def _add_frontier(sub) -> None:
    from cgrl_sumo.experiments.frontier import DISTANCES, HORIZONS

    p = sub.add_parser("frontier", help="C.R. against A.V. and arrival: the gap rule over a grid, constant, sumo and "
                       "every learner of the sweeps, on the same held-out episodes (frontier-<task>.png/.md)")
    p.add_argument("sweeps", nargs="*", help="sweep folders, or LABEL=FOLDER (their results.csv)")
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    p.add_argument("--episodes", type=int, default=2000, help="held-out episodes per rule point (the sweep's --eval-episodes)")
    p.add_argument("--out", default="docs/figures", help="folder of the figures and tables")
    p.add_argument("--cache", default=None, help="folder of the rule points' JSON (default: runs/frontier-cache); a rerun reuses them")
    p.add_argument("--workers", type=int, default=1, help="processes for the rule points, one SUMO each")
    p.add_argument("--backend", default="sumo")
    p.add_argument("--distances", nargs="+", type=float, default=list(DISTANCES), help="[m] the gap rule's safe distances")
    p.add_argument("--horizons", nargs="+", type=float, default=list(HORIZONS), help="[s] the gap rule's horizons")
    p.add_argument("--route-rule", action="store_true",
                   help="also the gap rule predicting each HV along its lane (prediction=route: the net's routes through the "
                        "junction), its points and front drawn beside the constant-velocity rule's")
    p.add_argument("--rules-from", default=None, metavar="DIR",
                   help="read the rule and reference points from the frontier-<task>.md tables in DIR instead of computing them")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_frontier)


def _add_budget(sub) -> None:
    p = sub.add_parser("budget", help="held-out C.R. and A.V. against training episodes, from the snapshots runs kept "
                       "(train/sweep --set run.snapshots=\"250 500\"); PNG and a table beside it")
    p.add_argument("runs", nargs="*", help="run folders or sweep folders")
    p.add_argument("--episodes", type=int, default=2000, help="held-out episodes per point (cached in each run's evaluation/)")
    p.add_argument("--csv", default=None, help="also write the points here, one row per run and budget")
    p.add_argument("--results-from", default=None, metavar="CSV", help="draw the points of a --csv written before; run nothing")
    p.add_argument("--workers", type=int, default=1, help="processes per evaluation, one SUMO each")
    p.add_argument("--out", default="budget.png", help="PNG path; the table is written beside it as .md")
    p.add_argument("--tasks", nargs="+", help="only the runs of these tasks (the scenario's task name; default: all)")
    p.add_argument("--models", nargs="+", help="only the runs of these models (default: all)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_budget)


def _add_inspect(sub) -> None:
    p = sub.add_parser("inspect", help="PNG of one state's observed adjacency beside CGRL's causal adjacency")
    p.add_argument("run_dir")
    p.add_argument("--episode-seed", type=int, default=0, help="env seed of the episode to play")
    p.add_argument("--step", type=int, default=2, help="decisions to play (greedy) before drawing")
    p.add_argument("--out", default=None, help="PNG path (default: RUN_DIR/inspect_seed<S>_step<K>.png, or RUN_DIR/relevance.png)")
    p.add_argument("--relevance", action="store_true",
                   help="ROC AUC of A_c, GATv2 attention and inverse distance against SUMO's relevant HVs (leader, junction foes)")
    p.add_argument("--episodes", type=int, default=200, help="with --relevance: held-out episodes (default 200)")
    p.add_argument("--seed", type=int, default=0, help="with --relevance: evaluation seed")
    p.add_argument("--json", action="store_true", help="with --relevance: print the report as JSON")
    p.set_defaults(func=cmd_inspect)


def _warn_one_line(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"cgrl-sumo: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    warnings.showwarning = _warn_one_line
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:  # Ctrl-C: whatever was running saved what it could and said so
        return 130
    except ConfigError as error:  # a --set/--hv-count value (scenario files raise InputError with their path)
        print(f"cgrl-sumo: error: --set {error}", file=sys.stderr)
        return error.exit_code
    except InputError as error:
        print(f"cgrl-sumo: error: {error}", file=sys.stderr)
        return error.exit_code


if __name__ == "__main__":
    sys.exit(main())
