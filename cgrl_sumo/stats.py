"""Statistics every layer uses: confidence intervals over seeds and ROC AUC. NumPy and the
standard library only."""

from __future__ import annotations

import math

import numpy as np

# Student-t 97.5% quantiles for 1..30 degrees of freedom (95% CIs over seeds or runs).
T_975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
         2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def t_975(dof: int) -> float:
    """The Student-t 97.5% quantile for ``dof`` >= 1 degrees of freedom (the normal's 1.96 beyond 30)."""
    return T_975[dof - 1] if dof <= len(T_975) else 1.96


def mean_ci(values: list[float]) -> tuple[float, float]:
    """The mean and the half-width of its 95% Student-t confidence interval (NaN for one value)."""
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, float("nan")
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    t = t_975(n - 1)
    return mean, t * std / math.sqrt(n)


def roc_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Mann-Whitney ROC AUC with average ranks for ties; nan without both classes."""
    labels = labels.astype(bool)
    positives, negatives = int(labels.sum()), int((~labels).sum())
    if positives == 0 or negatives == 0:
        return float("nan")
    order = np.argsort(scores, kind="mergesort")
    _, first, counts = np.unique(scores[order], return_index=True, return_counts=True)  # runs of ties
    ranks = np.empty(len(scores))
    ranks[order] = np.repeat(first + (counts + 1) / 2, counts)  # each tie's average 1-based rank
    return float((ranks[labels].sum() - positives * (positives + 1) / 2) / (positives * negatives))


def format_mean_ci(values: list[float], digits: int = 1) -> str:
    """ "mean +- CI" of the values that are numbers (None and NaN left out), the CI omitted
    for one value; "n/a" when none is."""
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if not values:
        return "n/a"
    mean, ci = mean_ci(values)
    return f"{mean:.{digits}f}" + ("" if math.isnan(ci) else f" +- {ci:.{digits}f}")
