"""``sweep`` (and ``sweep compare``), ``table``: grids of runs and the tables read from them."""

from __future__ import annotations

import argparse

from cgrl_sumo.errors import InputError
from cgrl_sumo.learn.presets import LEARNER_PRESETS


def add_sweep(sub) -> None:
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


def add_table(sub) -> None:
    p = sub.add_parser("table", help="mean +- 95%% CI over seeds per label, model and task, from sweeps or results CSVs; "
                                     "with --paired, the differences to one label paired by seed")
    p.add_argument("sources", nargs="+", metavar="[LABEL=]PATH[:MODEL]",
                   help="a sweep folder or results CSV, optionally labelled and cut to one model; a label given twice is one group")
    p.add_argument("--paired", default=None, metavar="LABEL", help="also each group's C.R. and A.V. minus this label's, by seed")
    p.add_argument("--table3", action="store_true", help="the paper's Table III layout of one sweep's results CSV (as table3.md)")
    p.add_argument("--brief", action="store_true", help="with --table3: C.R. with its CI and A.V. alone (the README's table)")
    p.add_argument("--docs", action="store_true",
                   help="the sources are markdown files: rewrite each table marked <!-- table: COMMAND --> ... <!-- end table --> "
                        "with what COMMAND prints today (tests/test_docs.py checks that none differs)")
    p.add_argument("--rank", action="store_true",
                   help="rliable's statistics instead: IQM of C.R. and A.V. over seeds and tasks with stratified-bootstrap "
                        "intervals, and the probability that --of improves on each other model")
    p.add_argument("--of", default=None, help="with --rank: the model whose probability of improvement is given (default: cgrl, "
                                              "when its rows are there; with labels, LABEL:MODEL)")
    p.add_argument("--profile", default=None, metavar="FIGURE", help="write rliable's performance profiles of C.R. (a PNG)")
    p.add_argument("--out", default=None, help="also write the table(s) to this markdown file")
    p.set_defaults(func=cmd_table)


def cmd_table(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.tables import paired_table, parse_source, summary_table, table3_from_csv
    from cgrl_sumo.files import write_text

    if args.docs:
        from cgrl_sumo.experiments.tables import refresh_doc_tables

        for source in args.sources:
            path = Path(source)
            if not path.is_file():
                raise InputError(f"{path}: --docs: not found")
            old = path.read_text()
            new = refresh_doc_tables(old, doc_table_output)
            if new != old:
                write_text(path, new)
            print(f"{path}: {'rewritten' if new != old else 'unchanged'}")
        return 0
    if args.table3:
        if len(args.sources) != 1 or args.paired or args.rank:
            raise InputError("--table3: takes one results CSV and no --paired or --rank (its table holds the ranking)")
        text = table3_from_csv(Path(args.sources[0]), brief=args.brief)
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


def doc_table_output(command: str) -> str:
    """What ``command`` (a ``cgrl-sumo table ...`` line of a docs marker, run from the
    repository's root) prints."""
    import contextlib
    import io
    import shlex

    parser = argparse.ArgumentParser(prog="cgrl-sumo")
    add_table(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(shlex.split(command)[1:])
    if args.docs or args.out:
        raise InputError(f"{command}: a docs table's command prints its table (no --docs, no --out)")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        cmd_table(args)
    return printed.getvalue()
