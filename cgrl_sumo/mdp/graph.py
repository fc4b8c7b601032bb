"""The observation graph (paper IV-A, SPEC section 5), independent of any simulator.

``features`` row i is [presence, x, y, vx, vy, cos_h, sin_h]: row 0 the ego, then the
nearest vehicles by Euclidean distance, absent rows all zero. x, y, vx, vy are mapped
linearly to [-1, 1] from highway-env's Kinematics default ranges and clipped.
``adjacency`` e_ij = 1 iff i != j, both present, |x_i - x_j| < dx and |y_i - y_j| < dy,
in unnormalised metres (``GraphConfig.rule="paper"``), or their distance is below
``radius`` (``rule="radius"``); symmetric with a zero diagonal (layers add self-loops).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cgrl_sumo.config import EnvConfig, GraphConfig
from cgrl_sumo.sim.vehicles import Vehicles

FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h")


class Graph(NamedTuple):
    features: np.ndarray  # (N, 7) float32
    adjacency: np.ndarray  # (N, N) float32
    rows: np.ndarray  # (n,) index into the Vehicles of each present row, ego first


def _scale(values: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    low, high = bounds
    return np.clip(2.0 * (values - low) / (high - low) - 1.0, -1.0, 1.0)


def unscale(values: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    """A feature column back to its unit (m, m/s): the inverse of the [-1, 1] mapping (exact
    inside the range; clipped values stay at its ends)."""
    low, high = bounds
    return low + (np.asarray(values) + 1.0) * (high - low) / 2.0


def build_graph(vehicles: Vehicles, graph: GraphConfig, env: EnvConfig) -> Graph:
    """Features and adjacency of the N-row graph around the ego (row 0 of ``vehicles``)."""
    N = graph.rows
    dx = vehicles.x - vehicles.x[0]
    dy = vehicles.y - vehicles.y[0]
    distance = np.hypot(dx[1:], dy[1:])
    nearest = 1 + np.argsort(distance, kind="stable")[: N - 1]
    rows = np.concatenate(([0], nearest))  # (n,)
    n = rows.size

    x, y = vehicles.x[rows], vehicles.y[rows]
    features = np.zeros((N, len(FEATURES)), dtype=np.float32)
    features[:n, 0] = 1.0
    features[:n, 1] = _scale(x, env.x_range)
    features[:n, 2] = _scale(y, env.y_range)
    features[:n, 3] = _scale(vehicles.vx[rows], env.v_range)
    features[:n, 4] = _scale(vehicles.vy[rows], env.v_range)
    features[:n, 5] = np.cos(vehicles.heading[rows])
    features[:n, 6] = np.sin(vehicles.heading[rows])

    if graph.rule == "radius":
        close = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :]) < graph.radius  # (n, n)
    else:  # the paper's box
        close = (np.abs(x[:, None] - x[None, :]) < graph.dx) & (np.abs(y[:, None] - y[None, :]) < graph.dy)  # (n, n)
    np.fill_diagonal(close, False)
    adjacency = np.zeros((N, N), dtype=np.float32)
    adjacency[:n, :n] = close
    return Graph(features, adjacency, rows)
