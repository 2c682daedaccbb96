"""QGroundControl ``.plan`` files (the "Plan File Format" of QGroundControl's developer guide).

One file per UAV: take-off (MAV_CMD_NAV_TAKEOFF, 22) at its start cell, one waypoint
(MAV_CMD_NAV_WAYPOINT, 16) per cell centre, return to launch (MAV_CMD_NAV_RETURN_TO_LAUNCH, 20);
every item in frame 3 (MAV_FRAME_GLOBAL_RELATIVE_ALT), altitudes relative to home. ``params``
are ``[hold, acceptance radius, pass radius, yaw, lat, lon, alt]``; yaw is null (NaN: keep the
current heading), as QGroundControl itself writes it.
"""

from __future__ import annotations

import json

from uavswarm.export.mission import Mission

TAKEOFF, WAYPOINT, RETURN_TO_LAUNCH = 22, 16, 20
FRAME_GLOBAL_RELATIVE_ALT = 3
FIRMWARE_ARDUPILOT, FIRMWARE_PX4 = 3, 12
VEHICLE_QUADROTOR = 2


def _item(jump_id: int, command: int, lat: float, lon: float, alt: float) -> dict:
    return {
        "AMSLAltAboveTerrain": None,
        "Altitude": alt,
        "AltitudeMode": 1,
        "autoContinue": True,
        "command": command,
        "doJumpId": jump_id,
        "frame": FRAME_GLOBAL_RELATIVE_ALT,
        "params": [0, 0, 0, None, round(lat, 8), round(lon, 8), alt],
        "type": "SimpleItem",
    }


def plan_document(mission: Mission, firmware: int = FIRMWARE_PX4) -> dict:
    """The ``.plan`` JSON of ``mission``."""
    lon, lat = mission.home
    alt = mission.altitude
    items = [_item(1, TAKEOFF, lat, lon, alt)]
    items += [_item(k + 2, WAYPOINT, wlat, wlon, alt) for k, (wlon, wlat) in enumerate(mission.waypoints)]
    items.append(_item(len(items) + 1, RETURN_TO_LAUNCH, 0, 0, 0))
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": firmware,
            "vehicleType": VEHICLE_QUADROTOR,
            "cruiseSpeed": mission.speed,
            "hoverSpeed": mission.speed,
            "plannedHomePosition": [round(lat, 8), round(lon, 8), 0],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def plan_text(mission: Mission) -> str:
    return json.dumps(plan_document(mission), indent=4, allow_nan=False) + "\n"
