"""Joining or starting the Ray cluster that sweeps and RLlib runs on."""

from __future__ import annotations

import os

from cgrl_sumo.errors import InputError


def reachable(address: str) -> None:
    """A closed or unknown host:port is one clear line now, not minutes of Ray retries."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        if address == "auto":
            return
        raise InputError(f"--address {address}: expected HOST:PORT of a Ray head node (or auto)")
    try:
        socket.create_connection((host, int(port)), timeout=3.0).close()
    except OSError as error:
        raise InputError(f"--address {address}: no Ray head node answers there ({error.strerror or error})") from None


def connect(address: str | None, workers: int | None) -> int:
    """Starts (or joins) the Ray cluster; returns the number of CPUs it offers."""
    import ray

    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        reachable(address)
    try:
        if address:
            ray.init(address=address, log_to_driver=False, logging_level="ERROR")
        else:
            # "local": always a new cluster of our own, never one that another `ray start` left running
            ray.init(address="local", num_cpus=workers or os.cpu_count(), include_dashboard=False,
                     log_to_driver=False, logging_level="ERROR")
    except Exception as error:  # ray raises ConnectionError, RuntimeError or its own types
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise InputError(f"--address {address}: cannot join the Ray cluster ({first})") from None
    return int(ray.cluster_resources().get("CPU", 1))
