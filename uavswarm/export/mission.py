"""Per UAV the waypoints of its mission: cell centres on the Earth at a flying altitude.

Waypoints are the centres of a UAV's cells in cycle order, the start cell first (a hover or an
invalid move repeats a waypoint, so the mission keeps the plan's timing), or with ``merge`` the
turning points of its straight legs only (the cells flown over stay the same). The grid lets
several UAVs share a cell in the same cycle; with ``separation`` > 0 UAV ``i`` flies at
``altitude + i * separation`` throughout, so no two UAVs are ever at the same height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavswarm.errors import UavswarmError
from uavswarm.export.flights import Flight, turning_points
from uavswarm.task.georef import GeoReference
from uavswarm.task.maps import Cell


@dataclass(frozen=True)
class Mission:
    """One UAV's mission.

    Attributes:
        uav: the UAV's index.
        home: ``(lon, lat)`` of its start cell's centre (take-off and return).
        altitude: metres above home.
        speed: cruise speed, m/s.
        cells: the grid cells of its waypoints, in order.
        waypoints: ``(lon, lat)`` of each cell's centre.
        actions: the UAV's actions in the flight.
    """

    uav: int
    home: tuple[float, float]
    altitude: float
    speed: float
    cells: list[Cell]
    waypoints: list[tuple[float, float]]
    actions: int


def check_options(altitude: float, speed: float, separation: float) -> None:
    """Raises UavswarmError for an altitude or speed that is not positive, a negative separation."""
    limits = (("altitude", altitude, True), ("speed", speed, True), ("separation", separation, False))
    for name, value, positive in limits:
        if not math.isfinite(value) or value < 0 or (positive and value == 0):
            need = "a positive" if positive else "a non-negative"
            raise UavswarmError(f"--{name} must be {need} number, got {value:g}")


def missions(
    flight: Flight,
    geo: GeoReference,
    altitude: float = 30.0,
    speed: float = 5.0,
    separation: float = 0.0,
    merge: bool = False,
) -> list[Mission]:
    """One :class:`Mission` per UAV of ``flight`` placed by ``geo``."""
    check_options(altitude, speed, separation)
    result = []
    for i, path in enumerate(flight.cells):
        cells = turning_points(path) if merge else list(path)
        result.append(
            Mission(
                uav=i,
                home=geo.cell_centre(*path[0]),
                altitude=altitude + i * separation,
                speed=speed,
                cells=cells,
                waypoints=[geo.cell_centre(r, c) for r, c in cells],
                actions=len(flight.actions[i]),
            )
        )
    return result
