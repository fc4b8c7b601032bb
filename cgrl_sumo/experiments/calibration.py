"""The demand sweep behind the calibration of the bundled tasks (``cgrl-sumo simulate
--demand-sweep ...``): reference and baseline policies at each main-road rate."""

from __future__ import annotations

import sys
from pathlib import Path

from cgrl_sumo.errors import InputError
from cgrl_sumo.mdp.simulate import simulate_policy
from cgrl_sumo.sim.scenario import load_scenario


def demand_sweep(scenario: str, main_rates: list[float], policies: list[str], episodes: int, seed: int = 0,
                 backend: str = "sumo", overrides: dict | None = None, heldout: bool = False,
                 progress: bool = True) -> list[dict]:
    """One row per (main-road rate, policy); the minor rate keeps the scenario's minor/main ratio."""
    base = load_scenario(scenario)
    if overrides:
        base = base.with_overrides(**overrides)
    ratio = base.traffic.minor_rate / base.traffic.main_rate if base.traffic.main_rate > 0 else 0.5
    rows = []
    for rate in main_rates:
        at_rate = base.with_overrides(traffic__main_rate=rate, traffic__minor_rate=rate * ratio)
        for policy in policies:
            summary = simulate_policy(at_rate, policy, episodes, seed, backend, heldout=heldout)
            rows.append({"task": base.task, "main_rate": rate, "minor_rate": rate * ratio, "policy": policy} | summary)
            if progress:
                print(f"  main_rate {rate:.3f}  {policy:>8}: C.R. {summary['collision_pct']:5.1f} %  "
                      f"arrival {summary['arrival_pct']:5.1f} %", file=sys.stderr, flush=True)
    return rows


def run_demand_sweep(scenarios: list[str], main_rates: list[float], policies: list[str], episodes: int, seed: int = 0,
                     backend: str = "sumo", overrides: dict | None = None, heldout: bool = False, progress: bool = True,
                     figure: str | Path | None = None, calibrated: float | None = None) -> list[dict]:
    """:func:`demand_sweep` over several scenarios, and the figure (:func:`plot_demand`) when
    ``figure`` names a PNG. Every input is checked before the first episode runs."""
    for scenario in scenarios:
        load_scenario(scenario).with_overrides(**(overrides or {}))
    if backend != "sumo" and "sumo" in policies:
        raise InputError(f"--policies sumo: SUMO's own driver runs on --backend sumo only, not {backend!r}")
    if figure and not str(figure).endswith(".png"):
        raise InputError(f"--figure {figure}: must be a .png path")
    if any(not (rate >= 0) for rate in main_rates):
        raise InputError(f"--demand-sweep {' '.join(map(str, main_rates))}: rates must be >= 0 [veh/s per arm]")
    rows = []
    for scenario in scenarios:
        rows += demand_sweep(scenario, main_rates, policies, episodes, seed, backend, overrides, heldout, progress)
    if figure:
        plot_demand(rows, figure, calibrated=calibrated)
    return rows


def format_demand_rows(rows: list[dict]) -> str:
    """A line per (rate, policy): C.R., arrival and A.R."""
    return "\n".join(f"main_rate {row['main_rate']:.3f} minor_rate {row['minor_rate']:.3f}  {row['policy']:>8}: "
                     f"C.R. {row['collision_pct']:5.1f} %  arrival {row['arrival_pct']:5.1f} %  A.R. {row['avg_reward']:.2f}"
                     for row in rows)


def plot_demand(rows: list[dict], out: str | Path, calibrated: float | None = None) -> Path:
    """C.R. and arrival rate against demand, one line per policy (per task if several)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cgrl_sumo.experiments.plot import save_figure

    tasks = list(dict.fromkeys(r["task"] for r in rows))
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.2 * len(tasks), 6.4), squeeze=False, sharex=True)
    for column, task in enumerate(tasks):
        for policy in dict.fromkeys(r["policy"] for r in rows):
            mine = sorted((r for r in rows if r["task"] == task and r["policy"] == policy), key=lambda r: r["main_rate"])
            rates = [r["main_rate"] for r in mine]
            for row, (key, label) in enumerate((("collision_pct", "collision rate [%]"), ("arrival_pct", "arrival rate [%]"))):
                ax = axes[row, column]
                ax.errorbar(rates, [r[key] for r in mine], yerr=[r[f"{key}_ci95"] for r in mine], marker="o", ms=3,
                            capsize=2, label=policy)
                ax.set_ylabel(label)
                ax.set_ylim(-2, 102)
                ax.grid(alpha=0.3)
        axes[0, column].set_title(task)
        axes[1, column].set_xlabel("main-road demand [veh/s per arm]")
        if calibrated is not None:
            for ax in axes[:, column]:
                ax.axvline(calibrated, color="k", ls="--", lw=1)
    axes[0, 0].legend(title="policy", fontsize=8)
    if calibrated is not None:
        axes[1, 0].text(calibrated, 4, " calibrated", fontsize=8)
    return save_figure(fig, out, dpi=110)
