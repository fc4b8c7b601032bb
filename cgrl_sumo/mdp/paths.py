"""Map geometry the observation and the gap rule plan on: the ego's lane centre line through
the junction (:class:`EgoPath`) and every route's (:class:`LanePaths`), in the common frame."""

from __future__ import annotations

import numpy as np


def _clip(values, low: float = -1.0, high: float = 1.0):
    """``np.clip``'s values (NaN kept) without its Python wrapper, which costs more than the
    clip itself on the few values of one graph (build_graph runs at every decision)."""
    return np.minimum(np.maximum(values, low), high)



class EgoPath:
    """The ego's lane centre line through the junction in the common frame (map geometry
    only): what :class:`~cgrl_sumo.mdp.policies.GapAcceptance` plans on and what the map
    features measure against."""

    def __init__(self, points: np.ndarray, stop_line: float):
        self.points = np.asarray(points, dtype=np.float64)  # (P, 2)
        self.start, self.segments = self.points[:-1], np.diff(self.points, axis=0)  # (S, 2)
        self.lengths = np.hypot(*self.segments.T)  # (S,)
        self.arc = np.concatenate(([0.0], np.cumsum(self.lengths)))  # (P,)
        self.stop_line = float(stop_line)  # [m] along the path: the end of the origin edge

    @classmethod
    def of(cls, scenario) -> EgoPath:
        from cgrl_sumo.sim.network import ego_path

        path = ego_path(scenario.net_file, scenario.ego.origin_route, scenario.ego.destination_route)
        return cls(np.asarray(path.points) - np.asarray(scenario.net.centre), path.stop_line)

    def project(self, x: float, y: float) -> tuple[float, np.ndarray]:
        """Arc length of a point's projection on the path, and the segment's direction there."""
        lengths2 = self.lengths**2
        along = _clip(((np.array([x, y]) - self.start) * self.segments).sum(axis=1) / lengths2, 0.0, 1.0)  # (S,)
        foot = self.start + along[:, None] * self.segments
        k = int(np.argmin(np.hypot(*(foot - [x, y]).T)))
        return float(self.arc[k] + along[k] * self.lengths[k]), self.segments[k]

    def crossings(self, x: np.ndarray, y: np.ndarray, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where each vehicle's heading line (ahead of it) first crosses the path: (distance
        along its heading [m], the path's arc length there [m]), NaN where it does not."""
        ux, uy = np.cos(heading)[:, None], np.sin(heading)[:, None]  # (H, 1)
        dx, dy = self.segments[None, :, 0], self.segments[None, :, 1]  # (1, S)
        ax, ay = self.start[None, :, 0] - x[:, None], self.start[None, :, 1] - y[:, None]  # (H, S)
        denom = ux * dy - uy * dx
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (ax * dy - ay * dx) / denom  # along the heading
            s = (ax * uy - ay * ux) / denom  # along the segment, 0..1
        hit = (np.abs(denom) > 1e-9) & (t >= 0) & (s >= 0) & (s <= 1)
        t = np.where(hit, t, np.inf)
        k = np.argmin(t, axis=1)  # (H,) the first crossing
        rows = np.arange(x.size)
        distance = t[rows, k]
        arc = self.arc[k] + s[rows, k] * self.lengths[k]
        missing = ~np.isfinite(distance)
        return np.where(missing, np.nan, distance), np.where(missing, np.nan, arc)

    def at(self, arcs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The points at arc lengths ``arcs`` (held at the ends)."""
        return np.interp(arcs, self.arc, self.points[:, 0]), np.interp(arcs, self.arc, self.points[:, 1])

    def distances(self, arcs: np.ndarray, times: np.ndarray, x: np.ndarray, y: np.ndarray, vx: np.ndarray,
                  vy: np.ndarray) -> np.ndarray:
        """(H, T) centre distances between the ego at arc lengths ``arcs`` of the path (an
        :func:`ego_plan`) and each vehicle at constant velocity, at ``times``: the prediction of
        the gap rule and of ``graph.approach``."""
        ego_x, ego_y = self.at(arcs)  # (T,)
        hv_x = x[:, None] + vx[:, None] * times[None]  # (H, T)
        hv_y = y[:, None] + vy[:, None] * times[None]
        return np.hypot(hv_x - ego_x[None], hv_y - ego_y[None])


class LanePaths:
    """The centre line of every route through the junction (map geometry: what a driver with
    a map knows of the lanes), to predict each vehicle along its lane instead of along its
    heading: the ``route`` prediction of ``graph.approach`` and of the ``gap`` rule.

    A vehicle is on a route's path where its centre lies within ``lateral`` metres of the
    line and its heading within acos(``alignment``) of the line's direction there; before the
    junction that is every route of its arm (its turn unknown), inside it the lane it took.
    It is predicted to drive each of them at its present speed (past the line's end: straight
    on); a vehicle on no path is predicted at constant velocity."""

    def __init__(self, paths: list[EgoPath], turns: list[int], lateral: float = 1.5, alignment: float = 0.8):
        self.paths, self.turns = paths, np.asarray(turns)
        self.lateral, self.alignment = lateral, alignment
        # every path's segments in one (P, S) layout, padded past each path's last (never the nearest)
        P, S = len(paths), max(path.lengths.size for path in paths)
        self._start, self._segments = np.zeros((P, S, 2)), np.zeros((P, S, 2))
        self._lengths, self._arc, self._padding = np.ones((P, S)), np.zeros((P, S)), np.ones((P, S), dtype=bool)
        for p, path in enumerate(paths):
            n = path.lengths.size
            self._start[p, :n], self._segments[p, :n], self._lengths[p, :n] = path.start, path.segments, path.lengths
            self._arc[p, :n], self._padding[p, :n] = path.arc[:-1], False
        self._ends = [(path.arc[-1], path.segments[-1] / path.lengths[-1]) for path in paths]  # each line's end, and its direction there

    @classmethod
    def of(cls, scenario) -> LanePaths:
        from cgrl_sumo.sim.network import ego_path, route_turns

        net, centre = scenario.net, np.asarray(scenario.net.centre)
        codes = route_turns(scenario.net_file, scenario.junction)
        routes = [route for route in net.routes if route in codes]
        paths = []
        for entry, exit in routes:  # each along its arms' chains
            path = ego_path(scenario.net_file, net.chain(entry), net.chain(exit))
            paths.append(EgoPath(np.asarray(path.points) - centre, path.stop_line))
        return cls(paths, [codes[route] for route in routes])

    def locate(self, x: np.ndarray, y: np.ndarray, heading: np.ndarray,
               turns: np.ndarray | None = None) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Where H vehicles are on the paths: (path index, the vehicles on it (M,), their arc
        lengths along it (M,)) for each path any is on; ``turns`` (H,), where >= 0, keeps a
        vehicle on its turn's paths only."""
        points = np.stack([x, y], axis=1)  # (H, 2)
        direction = np.stack([np.cos(heading), np.sin(heading)], axis=1)
        rel = points[:, None, None, :] - self._start[None]  # (H, P, S, 2)
        along = _clip((rel * self._segments[None]).sum(axis=3) / self._lengths**2, 0.0, 1.0)  # (H, P, S)
        offset = rel - along[..., None] * self._segments[None]
        lateral = np.hypot(offset[..., 0], offset[..., 1])
        lateral[:, self._padding] = np.inf
        k = np.argmin(lateral, axis=2)  # (H, P) each path's nearest segment
        p = np.arange(len(self.paths))[None]
        nearest = np.take_along_axis(lateral, k[..., None], axis=2)[..., 0]
        on = (nearest < self.lateral) & ((direction[:, None, :] * self._segments[p, k]).sum(axis=2) > self.alignment * self._lengths[p, k])
        if turns is not None:
            on &= (turns[:, None] < 0) | (turns[:, None] == self.turns[None])
        arcs = self._arc[p, k] + np.take_along_axis(along, k[..., None], axis=2)[..., 0] * self._lengths[p, k]  # (H, P)
        return [(q, np.flatnonzero(on[:, q]), arcs[on[:, q], q]) for q in np.flatnonzero(on.any(axis=0))]

    def predict(self, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, heading: np.ndarray, times: np.ndarray,
                turns: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Predicted centres of H vehicles at ``times`` (T,): (owner (K,), x (K, T), y (K, T)),
        one row per path a vehicle is on (:meth:`locate`) and one at constant velocity for a
        vehicle on none."""
        speed = np.hypot(vx, vy)
        owners, xs, ys = [], [], []
        matched = np.zeros(x.size, dtype=bool)
        for p, index, arc in self.locate(x, y, heading, turns):
            path = self.paths[p]
            arcs = arc[:, None] + speed[index, None] * times[None]  # (M, T)
            end, last = self._ends[p]
            beyond = np.maximum(arcs - end, 0.0)  # past the end: straight on
            xs.append(np.interp(arcs, path.arc, path.points[:, 0]) + beyond * last[0])
            ys.append(np.interp(arcs, path.arc, path.points[:, 1]) + beyond * last[1])
            owners.append(index)
            matched[index] = True
        free = np.flatnonzero(~matched)
        owners.append(free)
        xs.append(x[free, None] + vx[free, None] * times[None])
        ys.append(y[free, None] + vy[free, None] * times[None])
        return np.concatenate(owners), np.concatenate(xs), np.concatenate(ys)

    @staticmethod
    def closest(prediction: tuple[np.ndarray, np.ndarray, np.ndarray], ego_x: np.ndarray, ego_y: np.ndarray,
                count: int) -> tuple[np.ndarray, np.ndarray]:
        """Per vehicle, the closest its predictions come to the ego at ``ego_x, ego_y`` (T,)
        and the time index of it: ((H,) distance [m], (H,) int), over all its paths."""
        owner, px, py = prediction
        gap = np.hypot(px - ego_x[None], py - ego_y[None])  # (K, T)
        k = np.argmin(gap, axis=1)
        best = gap[np.arange(k.size), k]
        distance, when = np.full(count, np.inf), np.zeros(count, dtype=np.int64)
        for j in np.argsort(-best, kind="stable"):  # the smallest written last
            distance[owner[j]], when[owner[j]] = best[j], k[j]
        return distance, when
