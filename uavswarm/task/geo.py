"""A map from a field on the Earth: a GeoJSON or KML polygon turned into a grid (``map=geo``).

Input: the area as polygons in WGS84 ``[lon, lat]`` (GeoJSON: a Polygon or MultiPolygon geometry,
Feature or FeatureCollection; KML: the ``<Polygon>`` of its Placemarks). A feature whose
``role`` property (KML: ``<ExtendedData><Data name="role">``) is ``no-fly`` (or ``obstacle``) is a
no-fly polygon, as is every polygon of the optional second file ``no_fly``; a Point feature of
role ``launch`` gives the launch point when ``launch`` is not set.

The area is projected to its UTM zone (pyproj), the grid laid there (a
:class:`~uavswarm.task.georef.GeoReference`) and rasterised by one rule: **a cell is free when at
least ``min_fraction`` (default 0.5) of its area lies inside the area and outside every no-fly
polygon**; other cells are obstacles. Border rows and columns with no free cell are trimmed. The
launch point (within 1 m of the area) gives the start cell: its own cell when free, else the
nearest free cell within one cell size of it, else an error.

shapely and pyproj are imported only here, inside the functions (``pip install 'uavswarm[geo]'``).
The module is longer than most because it is one pipeline whose steps share shapely's geometry
and the validation of user files: reading GeoJSON and KML, projecting, laying the grid and
rasterising, and placing the launch point.
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from uavswarm.errors import MapError
from uavswarm.task.georef import GeoReference
from uavswarm.task.maps import MAX_MAP_CELLS, Map, make_map

GEO_SUFFIXES = (".geojson", ".json", ".kml")
NO_FLY_ROLES = ("no-fly", "no_fly", "nofly", "obstacle")
MAX_GEO_FILE_BYTES = 64 * 1024 * 1024
LAUNCH_TOLERANCE_M = 1.0  # a launch point this close to the area counts as on it
OPTION_KEYS = ("cell_size", "footprint", "overlap", "heading", "launch", "no_fly", "min_fraction")
MAX_OUTLINE_POINTS = 2000


def _libraries():
    try:
        import pyproj
        import shapely
    except ImportError:
        raise MapError("map=geo needs shapely and pyproj: pip install 'uavswarm[geo]'") from None
    return shapely, pyproj


# ---------------------------------------------------------------------------- reading
def _read_text(path: Path, what: str) -> str:
    if path.suffix.lower() not in GEO_SUFFIXES:
        raise MapError(f"{path}: unknown {what} format {path.suffix or '(no suffix)'!r}; use .geojson, .json or .kml")
    if not path.is_file():
        raise MapError(f"{what} file not found: {path}")
    try:
        if path.stat().st_size > MAX_GEO_FILE_BYTES:
            raise MapError(f"{path}: over {MAX_GEO_FILE_BYTES // 2**20} MiB; simplify the {what}")
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise MapError(f"cannot read {what} file {path}: {error}") from None


def read_geo_file(path: str | Path, what: str = "area") -> tuple[list, list, list]:
    """``(areas, no_fly, launches)``: rings-lists of the area and no-fly polygons, launch points."""
    path = Path(path)
    text = _read_text(path, what)
    if path.suffix.lower() == ".kml":
        return _parse_kml(text, str(path))
    return _parse_geojson(text, str(path))


def _parse_geojson(text: str, source: str) -> tuple[list, list, list]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise MapError(f"{source}: not valid GeoJSON ({error})") from None
    areas, no_fly, launches = [], [], []

    def geometry(geom, role: str, where: str) -> None:
        if not isinstance(geom, dict) or "type" not in geom:
            raise MapError(f"{source}: {where} is not a GeoJSON geometry")
        kind = geom["type"]
        if kind == "GeometryCollection":
            for i, part in enumerate(geom.get("geometries") or []):
                geometry(part, role, f"{where}.geometries[{i}]")
            return
        coords = geom.get("coordinates")
        if kind == "Point":
            if role != "launch":
                raise MapError(f'{source}: {where}: a Point is only read with the property "role": "launch"')
            launches.append(_position(coords, source, where))
            return
        if kind == "Polygon":
            polygons = [coords]
        elif kind == "MultiPolygon":
            polygons = coords if isinstance(coords, list) else [None]
        else:
            raise MapError(f"{source}: {where}: unsupported geometry {kind!r}; use Polygon or MultiPolygon")
        for polygon in polygons:
            rings = _rings(polygon, source, where)
            (no_fly if role in NO_FLY_ROLES else areas).append(rings)

    def feature(item, where: str) -> None:
        if not isinstance(item, dict):
            raise MapError(f"{source}: {where} is not a GeoJSON object")
        if item.get("type") == "FeatureCollection":
            for i, f in enumerate(item.get("features") or []):
                feature(f, f"features[{i}]")
        elif item.get("type") == "Feature":
            props = item.get("properties") or {}
            role = str(props.get("role", "area")).strip().lower() if isinstance(props, dict) else "area"
            if item.get("geometry") is not None:
                geometry(item["geometry"], role, where)
        else:
            geometry(item, "area", where)

    feature(data, "the file")
    return areas, no_fly, launches


def _position(value, source: str, where: str) -> tuple[float, float]:
    if not (isinstance(value, (list, tuple)) and len(value) >= 2):
        raise MapError(f"{source}: {where}: a position must be [lon, lat], got {value!r}")
    try:
        lon, lat = float(value[0]), float(value[1])
    except (TypeError, ValueError):
        raise MapError(f"{source}: {where}: a position must be [lon, lat] numbers, got {value!r}") from None
    if not (math.isfinite(lon) and math.isfinite(lat) and abs(lon) <= 180 and abs(lat) <= 90):
        raise MapError(
            f"{source}: {where}: [{lon}, {lat}] is out of range (|lon| <= 180, |lat| <= 90; [lon, lat] order)"
        )
    return lon, lat


def _rings(polygon, source: str, where: str) -> list[list[tuple[float, float]]]:
    if not isinstance(polygon, list) or not polygon:
        raise MapError(f"{source}: {where}: a polygon must be a list of rings")
    rings = []
    for ring in polygon:
        if not isinstance(ring, list):
            raise MapError(f"{source}: {where}: a ring must be a list of positions")
        points = [_position(p, source, where) for p in ring]
        if len(points) < 4:
            raise MapError(f"{source}: {where}: a ring needs at least 4 positions (3 corners and the first again)")
        if points[0] != points[-1]:
            raise MapError(f"{source}: {where}: a ring is not closed (its last position must repeat the first)")
        rings.append(points)
    return rings


def _parse_kml(text: str, source: str) -> tuple[list, list, list]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as error:
        raise MapError(f"{source}: not valid KML ({error})") from None

    def local(tag) -> str:
        return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""

    def children(node, name: str):
        return [el for el in node.iter() if local(el.tag) == name]

    def coordinates(node, where: str) -> list[tuple[float, float]]:
        found = children(node, "coordinates")
        if not found:
            raise MapError(f"{source}: {where} has no <coordinates>")
        points = []
        for tok in (found[0].text or "").split():
            points.append(_position(tok.split(","), source, where))
        return points

    areas, no_fly, launches = [], [], []
    for n, placemark in enumerate(children(root, "Placemark"), start=1):
        role = "area"
        for data in children(placemark, "Data"):
            if data.get("name") == "role":
                values = children(data, "value")
                role = (values[0].text or "").strip().lower() if values else role
        where = f"Placemark {n}"
        for polygon in children(placemark, "Polygon"):
            rings = []
            for boundary in ("outerBoundaryIs", "innerBoundaryIs"):
                for part in children(polygon, boundary):
                    rings.append(coordinates(part, where))
            if not rings:
                raise MapError(f"{source}: {where}: a <Polygon> without <outerBoundaryIs>")
            rings = _rings([[list(p) for p in r] for r in rings], source, where)
            (no_fly if role in NO_FLY_ROLES else areas).append(rings)
        for point in children(placemark, "Point"):
            if role == "launch":
                launches.extend(coordinates(point, where)[:1])
    return areas, no_fly, launches


def _polygons(rings_list: list, source: str, what: str):
    """A valid shapely (Multi)Polygon in lon/lat from a list of rings-lists."""
    shapely, _ = _libraries()
    from shapely.geometry import Polygon
    from shapely.validation import explain_validity

    parts = []
    for rings in rings_list:
        polygon = Polygon(rings[0], rings[1:])
        if not polygon.is_valid:
            raise MapError(f"{source}: an invalid {what} polygon: {explain_validity(polygon)}")
        parts.append(polygon)
    return shapely.union_all(parts)


# ---------------------------------------------------------------------------- options
def _number(value, key: str, *, positive: bool = False, low: float | None = None, high: float | None = None):
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise MapError(f"map.{key} must be a number, got {value!r}")
    try:
        number = float(value)
    except ValueError:
        raise MapError(f"map.{key} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise MapError(f"map.{key} must be a finite number, got {value!r}")
    if positive and number <= 0:
        raise MapError(f"map.{key} must be a positive number of metres, got {value!r}")
    if low is not None and high is not None and not (low <= number < high):
        raise MapError(f"map.{key} must be in [{low:g}, {high:g}), got {value!r}")
    return number


def cell_size_of(cell_size=None, footprint=None, overlap=None) -> float:
    """``cell_size``, or ``footprint x (1 - overlap)`` as QGroundControl's survey spaces its lines."""
    if cell_size is not None and footprint is not None:
        raise MapError("give map.cell_size or map.footprint (with map.overlap), not both")
    if footprint is None:
        if overlap is not None:
            raise MapError("map.overlap goes with map.footprint (cell = footprint x (1 - overlap))")
        if cell_size is None:
            raise MapError("map=geo needs map.cell_size=METRES or map.footprint=METRES (and map.overlap)")
        return _number(cell_size, "cell_size", positive=True)
    width = _number(footprint, "footprint", positive=True)
    side = 0.0 if overlap is None else _number(overlap, "overlap", low=0.0, high=1.0)
    return width * (1.0 - side)


def utm_crs(lon: float, lat: float) -> str:
    """The UTM zone holding ``(lon, lat)`` as ``"EPSG:<code>"``."""
    _libraries()
    from pyproj.aoi import AreaOfInterest
    from pyproj.database import query_utm_crs_info

    found = query_utm_crs_info(datum_name="WGS 84", area_of_interest=AreaOfInterest(lon, lat, lon, lat))
    if not found:
        raise MapError(f"no UTM zone covers ({lon:.5f}, {lat:.5f}) (UTM ends at 84°N and 80°S)")
    return f"{found[0].auth_name}:{found[0].code}"


def _auto_heading(area_xy) -> float:
    """Bearing in [0, 180) of the long side of the area's minimum rotated rectangle."""
    coords = list(area_xy.minimum_rotated_rectangle.exterior.coords)
    edges = [(coords[i + 1][0] - coords[i][0], coords[i + 1][1] - coords[i][1]) for i in (0, 1)]
    dx, dy = max(edges, key=lambda e: math.hypot(*e))
    return round(math.degrees(math.atan2(dx, dy)) % 180.0, 9) % 180.0


# ---------------------------------------------------------------------------- the map
def geo_map(
    path: str | Path,
    n_uavs: int = 1,
    *,
    name: str | None = None,
    cell_size=None,
    footprint=None,
    overlap=None,
    heading="auto",
    launch=None,
    no_fly: str | Path | None = None,
    min_fraction=0.5,
    starts=None,
) -> Map:
    """The :class:`Map` of the field in ``path`` (see the module docstring for the rule)."""
    shapely, _pyproj = _libraries()
    from pyproj import Transformer
    from shapely import affinity
    from shapely.geometry import Point

    if path in (None, "", "???"):
        raise MapError("map=geo needs the field: map.path=FILE (.geojson or .kml)")
    path = Path(path)
    name = name or path.stem
    size = cell_size_of(cell_size, footprint, overlap)
    fraction = _number(min_fraction, "min_fraction")
    if not 0 < fraction <= 1:
        raise MapError(f"map.min_fraction must be in (0, 1], got {min_fraction!r}")
    if starts is not None:
        raise MapError("map=geo starts every UAV at map.launch; leave map.starts unset")

    areas, blocked, launches = read_geo_file(path, "area")
    if no_fly not in (None, ""):
        more_areas, more_blocked, _ = read_geo_file(no_fly, "no-fly")
        blocked += more_areas + more_blocked
    if not areas:
        raise MapError(f'{path}: no area polygon (a Polygon or MultiPolygon without "role": "no-fly")')
    area_ll = _polygons(areas, str(path), "area")
    blocked_ll = _polygons(blocked, str(no_fly or path), "no-fly") if blocked else None

    points = _launch_points(launch, launches, n_uavs, name)
    centre = area_ll.centroid
    crs = utm_crs(centre.x, centre.y)
    forward = Transformer.from_crs("EPSG:4326", crs, always_xy=True)

    def project(geom):
        return shapely.transform(geom, lambda xy: _stack(forward.transform(xy[:, 0], xy[:, 1])))

    area_xy = project(area_ll)
    free_xy = area_xy.difference(project(blocked_ll)) if blocked_ll is not None else area_xy
    if free_xy.area < fraction * size * size:
        raise MapError(f"{name}: the area ({free_xy.area:.0f} m² free of no-fly) is too small for one {size:g} m cell")
    auto = heading is None or heading == "auto"
    bearing = _auto_heading(area_xy) if auto else _number(heading, "heading") % 360.0

    base = GeoReference(crs, (0.0, 0.0), size, bearing, 1, 1)
    (cx, cy), (rx, ry) = base._axes
    # local (u, v) = (metres along the columns, along the rows) of a projected (x, y)
    local = affinity.affine_transform(free_xy, [cx, cy, rx, ry, 0.0, 0.0])
    umin, vmin, umax, vmax = local.bounds
    cols = max(1, math.ceil((umax - umin) / size - 1e-6))
    rows = max(1, math.ceil((vmax - vmin) / size - 1e-6))
    if rows * cols > MAX_MAP_CELLS:
        raise MapError(
            f"{name}: {size:g} m cells would make a {rows}x{cols} grid ({rows * cols} cells); maps have at most "
            f"{MAX_MAP_CELLS} (1024 x 1024): use larger cells"
        )
    grid = _rasterise(shapely, local, umin, vmin, rows, cols, size, fraction)
    free_rows = [r for r in range(rows) if "." in grid[r]]
    if not free_rows:
        raise MapError(f"{name}: the area is too small for one {size:g} m cell (no cell is {fraction:g} inside it)")
    free_cols = [c for c in range(cols) if any(row[c] == "." for row in grid)]
    r0, r1, c0, c1 = free_rows[0], free_rows[-1] + 1, free_cols[0], free_cols[-1] + 1
    grid = [row[c0:c1] for row in grid[r0:r1]]
    origin = base.local_to_xy(umin + c0 * size, vmin + r0 * size)
    outline = _outline(shapely, free_xy, crs, size)
    geo = GeoReference(crs, origin, size, bearing, len(grid), len(grid[0]), outline=outline)

    cells = [
        _launch_cell(geo, grid, area_xy, Point(*forward.transform(lon, lat)), (lon, lat), name) for lon, lat in points
    ]
    return make_map(name, grid, n_uavs, cells, geo=geo)


def _stack(pair):
    import numpy as np

    return np.column_stack(pair)


def _rasterise(
    shapely, local, umin: float, vmin: float, rows: int, cols: int, size: float, fraction: float
) -> list[str]:
    import numpy as np

    shapely.prepare(local)
    grid = []
    us = umin + np.arange(cols) * size
    for r in range(rows):
        v = vmin + r * size
        boxes = shapely.box(us, v, us + size, v + size)
        covered = np.zeros(cols)
        inside = shapely.contains(local, boxes)
        touching = shapely.intersects(local, boxes) & ~inside
        covered[inside] = 1.0
        if touching.any():
            covered[touching] = shapely.area(shapely.intersection(boxes[touching], local)) / (size * size)
        grid.append("".join("." if f >= fraction - 1e-6 else "#" for f in covered))
    return grid


def _outline(shapely, free_xy, crs: str, size: float):
    """The flyable area's rings in lon/lat (7 decimals), simplified to stay small."""
    from pyproj import Transformer

    back = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    tolerance = size / 20
    while True:
        simple = free_xy.simplify(tolerance, preserve_topology=True)
        if shapely.get_num_coordinates(simple) <= MAX_OUTLINE_POINTS or tolerance > size:
            break
        tolerance *= 2
    polygons = list(getattr(simple, "geoms", [simple]))
    rings = []
    for polygon in polygons:
        for ring in (polygon.exterior, *polygon.interiors):
            xs, ys = ring.xy
            lons, lats = back.transform(list(xs), list(ys))
            rings.append(tuple((round(lo, 7), round(la, 7)) for lo, la in zip(lons, lats)))
    return tuple(rings)


def _launch_points(launch, from_file: list, n_uavs: int, name: str) -> list[tuple[float, float]]:
    if launch is None:
        if not from_file:
            raise MapError(
                f'{name}: no launch point: set map.launch=[lon,lat] (or a Point feature with "role": "launch")'
            )
        return list(from_file[:1])
    if isinstance(launch, (str, bytes)) or not isinstance(launch, Sequence):
        raise MapError(f"map.launch must be [lon, lat] or a list of them (one per UAV), got {launch!r}")
    items = list(launch)
    if len(items) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
        items = [items]
    if not items or len(items) not in (1, n_uavs):
        raise MapError(f"map.launch: {len(items)} point(s) given for {n_uavs} UAV(s); give one or one per UAV")
    return [_position(p, "map.launch", "the launch point") for p in items]


def _launch_cell(geo: GeoReference, grid: list[str], area_xy, point, lonlat, name: str) -> tuple[int, int]:
    from shapely.geometry import Point, box

    lon, lat = lonlat
    if area_xy.distance(point) > LAUNCH_TOLERANCE_M:
        raise MapError(f"{name}: the launch point ({lon:.6f}, {lat:.6f}) is outside the area")
    cell = geo.cell_of(lon, lat)
    if cell is not None and grid[cell[0]][cell[1]] == ".":
        return cell
    u, v = geo.xy_to_local(point.x, point.y)
    here = Point(u, v)
    size = geo.cell_size
    best = None
    r_lo, c_lo = math.floor(v / size) - 1, math.floor(u / size) - 1
    for r in range(max(0, r_lo), min(geo.height, r_lo + 3)):
        for c in range(max(0, c_lo), min(geo.width, c_lo + 3)):
            if grid[r][c] != ".":
                continue
            square = box(c * size, r * size, (c + 1) * size, (r + 1) * size)
            gap = square.distance(here)
            centre = math.hypot((c + 0.5) * size - u, (r + 0.5) * size - v)
            if gap <= size and (best is None or (gap, centre) < best[0]):
                best = ((gap, centre), (r, c))
    if best is None:
        raise MapError(
            f"{name}: the launch point ({lon:.6f}, {lat:.6f}) has no free cell within one cell ({size:g} m); "
            "move it into the open field"
        )
    return best[1]


def geo_map_from_options(name, path, n_uavs: int, starts, options: dict) -> Map:
    """``map=geo``: :func:`geo_map` from the map group's keys (an unknown key is one error)."""
    unknown = sorted(set(options) - set(OPTION_KEYS))
    if unknown:
        raise MapError(f"unknown key(s) in map: {', '.join(unknown)} (map=geo takes {', '.join(OPTION_KEYS)})")
    return geo_map(path, n_uavs, name=name, starts=starts, **options)


def main(argv: list[str] | None = None) -> None:
    """``python -m uavswarm.task.geo FILE --cell-size 20``: print the grid a field makes."""
    import argparse

    from uavswarm.errors import UavswarmError, exit_on_user_error

    parser = argparse.ArgumentParser(prog="python -m uavswarm.task.geo", description=main.__doc__)
    parser.add_argument("path", help="the field: .geojson, .json or .kml")
    parser.add_argument("--cell-size", type=float, default=None, help="metres")
    parser.add_argument("--footprint", type=float, default=None, help="camera footprint across track, metres")
    parser.add_argument("--overlap", type=float, default=None, help="side overlap in [0, 1)")
    parser.add_argument("--heading", default="auto", help="bearing of the columns in degrees, or auto")
    parser.add_argument("--launch", type=float, nargs=2, metavar=("LON", "LAT"), default=None)
    parser.add_argument("--no-fly", default=None, help="a second file whose polygons are no-fly")
    parser.add_argument("--min-fraction", type=float, default=0.5)
    parser.add_argument("--json", action="store_true", help="print the map's JSON form instead")
    args = parser.parse_args(argv)
    try:
        m = geo_map(
            args.path,
            cell_size=args.cell_size,
            footprint=args.footprint,
            overlap=args.overlap,
            heading=args.heading,
            launch=args.launch,
            no_fly=args.no_fly,
            min_fraction=args.min_fraction,
        )
    except UavswarmError as error:
        exit_on_user_error(error)
    if args.json:
        print(json.dumps(m.to_dict()))
        return
    geo = m.geo
    print(f"{m.name}: {m.height}x{m.width} cells of {geo.cell_size:g} m, {m.free_cells} free, {geo.crs}, "
          f"heading {geo.heading:.1f}°, start {m.starts[0]}")  # fmt: skip
    for r, row in enumerate(m.grid):
        print("".join("S" if (r, c) == m.starts[0] else ch for c, ch in enumerate(row)))


if __name__ == "__main__":
    main()
