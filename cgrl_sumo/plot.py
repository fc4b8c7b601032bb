"""Training curves like the paper's Fig. 3: smoothed episode reward and loss, one line per run."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from cgrl_sumo.errors import InputError


def read_log(run_dir: Path) -> pd.DataFrame:
    path = Path(run_dir) / "episodes.csv"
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
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
