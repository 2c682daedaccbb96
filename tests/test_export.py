"""The export room: flights of plan and results files as mission files (QGroundControl .plan,
MAVLink WPL, GeoJSON, KML) and animations, round-tripped back to the plan's cells."""

import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from uavswarm.errors import UavswarmError
from uavswarm.export import expand_legs, export, read_flight, turning_points
from uavswarm.export.__main__ import main
from uavswarm.export.animation import frames, mp4_available
from uavswarm.export.placement import placement, utm_reference
from uavswarm.planners import make_plan, write_plan
from uavswarm.planners.plan_file import plan_to_dict
from uavswarm.results import make_results
from uavswarm.task.georef import GeoReference
from uavswarm.task.maps import load_map
from uavswarm.task.plots import path_cells

pytest.importorskip("pyproj")  # the geo extra: pip install 'uavswarm[geo]'
iio = pytest.importorskip("imageio.v3")
mavwp = pytest.importorskip("pymavlink.mavwp")  # only the tests read the waypoint files back

ROOT = Path(__file__).resolve().parent.parent
ORIGIN = "43.6,1.4"


@pytest.fixture(scope="module")
def plan():
    return make_plan(load_map("9x9", n_uavs=3), "greedy")


@pytest.fixture
def plan_file(tmp_path, plan):
    write_plan(tmp_path, plan)
    return tmp_path / "plan.json"


def _results(layout, actions) -> dict:
    """A valid results.json: seed 3 never covered the map (best null), seed 5 did."""
    n = len(actions)
    total = sum(map(len, actions))
    cycles = max(map(len, actions))
    partial = [moves[:4] for moves in actions]
    failed = {"episode": 0, "total_actions": 4 * n, "cycles": 4, "covered": False, "coverage": 0.5,
              "invalid_actions": 0, "return": -1.0, "epsilon": 0.5, "loss": 0.1}  # fmt: skip
    done = {**failed, "total_actions": total, "cycles": cycles, "covered": True, "coverage": 1.0}
    rollout = {"total_actions": 4 * n, "covered": False, "coverage": 0.5, "actions": partial}
    runs = [
        {"seed": 3, "episodes": [failed], "best": None, "eval": rollout},
        {"seed": 5, "episodes": [done], "best": {"episode": 0, "total_actions": total, "actions": actions},
         "eval": rollout},
    ]  # fmt: skip
    config = {"map": layout.name, "uavs": n, "mode": "local", "model": {"name": "proposed"}}
    return make_results(config, layout.to_dict(), runs)


@pytest.fixture
def results_file(tmp_path, plan):
    path = tmp_path / "run" / "results.json"
    path.parent.mkdir()
    path.write_text(json.dumps(_results(plan.map, plan.actions)))
    return path


def _cells(plan):
    return [path_cells(plan.map, s, a) for s, a in zip(plan.map.starts, plan.actions)]


def _dedupe(cells):
    return [c for k, c in enumerate(cells) if k == 0 or c != cells[k - 1]]


def _direction(a, b):
    return (b[0] > a[0]) - (b[0] < a[0]), (b[1] > a[1]) - (b[1] < a[1])


def _geo(plan):
    return utm_reference(plan.map, 43.6, 1.4)


# ---------------------------------------------------------------------------- flights
def test_flight_cells_and_positions(plan_file, plan):
    _, flight = read_flight(plan_file)
    assert flight.cells == _cells(plan)
    positions = flight.positions()
    assert len(positions) == plan.cycles + 1
    assert positions[0] == [tuple(s) for s in plan.map.starts]
    for i, path in enumerate(_cells(plan)):
        assert [p[i] for p in positions] == path + [path[-1]] * (plan.cycles + 1 - len(path))


def test_shared_cells_are_found(plan_file, plan):
    _, flight = read_flight(plan_file)
    shared = flight.shared()
    assert shared[0] == (0, (0, 0), (0, 1, 2))  # every UAV starts on (0, 0)
    for k, cell, uavs in shared:
        assert [i for i, c in enumerate(flight.positions()[k]) if c == cell] == list(uavs)


def test_results_flights_choose_seed_and_kind(results_file, plan):
    _, best = read_flight(results_file)  # seed 3 has no best: the first seed with one is 5
    assert best.actions == plan.actions and "seed 5 best" in best.label
    _, greedy = read_flight(results_file.parent, "eval")  # a run directory works too
    assert "seed 3 eval (covers 50% of the map)" in greedy.label and greedy.cycles == 4
    with pytest.raises(UavswarmError, match="seed 3 has no best"):
        read_flight(results_file, "best", 3)
    with pytest.raises(UavswarmError, match=r"no seed 7 \(its seeds: 3, 5\)"):
        read_flight(results_file, seed=7)


def test_no_seed_with_the_flight(tmp_path, plan):
    data = _results(plan.map, plan.actions)
    data = make_results(data["config"], data["map"], data["runs"][:1])  # seed 3 only: best null
    (tmp_path / "results.json").write_text(json.dumps(data))
    with pytest.raises(UavswarmError, match="no seed has a best flight"):
        read_flight(tmp_path / "results.json")
    assert read_flight(tmp_path / "results.json", "eval")[1].cycles == 4


def test_heading_turns_the_grid(plan):
    geo = utm_reference(plan.map, 43.6, 1.4, cell_size=5, heading=0)  # columns go north
    (lon0, lat0), (lon1, lat1) = geo.cell_centre(0, 0), geo.cell_centre(0, 1)
    assert lat1 > lat0 and abs(lon1 - lon0) < 1e-5
    assert geo.cell_of(lon1, lat1) == (0, 1)


def test_invalid_moves_and_hovers_stay_in_place(tmp_path):
    layout = load_map("5x5", n_uavs=1)
    data = plan_to_dict(make_plan(layout, "greedy"))
    # a hover and a move off the map north, then the plan (figures updated to what they fly)
    data["actions"][0] = [4, 0, *data["actions"][0]]
    data["total_actions"] += 2
    data["cycles"] += 2
    data["invalid_actions"] += 1
    data["sum_path_lengths"] += 2
    (tmp_path / "plan.json").write_text(json.dumps(data))
    _, flight = read_flight(tmp_path / "plan.json")
    assert flight.cells[0][:3] == [(0, 0), (0, 0), (0, 0)]


# ---------------------------------------------------------------------------- straight legs
def test_merge_keeps_turning_points_and_covers_the_same_cells(plan):
    for path in _cells(plan):
        points = turning_points(path)
        assert expand_legs(points) == _dedupe(path)
        assert len(points) < len(_dedupe(path))
        for a, b, c in zip(points, points[1:], points[2:]):  # every kept middle point turns
            assert _direction(a, b) != _direction(b, c)
    assert turning_points([(2, 2), (2, 2)]) == [(2, 2)]
    with pytest.raises(UavswarmError, match="not along a row"):
        expand_legs([(0, 0), (1, 1)])


# ---------------------------------------------------------------------------- placement
def test_placement_from_origin_in_utm_zone(plan):
    geo = placement(plan.map, plan.map.to_dict(), ORIGIN)
    assert geo.crs == "EPSG:32631"  # UTM 31N holds Toulouse
    lon, lat = geo.cell_centre(0, 0)
    assert lat == pytest.approx(43.6, abs=1e-4) and lon == pytest.approx(1.4, abs=1e-4)
    lon1, lat1 = geo.cell_centre(0, 1)  # heading 90: columns go east, 10 m apart
    assert lon1 > lon and math.hypot((lon1 - lon) * 111320 * math.cos(math.radians(lat)), (lat1 - lat) * 110540) == (
        pytest.approx(10, rel=0.01)
    )
    assert utm_reference(plan.map, -33.9, 151.2).crs == "EPSG:32756"  # Sydney: UTM 56S


def test_no_geo_and_no_origin_is_one_clear_error(plan):
    with pytest.raises(UavswarmError, match="no geo-reference: place it with --origin"):
        placement(plan.map, plan.map.to_dict(), None)


# ---------------------------------------------------------------------------- mission files
def _plan_waypoints(path):
    items = json.loads(path.read_text())["mission"]["items"]
    return [(it["params"][5], it["params"][4]) for it in items if it["command"] == 16]


def _check_qgc(document, n_waypoints, altitude, speed):
    assert document["fileType"] == "Plan" and document["version"] == 1
    assert document["groundStation"] == "QGroundControl"
    mission = document["mission"]
    assert mission["version"] == 2
    assert {"firmwareType", "vehicleType", "cruiseSpeed", "hoverSpeed", "plannedHomePosition", "items"} <= set(mission)
    assert mission["cruiseSpeed"] == speed and mission["hoverSpeed"] == speed
    lat, lon, _ = mission["plannedHomePosition"]
    items = mission["items"]
    assert [it["command"] for it in items] == [22] + [16] * n_waypoints + [20]
    assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
    assert items[0]["params"][4:6] == [lat, lon]
    for it in items:
        assert it["type"] == "SimpleItem" and it["autoContinue"] is True and it["frame"] == 3
        assert it["AMSLAltAboveTerrain"] is None and it["AltitudeMode"] == 1
        assert len(it["params"]) == 7
        if it["command"] != 20:
            assert it["Altitude"] == altitude == it["params"][6]
    assert document["geoFence"] == {"version": 2, "circles": [], "polygons": []}
    assert document["rallyPoints"] == {"version": 2, "points": []}


def test_export_round_trips_to_the_plans_cells(plan_file, plan, tmp_path):
    result = export(plan_file, origin=ORIGIN, altitude=40, speed=3, separation=5)
    out = tmp_path / "mission"
    names = {p.name for p in result.files}
    assert names == {"uav0.plan", "uav1.plan", "uav2.plan", "uav0.waypoints", "uav1.waypoints", "uav2.waypoints",
                     "tracks.geojson", "tracks.kml", "flight.gif"}  # fmt: skip
    assert all(p.parent == out for p in result.files)
    geo, cells = _geo(plan), _cells(plan)
    features = json.loads((out / "tracks.geojson").read_text())["features"]
    for i, path in enumerate(cells):
        altitude = 40 + 5 * i
        document = json.loads((out / f"uav{i}.plan").read_text())
        _check_qgc(document, len(path), altitude, 3)
        assert [geo.cell_of(lon, lat) for lon, lat in _plan_waypoints(out / f"uav{i}.plan")] == path
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(out / f"uav{i}.waypoints")) == len(path) + 4
        items = [loader.wp(k) for k in range(loader.count())]
        assert [w.command for w in items] == [16, 22, 178] + [16] * len(path) + [20]
        assert items[2].param2 == 3  # the speed
        waypoints = items[3:-1]
        assert [geo.cell_of(w.y, w.x) for w in waypoints] == path
        assert all(w.frame == 3 and w.z == altitude for w in waypoints)
        assert [geo.cell_of(lon, lat) for lon, lat in features[i]["geometry"]["coordinates"]] == path
        properties = features[i]["properties"]
        assert properties["uav"] == i and properties["waypoints"] == len(path) and properties["altitude"] == altitude
        assert properties["total_actions"] == len(plan.actions[i]) and properties["colour"].startswith("#")


def test_merged_legs_expand_back_to_the_cells(plan_file, plan, tmp_path):
    export(plan_file, formats="plan,wpl", origin=ORIGIN, merge=True)
    geo = _geo(plan)
    for i, path in enumerate(_cells(plan)):
        legs = [geo.cell_of(lon, lat) for lon, lat in _plan_waypoints(tmp_path / "mission" / f"uav{i}.plan")]
        assert legs == turning_points(path) and len(legs) < len(path)
        assert expand_legs(legs) == _dedupe(path)
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(tmp_path / "mission" / f"uav{i}.waypoints")) == len(legs) + 4


def test_a_maps_own_geo_places_it(tmp_path, plan):
    geo = GeoReference("EPSG:32633", (500000.0, 5000000.0), 7.5, 30.0, plan.map.height, plan.map.width)
    data = plan_to_dict(plan)
    data["map"]["geo"] = geo.to_dict()
    data["map"]["outline"] = [[list(geo.cell_centre(0, 0)), list(geo.cell_centre(8, 8))]]
    (tmp_path / "plan.json").write_text(json.dumps(data))
    export(tmp_path / "plan.json", formats="plan,geojson", out=tmp_path / "out")
    for i, path in enumerate(_cells(plan)):
        assert [geo.cell_of(lon, lat) for lon, lat in _plan_waypoints(tmp_path / "out" / f"uav{i}.plan")] == path


def test_geojson_is_rfc7946_and_kml_has_a_placemark_per_uav(results_file, plan):
    export(results_file, formats="geojson,kml", origin="-33.9,151.2")
    out = results_file.parent / "mission"
    data = json.loads((out / "tracks.geojson").read_text())
    assert data["type"] == "FeatureCollection" and "crs" not in data
    assert len(data["features"]) == 3
    for i, feature in enumerate(data["features"]):
        assert feature["type"] == "Feature" and feature["properties"]["uav"] == i
        geometry = feature["geometry"]
        assert geometry["type"] == "LineString" and len(geometry["coordinates"]) >= 2
        for lon, lat in geometry["coordinates"]:
            assert -180 <= lon <= 180 and -90 <= lat <= 90
            assert lon == pytest.approx(151.2, abs=0.01) and lat == pytest.approx(-33.9, abs=0.01)  # [lon, lat]
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    root = ET.parse(out / "tracks.kml").getroot()
    placemarks = root.findall(".//k:Placemark", ns)
    assert len(placemarks) == 3
    geo = utm_reference(plan.map, -33.9, 151.2)
    for i, placemark in enumerate(placemarks):
        points = [tuple(map(float, p.split(","))) for p in placemark.find(".//k:coordinates", ns).text.split()]
        assert [geo.cell_of(lon, lat) for lon, lat, _ in points] == _cells(plan)[i]
        assert all(alt == 30 for _, _, alt in points)


# ---------------------------------------------------------------------------- animation
def test_animation_frames(plan_file, plan):
    _, flight = read_flight(plan_file)
    scale = 16
    images = frames(flight, scale)
    assert len(images) == plan.cycles + 1
    assert images[0].shape == (9 * scale, 9 * scale, 3) and images[0].dtype == np.uint8

    def centre(image, r, c):
        return tuple(image[r * scale + scale // 2, c * scale + scale // 2])

    def corner(image, r, c):  # the visited tint, beside the UAV square
        return tuple(image[r * scale + 2, c * scale + 2])

    starts = {tuple(s) for s in plan.map.starts}
    visited = {cell for path in _cells(plan) for cell in path}
    for r, row in enumerate(plan.map.grid):
        for c, ch in enumerate(row):
            if ch == "#":
                assert max(centre(images[-1], r, c)) < 80  # obstacles dark
            else:
                assert (corner(images[0], r, c) != (255, 255, 255)) == ((r, c) in starts)
                assert corner(images[-1], r, c) != (255, 255, 255)  # every visited cell coloured
    assert visited == {(r, c) for r, row in enumerate(plan.map.grid) for c, ch in enumerate(row) if ch == "."}
    for i, path in enumerate(_cells(plan)):  # each UAV in its own colour where it ends
        assert centre(images[-1], *path[-1]) == tuple(frames.__globals__["uav_rgb"](i))


def test_gif_has_a_frame_per_cycle(plan_file, plan, tmp_path):
    export(plan_file, formats="gif", out=tmp_path / "anim")
    assert len(iio.imread(tmp_path / "anim" / "flight.gif", index=None)) == plan.cycles + 1


@pytest.mark.skipif(not mp4_available(), reason="imageio-ffmpeg is not installed")
def test_mp4(plan_file, tmp_path):
    export(plan_file, formats="mp4", out=tmp_path / "anim")
    assert (tmp_path / "anim" / "flight.mp4").stat().st_size > 0


def test_mp4_without_ffmpeg_is_one_clear_error(plan_file, tmp_path):
    if mp4_available():
        pytest.skip("imageio-ffmpeg is installed")
    with pytest.raises(UavswarmError, match="pip install imageio-ffmpeg"):
        export(plan_file, formats="mp4", out=tmp_path / "anim")
    assert not (tmp_path / "anim").exists()


# ---------------------------------------------------------------------------- the command
def test_the_command_runs_without_torch(plan_file, tmp_path):
    code = (
        "import sys; from uavswarm.export.__main__ import main; "
        f"main([{str(plan_file)!r}, '--origin', {ORIGIN!r}, '--merge']); "
        "assert 'torch' not in sys.modules, 'torch was imported'"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("wrote ") == 9 and "note: UAVs share a cell" in done.stdout
    assert f"wrote {tmp_path / 'mission' / 'flight.gif'}" in done.stdout


def test_module_entry_point(plan_file, tmp_path):
    cmd = [sys.executable, "-m", "uavswarm.export", str(plan_file), "--formats", "kml", "--origin", ORIGIN]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "mission" / "tracks.kml").is_file()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ([], "no geo-reference: place it with --origin"),
        (["--origin", "43.6"], "--origin must be LAT,LON"),
        (["--origin", "north,east"], "--origin must be LAT,LON"),
        (["--origin", "95,1.4"], "out of range"),
        (["--origin", "43.6,181"], "out of range"),
        (["--origin", "89,0"], "no UTM zone"),
        (["--origin", ORIGIN, "--cell-size", "0"], "--cell-size must be a positive"),
        (["--formats", "gif", "--cell-size", "-1"], "--cell-size must be a positive"),
        (["--formats", "gif", "--origin", "1,2,3"], "--origin must be LAT,LON"),
        (["--origin", ORIGIN, "--heading", "nan"], "--heading must be a finite"),
        (["--origin", ORIGIN, "--altitude", "0"], "--altitude must be a positive"),
        (["--origin", ORIGIN, "--altitude", "nan"], "--altitude must be a positive"),
        (["--origin", ORIGIN, "--speed", "-1"], "--speed must be a positive"),
        (["--origin", ORIGIN, "--separation", "-2"], "--separation must be a non-negative"),
        (["--origin", ORIGIN, "--formats", "plan,shp"], "unknown format shp"),
        (["--origin", ORIGIN, "--seed", "1"], "--flight and --seed are for a results.json"),
        (["--origin", ORIGIN, "--flight", "worst"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_and_writes_nothing(plan_file, tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as stop:
        main([str(plan_file), *extra])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err
    assert not (tmp_path / "mission").exists()


@pytest.mark.parametrize(
    ("source", "extra", "message"),
    [
        ("missing.json", [], "cannot read it"),
        ("other.json", [], "neither a plan.json nor a results.json"),
        ("broken.json", [], "not valid JSON"),
        ("run/results.json", ["--seed", "9"], "no seed 9"),
        ("run/results.json", ["--seed", "3"], "seed 3 has no best flight"),
        (".", [], "holds neither"),
    ],
)
def test_bad_sources(results_file, tmp_path, capsys, source, extra, message):
    (tmp_path / "other.json").write_text('{"hello": 1}')
    (tmp_path / "broken.json").write_text('{"runs": [')
    with pytest.raises(SystemExit) as stop:
        main([str(tmp_path / source), "--origin", ORIGIN, *extra])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not list(tmp_path.rglob("mission"))


def test_a_failed_write_leaves_no_partial_file(plan_file, tmp_path, capsys):
    out = tmp_path / "mission"
    (out / "tracks.kml").mkdir(parents=True)  # os.replace onto a directory fails
    with pytest.raises(SystemExit) as stop:
        main([str(plan_file), "--origin", ORIGIN])
    assert stop.value.code == 2
    assert "cannot write" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["tracks.kml"]  # nothing else, no temp file
