"""What the SUMO backend hands SUMO besides the net: the HVs' routes, and the parameters and
speed factor of SUMO's own driver for the ego (the ``sumo`` reference). No libsumo here."""

from __future__ import annotations

import numpy as np

# The junction model of the reference driver (SUMO's defaults made explicit, impatience
# off so it never forces its way): jmTimegapMinor is the gap [s] it needs before a foe on
# a prioritised link reaches the conflict point; jmIgnoreFoeProb 0 never ignores a foe.
SUMO_DRIVER = {"carFollowModel": "Krauss", "sigma": "0", "impatience": "0", "jmTimegapMinor": "1",
               "jmIgnoreFoeProb": "0", "jmCrossingGap": "10", "jmDriveAfterYellowTime": "0"}
# SUMO's default speed factor of a passenger car, normc(mean, deviation, min, max): the
# distribution SUMO's own driver for the ego draws its factor from (``ego_speed_factor``).
EGO_SPEED_FACTOR = (1.0, 0.1, 0.2, 2.0)


def hv_routes(net) -> dict[str, tuple[str, ...]]:
    """Every route an HV drives, by id: ``r_<edge>_<exit>`` from any edge of an entry's arm
    through the junction to the end of the exit's arm; ``x_<edge>`` from an edge of an exit's
    arm to its end (an HV placed there at the start just leaves)."""
    routes = {f"r_{edge}_{exit}": net.route(edge, exit) for entry, exit in net.routes for edge in net.chain(entry)}
    routes.update({f"x_{edge}": net.rest(edge) for edge in net.edge_lengths if net.arm_of(edge) not in net.entries})
    return routes


def ego_speed_factor(seed: int, least: float = 0.0) -> float:
    """The speed factor of SUMO's own driver for the ego in an episode: ``EGO_SPEED_FACTOR``'s
    normal distribution, redrawn outside its bounds (as SUMO's ``normc``) and below ``least``
    (as SUMO redraws a factor too low for a given departure speed on its lane), from a stream
    of the episode's seed apart from the demand's. Where 100 draws find none (a departure
    speed above twice a slow street's limit), ``least`` itself."""
    mean, deviation, low, high = EGO_SPEED_FACTOR
    rng = np.random.default_rng([seed, 1])
    low = max(low, least)
    for _ in range(100):
        factor = float(rng.normal(mean, deviation))
        if low <= factor <= high:
            return factor
    return low
