"""Training curves like the paper's Fig. 3: smoothed episode reward and loss, one line per run."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from cgrl_sumo.errors import InputError
from cgrl_sumo.learn.runs import CONFIG, LOG
from cgrl_sumo.sim.scenario import TASKS


def save_figure(fig, out: str | Path, dpi: int = 110) -> Path:
    """Lays out, writes (creating the folder) and closes a matplotlib figure."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def read_log(run_dir: Path) -> pd.DataFrame:
    path = Path(run_dir) / LOG
    if not path.is_file():
        raise InputError(f"{path}: run folder: episodes.csv not found")
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise InputError(f"{path}: episodes.csv: cannot be read ({error})") from None
    for column in ("episode", "return", "mean_loss"):
        if column not in frame:
            raise InputError(f"{path}: episodes.csv: column {column!r} missing")
    return frame


def plot_runs(run_dirs: list[Path], out: Path, window: int = 50) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_reward, ax_loss) = plt.subplots(1, 2, figsize=(11, 4))
    for run_dir in run_dirs:
        frame = read_log(run_dir)
        label = Path(run_dir).name
        ax_reward.plot(frame["episode"], frame["return"].rolling(window, min_periods=1).mean(), label=label)
        # the TD loss where logged (CGRL's total adds its causal objective; older logs have only the total)
        column = "mean_td_loss" if "mean_td_loss" in frame else "mean_loss"
        loss = pd.to_numeric(frame[column], errors="coerce")
        ax_loss.plot(frame["episode"], loss.rolling(window, min_periods=1).mean(),
                     label=label if column == "mean_td_loss" else f"{label} (total loss)")
    ax_reward.set(xlabel="episode", ylabel=f"episode reward (mean of {window})", title="Training reward")
    ax_loss.set(xlabel="episode", ylabel=f"TD loss (mean of {window})", title="Training loss", yscale="log")
    for ax in (ax_reward, ax_loss):
        ax.grid(alpha=0.3)
    ax_reward.legend(fontsize=7)
    ax_loss.legend(fontsize=7)
    return save_figure(fig, out, dpi=120)


def _finished_logs(sweep_dir: Path) -> tuple[dict, dict[tuple[str, str], list[pd.DataFrame]]]:
    """A sweep's grid and the episode logs of its finished cells by (task, model)."""
    import json

    try:
        grid = json.loads((sweep_dir / "sweep.json").read_text())["grid"]
    except (OSError, json.JSONDecodeError, KeyError) as error:
        raise InputError(f"{sweep_dir / 'sweep.json'}: sweep: cannot be read ({error})") from None
    runs: dict[tuple[str, str], list[pd.DataFrame]] = {}
    for config_path in sorted((sweep_dir / "runs").glob(f"*/{CONFIG}")):
        if not (config_path.parent / "result.json").is_file():  # finished cells only: curves of equal length
            continue
        saved = json.loads(config_path.read_text())
        key = (saved["scenario"]["task"], saved["train"]["run"]["model"])
        runs.setdefault(key, []).append(read_log(config_path.parent))
    if not runs:
        raise InputError(f"{sweep_dir}: sweep: no cell has finished yet")
    return grid, runs


def plot_sweep(sweep_dir: Path, out: Path, window: int = 50) -> Path:
    """The paper's Fig. 3 for a sweep: per task, training reward and TD loss of every model,
    the mean over seeds as a line and the min-max over seeds as a band."""
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    grid, runs = _finished_logs(Path(sweep_dir))
    tasks = [t for t in TASKS if any(k[0] == t for k in runs)] + sorted({k[0] for k in runs} - set(TASKS))
    models = [m for m in grid["models"] if any(k[1] == m for k in runs)]
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.6 * len(tasks), 7), squeeze=False)
    for column, task in enumerate(tasks):
        for model in models:
            frames = runs.get((task, model))
            if not frames:
                continue
            length = min(len(f) for f in frames)
            for row, name in enumerate(("return", "mean_td_loss")):
                values = np.stack([
                    pd.to_numeric(f[name if name in f else "mean_loss"], errors="coerce")[:length]
                    .rolling(window, min_periods=1).mean().to_numpy() for f in frames
                ])  # (seeds, episodes)
                episodes = np.arange(length)
                ax = axes[row, column]
                with warnings.catch_warnings():  # episodes before the first update have no loss (all NaN)
                    warnings.simplefilter("ignore", RuntimeWarning)
                    mean, low, high = np.nanmean(values, axis=0), np.nanmin(values, axis=0), np.nanmax(values, axis=0)
                line, = ax.plot(episodes, mean, label=model, lw=1.2)
                ax.fill_between(episodes, low, high, color=line.get_color(), alpha=0.15)
        counts = [len(runs[(task, m)]) for m in models if (task, m) in runs]
        seeds = f"{min(counts)}" if min(counts) == max(counts) else f"{min(counts)}-{max(counts)}"
        axes[0, column].set(title=f"{task} ({seeds} of {len(grid['seeds'])} seeds per model)", xlabel="episode",
                            ylabel=f"episode reward (mean of {window})")
        axes[1, column].set(xlabel="episode", ylabel=f"TD loss (mean of {window})")
        if any(np.nanmax(line.get_ydata(), initial=0) > 0 for line in axes[1, column].get_lines()):
            axes[1, column].set_yscale("log")
        for ax in axes[:, column]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    return save_figure(fig, out, dpi=110)
