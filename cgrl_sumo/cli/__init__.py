"""``cgrl-sumo``: the command line, one module per group of commands, each command's parser
beside its handler.

Bad input (a scenario, a model or task name, a run folder, a checkpoint) prints one line
naming the file and field to stderr and exits with code 2, with no traceback.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from cgrl_sumo.cli import bench, figures, nets, simulate, sweep, train
from cgrl_sumo.errors import ConfigError, InputError

# the commands in the order ``cgrl-sumo --help`` lists them
COMMANDS = (nets.add_build_net, bench.add_build_kernel, simulate.add_simulate, simulate.add_render, simulate.add_compare,
            bench.add_bench, nets.add_junctions, nets.add_scenario, train.add_train, sweep.add_sweep, train.add_rllib,
            train.add_evaluate, figures.add_plot, figures.add_frontier, figures.add_budget, figures.add_inspect, sweep.add_table)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cgrl-sumo",
        description="Causal graph RL (CGRL) for an unsignalized intersection on SUMO (and highway-env).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in COMMANDS:
        add(sub)
    return parser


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
