"""The paper's experiment as one command (``cgrl-sumo sweep``): models x tasks x seeds on Ray.

Every cell is a run folder (:class:`~cgrl_sumo.learn.train.Trainer`), trained and then evaluated
on the held-out seeds, as one Ray task: one CPU, run one after another in long-lived worker
processes (libsumo runs one simulation per process, and each cell closes its own before the
next starts; a cell's results depend on its seeds only, not on the cells before it in its
worker), and retries on worker death (``max_retries``). A retried or rerun cell resumes from its own checkpoint; a finished cell
(its ``result.json`` written) is skipped, so rerunning the same command is idempotent. The
reference drivers (``constant``, ``gap``, ``sumo``) run once per task on the same held-out
seeds as extra cells.

Layout of the output folder::

    sweep.json            the grid; a rerun with a different grid is refused
    runs/<run name>/      one run folder per cell (config.json, episodes.csv, checkpoint.pt,
                          evaluation/, result.json)
    references/<task>__<policy>.json
    imported/<cell>.json  rows of the same grid finished elsewhere (--results-from CSV)
    results.csv           one row per cell
    table3.md             the paper's Table III layout, mean +- 95% CI over seeds

Locally ``ray.init()`` starts a cluster of ``workers`` CPUs (default: the machine's cores);
``address`` (or ``RAY_ADDRESS``) joins an existing cluster, whose nodes must see the output
folder at the same path (shared storage) and have this package installed.

The package in three modules: :mod:`.spec` (the grid and its cells), :mod:`.cell` (one
cell's work, run inside its Ray task: training, evaluation, its result row), :mod:`.driver`
(the Ray driver) and :mod:`.results` (the typed result row, results.csv, table3.md).
"""

from cgrl_sumo.experiments.sweep.driver import run_sweep
from cgrl_sumo.experiments.sweep.results import ResultRow, collect, table3_brief, table3_markdown, write_results
from cgrl_sumo.experiments.sweep.spec import Cell, SweepSpec, cells_of

__all__ = ["Cell", "ResultRow", "SweepSpec", "cells_of", "collect", "run_sweep", "table3_brief", "table3_markdown", "write_results"]
