"""Which model is better, and how sure: rliable's statistics over seeds and tasks (Agarwal
et al., *Deep RL at the Edge of the Statistical Precipice*, 2021), from result rows.

A model's scores on one metric are a (seeds x tasks) matrix: one held-out C.R. or A.V. per
run. From it, through the ``rliable`` library:

- the **IQM** (interquartile mean of all its runs pooled over tasks) with a 95 %
  stratified-bootstrap interval (seeds resampled within each task);
- the **probability of improvement** P(X > Y): the chance that a run of X, on a task drawn at
  random, beats a run of Y on it (Mann-Whitney per task, averaged), with its interval;
  "beats" is a lower C.R., a higher A.V.;
- **performance profiles**: the fraction of a model's runs with C.R. at most t, for every t.

The per-task Student-t means of Table III stay beside these: they answer "how well", these
"which is better".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cgrl_sumo.errors import InputError

# metric -> (name, +1 where higher is better, -1 where lower is)
METRICS = {"collision_pct": ("C.R. %", -1), "avg_speed": ("A.V. m/s", 1)}
# bootstrap resamples: rliable's default for interval estimates is 50,000, for profiles 2,000;
# at 2,000 an interval's end moves by a few hundredths between seeds of the bootstrap, against
# intervals points wide, and a table of seven models takes seconds instead of minutes
REPS = 2_000


def _rliable():
    try:
        from rliable import library, metrics
    except ImportError:  # a core dependency; said plainly if an environment lacks it
        raise InputError('rliable: not installed; pip install "rliable>=1.2,<1.3"') from None
    return library, metrics


def _estimates(library, scores: dict, func, reps: int, seed: int):
    """rliable's interval estimates, seeded: the same table on every run. rliable 1.2's
    stratified bootstrap draws its resamples from numpy's global generator
    (``np.random.choice`` in ``update_indices``), not from the ``random_state`` it is given,
    so the global generator is seeded for the call and put back after it. arch, under
    rliable, warns that a RandomState seed will go; rliable 1.2 passes no other kind."""
    import warnings

    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="random_state is deprecated")
            return library.get_interval_estimates(scores, func, reps=reps, random_state=np.random.RandomState(seed))
    finally:
        np.random.set_state(saved)


def score_matrices(rows: list[dict], metric: str) -> tuple[dict[str, np.ndarray], list[str]]:
    """model -> (seeds, tasks) scores of ``metric`` over the tasks every model has, and those
    tasks; a model's seeds are those it has on every task. Learner rows only."""
    learners = [r for r in rows if r["kind"] == "model"]
    models = list(dict.fromkeys(r["model"] for r in learners))
    tasks = [t for t in dict.fromkeys(r["task"] for r in learners) if all(any(r["model"] == m and r["task"] == t for r in learners)
                                                                            for m in models)]
    if not tasks:
        raise InputError("ranking: no task that every model has finished")
    found = {}
    for model in models:
        by_task = {t: {str(r["seed"]): float(r[metric]) for r in learners if r["model"] == model and r["task"] == t} for t in tasks}
        seeds = sorted(set.intersection(*(set(v) for v in by_task.values())), key=int)
        if len(seeds) >= 2:
            found[model] = np.array([[by_task[t][s] for t in tasks] for s in seeds])
    if len(found) < 1:
        raise InputError("ranking: needs a model with at least 2 seeds on every task")
    return found, tasks


def iqm_estimates(rows: list[dict], metric: str, reps: int = REPS, seed: int = 0) -> dict[str, tuple[float, float, float]]:
    """model -> (IQM, lower, upper) of ``metric`` (its own units), 95 % stratified bootstrap."""
    library, metrics = _rliable()
    scores, _ = score_matrices(rows, metric)
    point, interval = _estimates(library, scores, lambda x: np.array([metrics.aggregate_iqm(x)]), reps, seed)
    return {m: (float(point[m][0]), float(interval[m][0, 0]), float(interval[m][1, 0])) for m in scores}


def improvement_estimates(rows: list[dict], of: str, metric: str, reps: int = REPS, seed: int = 0) -> dict[str, tuple[float, float, float]]:
    """other model -> (P(``of`` beats it), lower, upper) on ``metric``, 95 % stratified bootstrap."""
    library, metrics = _rliable()
    scores, _ = score_matrices(rows, metric)
    if of not in scores:
        raise InputError(f"--of {of}: no rows of that model with 2+ seeds on every task (models: {', '.join(scores)})")
    sign = METRICS[metric][1]
    pairs = {other: (sign * scores[of], sign * scores[other]) for other in scores if other != of}
    point, interval = _estimates(library, pairs, metrics.probability_of_improvement, reps, seed)
    return {m: (float(np.squeeze(point[m])), float(np.squeeze(interval[m][0])), float(np.squeeze(interval[m][1]))) for m in pairs}


def ranking_markdown(rows: list[dict], of: str | None = "cgrl", reps: int = REPS, strict: bool = True) -> str:
    """The IQM of C.R. and A.V. per model, then P(``of`` beats each other model) on both
    (``of`` None: no such block; ``of`` without 2+ seeds on every task: an InputError, or with
    ``strict`` false no such block)."""
    _, tasks = score_matrices(rows, "collision_pct")
    iqm = {metric: iqm_estimates(rows, metric, reps) for metric in METRICS}
    seeds = {m: len(s) for m, s in score_matrices(rows, "collision_pct")[0].items()}
    lines = [f"IQM over seeds and tasks ({', '.join(tasks)}), 95 % stratified-bootstrap intervals (rliable, {reps} resamples):", "",
             "| model | runs | IQM C.R. % | IQM A.V. m/s |", "| --- | ---: | ---: | ---: |"]
    for model in iqm["collision_pct"]:
        cells = [f"{p:.2f} [{lo:.2f}, {hi:.2f}]" for p, lo, hi in (iqm[metric][model] for metric in METRICS)]
        lines.append(f"| {model} | {seeds[model]} x {len(tasks)} | " + " | ".join(cells) + " |")
    if of is not None and (strict or of in iqm["collision_pct"]) and len(iqm["collision_pct"]) > 1:
        better = {metric: improvement_estimates(rows, of, metric, reps) for metric in METRICS}
        lines += ["", f"Probability that {of} improves on each model (a run of {of} against one of the other, on a task drawn at "
                      "random; 0.5 is a tie), 95 % stratified-bootstrap intervals:", "",
                  f"| {of} against | P(lower C.R.) | P(higher A.V.) |", "| --- | ---: | ---: |"]
        for other in better["collision_pct"]:
            cells = [f"{p:.2f} [{lo:.2f}, {hi:.2f}]" for p, lo, hi in (better[metric][other] for metric in METRICS)]
            lines.append(f"| {other} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def profile_figure(rows: list[dict], out: Path, reps: int = REPS) -> Path:
    """rliable's performance profiles of C.R.: the fraction of each model's runs (all tasks)
    with C.R. at most t, with 95 % bootstrap bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cgrl_sumo.experiments.plot import save_figure

    library, _ = _rliable()
    scores, tasks = score_matrices(rows, "collision_pct")
    top = max(float(s.max()) for s in scores.values())
    thresholds = np.linspace(0.0, np.ceil(top + 1.0), 101)
    # rliable counts runs whose score exceeds tau: on -C.R. against -t, the runs with C.R. below t
    profiles, bands = library.create_performance_profile({m: -s for m, s in scores.items()}, -thresholds, reps=reps)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for model in scores:
        ax.plot(thresholds, profiles[model], label=model, lw=1.6)
        ax.fill_between(thresholds, bands[model][0], bands[model][1], alpha=0.15)
    ax.set_xlabel("C.R. threshold t (%)")
    ax.set_ylabel("fraction of runs with C.R. <= t")
    ax.set_title(f"Performance profiles over {', '.join(tasks)}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return save_figure(fig, out)
