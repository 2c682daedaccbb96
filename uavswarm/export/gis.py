"""All UAVs' tracks for GIS tools: GeoJSON (RFC 7946) and KML.

GeoJSON: a FeatureCollection with one LineString Feature per UAV, positions ``[lon, lat]`` in
WGS 84 (RFC 7946 has no other CRS), properties ``uav``, ``waypoints``, ``total_actions``,
``altitude`` and ``colour``. KML: one Placemark per UAV, a LineString with coordinates
``lon,lat,alt`` (altitude relative to the ground).
"""

from __future__ import annotations

import json
from xml.sax.saxutils import escape

from matplotlib.colors import to_hex

from uavswarm.export.mission import Mission
from uavswarm.task.plots import UAV_COLOURS


def colour(uav: int) -> str:
    """The UAV's colour of ``paths.png``, as ``#rrggbb``."""
    return to_hex(UAV_COLOURS[uav % len(UAV_COLOURS)])


def _line(mission: Mission) -> list[list[float]]:
    line = [[round(lon, 8), round(lat, 8)] for lon, lat in mission.waypoints]
    return line if len(line) > 1 else line * 2  # a LineString has two or more positions


def geojson_text(missions: list[Mission], name: str = "uavswarm tracks") -> str:
    features = [
        {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": _line(m)},
            "properties": {
                "uav": m.uav,
                "waypoints": len(m.waypoints),
                "total_actions": m.actions,
                "altitude": m.altitude,
                "colour": colour(m.uav),
            },
        }
        for m in missions
    ]
    return json.dumps({"type": "FeatureCollection", "name": name, "features": features}, indent=1) + "\n"


def kml_text(missions: list[Mission], name: str = "uavswarm tracks") -> str:
    parts = ['<?xml version="1.0" encoding="UTF-8"?>', '<kml xmlns="http://www.opengis.net/kml/2.2">', "<Document>"]
    parts.append(f"<name>{escape(name)}</name>")
    for m in missions:
        rgb = colour(m.uav)[1:]
        abgr = "ff" + rgb[4:6] + rgb[2:4] + rgb[0:2]  # KML colours are aabbggrr
        coordinates = " ".join(f"{lon:.8f},{lat:.8f},{m.altitude:g}" for lon, lat in _line(m))
        parts += [
            "<Placemark>",
            f"<name>UAV {m.uav}</name>",
            f"<description>{len(m.waypoints)} waypoints, {m.actions} actions</description>",
            f"<Style><LineStyle><color>{abgr}</color><width>3</width></LineStyle></Style>",
            "<LineString><altitudeMode>relativeToGround</altitudeMode>",
            f"<coordinates>{coordinates}</coordinates>",
            "</LineString>",
            "</Placemark>",
        ]
    parts += ["</Document>", "</kml>"]
    return "\n".join(parts) + "\n"
