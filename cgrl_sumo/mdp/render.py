"""Top-down frames of the junction for ``render_mode="rgb_array"`` and ``cgrl-sumo render``.

The road is drawn once per env from the scenario's SUMO net (lanes, junction, stop lines) in
the common frame; each frame copies it and draws the vehicles as oriented boxes, the ego
highlighted, the observation graph's edges to the ego with their weight, and a caption. Both
backends are drawn on the scenario's net: the highway backend builds its own junction sized
like it (lane width, arm length), so its vehicles sit on the same road to within a metre.

Drawing uses Pillow (a dependency of matplotlib), not matplotlib: a frame costs about a
millisecond (``cgrl-sumo bench render``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from cgrl_sumo.sim.network import sumolib_net
from cgrl_sumo.sim.scenario import Scenario
from cgrl_sumo.sim.vehicles import Vehicles

RENDER_MODES = ("rgb_array", "human")
RENDER_FPS = 4  # frames per simulated second at one frame per decision (decision_interval 1 s): played 4x faster

GRASS, ASPHALT, JUNCTION, MARKING = (226, 232, 218), (96, 96, 102), (112, 112, 118), (245, 245, 245)
EGO, HV, CRASHED, EDGE = (220, 40, 40), (40, 90, 200), (255, 200, 0), (255, 140, 0)
SIDEWALK = (200, 200, 196)
# each road user's colour by its kind (config.road_users.KINDS): car, heavy, two-wheeler, pedestrian
KIND_COLOURS = (HV, (90, 40, 150), (30, 150, 70), (240, 130, 20))


class FrameRenderer:
    """Frames of one scenario: ``frame(vehicles, ...)`` -> uint8 (size, size, 3).

    ``extent`` [m] is the half-width of the square view around the junction centre (default:
    the arms' length plus the junction, at most 100 m).
    """

    def __init__(self, scenario: Scenario, size: int = 480, extent: float | None = None):
        self.scenario, self.size = scenario, size
        net = sumolib_net(scenario.net_file)
        cx, cy = scenario.net.centre
        arms = scenario.net  # the longest arm (its chain, inside arm_length), and a margin
        reach = max(sum(arms.span(e)[1] - arms.span(e)[0] for e in arms.chain(arm)) for arm in arms.chains)
        self.extent = extent or min(100.0, reach + 15.0)
        self.scale = size / (2 * self.extent)  # [px/m]
        self.centre = (cx, cy)
        self.background = self._draw_road(net)

    def to_pixels(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Common-frame metres to pixel columns and rows (y up on screen)."""
        return (np.asarray(x) + self.extent) * self.scale, (self.extent - np.asarray(y)) * self.scale

    def _net_points(self, shape: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
        cx, cy = self.centre
        u, v = self.to_pixels(np.array([p[0] - cx for p in shape]), np.array([p[1] - cy for p in shape]))
        return list(zip(u.tolist(), v.tolist()))

    def _draw_road(self, net) -> Image.Image:
        image = Image.new("RGB", (self.size, self.size), GRASS)
        draw = ImageDraw.Draw(image)
        node = net.getNode(self.scenario.junction)
        if len(node.getShape()) >= 3:
            draw.polygon(self._net_points(node.getShape()), fill=JUNCTION)
        for edge in net.getEdges(withInternal=True):
            function = edge.getFunction()
            for lane in edge.getLanes():
                width = max(1, round(lane.getWidth() * self.scale))
                walking = function == "walkingarea" or (lane.allows("pedestrian") and not lane.allows("passenger"))
                if function == "walkingarea" and len(lane.getShape()) >= 3:
                    draw.polygon(self._net_points(lane.getShape()), fill=SIDEWALK)
                    continue
                if function == "crossing":  # zebra stripes across the road
                    draw.line(self._net_points(lane.getShape()), fill=MARKING, width=width)
                    continue
                fill = SIDEWALK if walking else ASPHALT if function != "internal" else JUNCTION
                draw.line(self._net_points(lane.getShape()), fill=fill, width=width, joint="curve")
        for edge in node.getIncoming():  # stop lines across the end of each incoming lane
            if edge.getFunction() == "internal":
                continue
            for lane in edge.getLanes():
                (x0, y0), (x1, y1) = lane.getShape()[-2][:2], lane.getShape()[-1][:2]
                direction = np.array([x1 - x0, y1 - y0]) / max(1e-9, np.hypot(x1 - x0, y1 - y0))
                normal = np.array([-direction[1], direction[0]]) * lane.getWidth() / 2
                end = np.array([x1, y1])
                draw.line(self._net_points([tuple(end - normal), tuple(end + normal)]), fill=MARKING,
                          width=max(1, round(0.5 * self.scale)))
        return image

    def frame(self, vehicles: Vehicles, edges: np.ndarray | None = None, crashed: bool = False,
              caption: str = "") -> np.ndarray:
        """One frame: ``edges`` (V,) weights in [0, 1] of the ego's edge to each vehicle
        (0: no edge), drawn as lines from the ego; the ego outlined in yellow if ``crashed``."""
        image = self.background.copy()
        draw = ImageDraw.Draw(image)
        u, v = self.to_pixels(vehicles.x, vehicles.y)
        if edges is not None:
            for i in np.flatnonzero(np.asarray(edges) > 0):
                if i == 0:
                    continue
                weight = float(min(1.0, edges[i]))
                draw.line([(u[0], v[0]), (u[i], v[i])], fill=EDGE, width=max(1, round(1 + 3 * weight)))
        ego, traffic = self.scenario.ego, self.scenario.traffic
        for i in range(len(vehicles.ids) - 1, -1, -1):  # the ego last, on top
            kind = 0 if vehicles.kinds is None else int(vehicles.kinds[i])
            if vehicles.length is not None:
                length, width = float(vehicles.length[i]), float(vehicles.width[i])
            else:
                length, width = (ego.length, ego.width) if i == 0 else (traffic.length, traffic.width)
            fill = EGO if i == 0 else KIND_COLOURS[kind]
            if i and kind == len(KIND_COLOURS) - 1:  # a person: a dot, big enough to see
                radius = max(2.5, 0.5 * self.scale)
                draw.ellipse([(u[i] - radius, v[i] - radius), (u[i] + radius, v[i] + radius)], fill=fill, outline=(0, 0, 0))
                continue
            corners = _box(vehicles.x[i], vehicles.y[i], vehicles.heading[i], length, width)
            cu, cv = self.to_pixels(corners[:, 0], corners[:, 1])
            outline = CRASHED if (i == 0 and crashed) else (0, 0, 0)
            draw.polygon(list(zip(cu.tolist(), cv.tolist())), fill=fill, outline=outline, width=3 if outline == CRASHED else 1)
        if caption:
            draw.rectangle([(0, 0), (self.size, 14 * (caption.count("\n") + 1) + 6)], fill=(255, 255, 255))
            draw.multiline_text((5, 3), caption, fill=(0, 0, 0))
        return np.asarray(image)


def _box(x: float, y: float, heading: float, length: float, width: float) -> np.ndarray:
    """The four corners (4, 2) of a vehicle centred at (x, y)."""
    c, s = np.cos(heading), np.sin(heading)
    half = np.array([[length, width], [length, -width], [-length, -width], [-length, width]]) / 2
    return np.array([x, y]) + half @ np.array([[c, s], [-s, c]])


def write_animation(frames: list[np.ndarray], path: Path, fps: float = RENDER_FPS) -> Path:
    """Frames to a GIF (Pillow); ``.mp4`` needs imageio with its ffmpeg plugin."""
    path = Path(path)
    if path.suffix.lower() == ".gif":
        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
        return path
    if path.suffix.lower() == ".png":
        Image.fromarray(frames[-1]).save(path)
        return path
    try:
        import imageio.v3 as iio
    except ImportError:
        from cgrl_sumo.errors import InputError

        raise InputError(f"{path}: --out: {path.suffix} needs imageio and imageio-ffmpeg (pip install imageio imageio-ffmpeg); "
                         ".gif and .png work as they are") from None
    iio.imwrite(path, np.stack(frames), fps=fps)
    return path


def record_episode(env, policy, seed: int, rng: np.random.Generator, edge_weights=None) -> tuple[list[np.ndarray], dict]:
    """Frames of one episode from ``seed`` (the reset, then one per decision) and its last
    info. ``edge_weights(obs)`` -> (N,) sets the drawn weight of the ego's edges (CGRL's A_c)."""
    from cgrl_sumo.mdp.rollout import episode_steps

    frames, info = [], {}
    for step in episode_steps(env, policy, seed, rng):
        if not frames:  # the state the first action was taken in
            if edge_weights is not None:
                env.edge_weights = edge_weights(step.obs)
            frames.append(env.render())  # drawn after the step: render shows the latest state
        if edge_weights is not None:
            env.edge_weights = edge_weights(step.next_obs)
        frames.append(env.render())
        info = step.info
    return frames, info
