"""MAVLink ``QGC WPL 110`` waypoint files (what ``pymavlink.mavwp.MAVWPLoader`` loads, Mission
Planner and MAVProxy read).

Tab-separated lines ``index current frame command p1 p2 p3 p4 lat lon alt autocontinue``: index
0 is home (frame 0, absolute, current 1), then take-off (22), a speed change
(MAV_CMD_DO_CHANGE_SPEED, 178: ground speed in m/s), one waypoint (16) per cell centre and
return to launch (20), all in frame 3 (relative altitude). So a mission of ``n`` waypoints has
``n + 4`` lines after the header.
"""

from __future__ import annotations

from uavswarm.export.mission import Mission

HEADER = "QGC WPL 110"
HOME, TAKEOFF, CHANGE_SPEED, WAYPOINT, RETURN_TO_LAUNCH = 16, 22, 178, 16, 20


def wpl_text(mission: Mission) -> str:
    """The waypoint file of ``mission``."""
    lon, lat = mission.home
    alt = mission.altitude
    rows = [(0, 1, 0, HOME, 0, 0, 0, 0, lat, lon, 0)]
    rows.append((len(rows), 0, 3, TAKEOFF, 0, 0, 0, 0, lat, lon, alt))
    rows.append((len(rows), 0, 3, CHANGE_SPEED, 1, mission.speed, -1, 0, 0, 0, 0))
    for wlon, wlat in mission.waypoints:
        rows.append((len(rows), 0, 3, WAYPOINT, 0, 0, 0, 0, wlat, wlon, alt))
    rows.append((len(rows), 0, 3, RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0))
    lines = [HEADER]
    for index, current, frame, command, *params, x, y, z in rows:
        fields = [str(index), str(current), str(frame), str(command)]
        fields += [f"{p:.6f}" for p in params] + [f"{x:.8f}", f"{y:.8f}", f"{z:.6f}", "1"]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"
