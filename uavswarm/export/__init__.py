"""From a flight plan to flying it: mission files and animations of any ``plan.json`` or
``results.json`` (``python -m uavswarm.export``).

Modules, one job each: :mod:`~uavswarm.export.flights` (the flight's cells and positions,
straight legs), :mod:`~uavswarm.export.placement` (the grid on the Earth),
:mod:`~uavswarm.export.mission` (per UAV waypoints and altitudes), :mod:`~uavswarm.export.qgc`
(QGroundControl ``.plan``), :mod:`~uavswarm.export.wpl` (MAVLink ``QGC WPL 110``),
:mod:`~uavswarm.export.gis` (GeoJSON, KML), :mod:`~uavswarm.export.animation` (GIF, MP4),
:mod:`~uavswarm.export.output` (all-or-nothing atomic writes), :mod:`~uavswarm.export.exporter`
(the whole export). Torch is never imported.
"""

from uavswarm.export.exporter import DEFAULT_FORMATS, FORMATS, Export, export
from uavswarm.export.flights import Flight, expand_legs, read_flight, turning_points

__all__ = ["DEFAULT_FORMATS", "FORMATS", "Export", "Flight", "expand_legs", "export", "read_flight", "turning_points"]
