"""The calls of the SUMO backend's every step, bound once, and the module they come from
(libsumo, or TraCI for a second simulation in a process)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import NamedTuple


def close_quietly(connection) -> None:
    with contextlib.suppress(Exception):  # closed already, or its sumo gone
        connection.close()


class StepCalls(NamedTuple):
    """The calls each simulation step makes, bound once: on libsumo its functions themselves,
    without the Python wrappers around them (a frame or two a call, ten calls a step); on
    TraCI the connection's methods."""

    step: Callable  # (time) runs one simulation step
    departed: Callable  # () ids that entered in it
    arrived: Callable  # () ids that left
    expected: Callable  # () vehicles in the net plus those waiting to enter
    colliding: Callable  # () ids in a collision
    set_speed: Callable  # (vehicle id, speed)
    speed: Callable  # (vehicle id) its speed [m/s]
    road: Callable  # (vehicle id) the edge it is on
    lane_position: Callable  # (vehicle id) how far along its lane [m]

    @classmethod
    def of(cls, sumo, traci: bool) -> StepCalls:
        if traci:
            simulation, vehicle = sumo.simulation, sumo.vehicle
            return cls(sumo.simulationStep, simulation.getDepartedIDList, simulation.getArrivedIDList,
                       simulation.getMinExpectedNumber, simulation.getCollidingVehiclesIDList, vehicle.setSpeed,
                       vehicle.getSpeed, vehicle.getRoadID, vehicle.getLanePosition)
        from libsumo import _libsumo as raw  # the compiled module libsumo's classes wrap

        return cls(raw.simulation_step, raw.simulation_getDepartedIDList, raw.simulation_getArrivedIDList,
                   raw.simulation_getMinExpectedNumber, raw.simulation_getCollidingVehiclesIDList, raw.vehicle_setSpeed,
                   raw.vehicle_getSpeed, raw.vehicle_getRoadID, raw.vehicle_getLanePosition)


def sumo_module(traci: bool):
    if traci:
        import traci

        return traci
    import libsumo

    return libsumo
