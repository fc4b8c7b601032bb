"""What the commands share: JSON output and the scenario's arguments and settings."""

from __future__ import annotations

import argparse
import json

from cgrl_sumo.config import split_settings


def print_json(obj) -> None:
    """One JSON object; NaN and inf (e.g. no crossing observed) become null."""
    from cgrl_sumo.files import json_clean

    print(json.dumps(json_clean(obj), indent=2, default=str))


def scenario_args(parser: argparse.ArgumentParser, backend: bool = True) -> None:
    parser.add_argument("--scenario", default="left",
                        help="bundled task (left, straight, right, or their -mixed versions) or a scenario XML path (default: left)")
    if backend:
        parser.add_argument("--backend", default="sumo", help="simulator: sumo (default) or highway")
    parser.add_argument("--hv-count", type=int, default=None, help="override the scenario's HV count (same as --set traffic.hv_count=N)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                        help="any config field: scenario sections (env, ego, traffic, reward, graph, pedestrians, cyclists), "
                             "e.g. traffic.main_rate=0.2, and for train also run, model, learner, causal (repeatable)")


def settings_of(args, train: bool = False) -> tuple[dict, dict]:
    """``--set`` pairs (and ``--hv-count``) split into train settings and scenario overrides."""
    settings, scenario = split_settings(args.set, train)
    if getattr(args, "hv_count", None) is not None:
        scenario["traffic__hv_count"] = args.hv_count
    return settings, scenario


def overrides_of(args) -> dict:
    return settings_of(args)[1]
