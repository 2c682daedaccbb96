"""Maps from fields (GeoJSON/KML, ``map=geo``) and from pictures (``map=image``)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("shapely")
pytest.importorskip("pyproj")
iio = pytest.importorskip("imageio.v3")

from pyproj import Transformer  # noqa: E402
from shapely.geometry import Point, Polygon  # noqa: E402

from uavswarm.errors import MapError  # noqa: E402
from uavswarm.task.geo import geo_map  # noqa: E402
from uavswarm.task.georef import GeoReference  # noqa: E402
from uavswarm.task.image_map import image_map  # noqa: E402
from uavswarm.task.maps import load_map, map_from_config  # noqa: E402

from conftest import make_config  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FIELD = ROOT / "docs" / "examples" / "field.geojson"
CRS = "EPSG:32631"  # UTM 31N, the zone of 43.6°N 1.4°E
TO_LL = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True)
X0, Y0 = 370000.0, 4830000.0  # north-west corner of the test rectangles


def ll(x, y):
    lon, lat = TO_LL.transform(x, y)
    return [lon, lat]


def rect(x0, y0, w, h, angle=0.0):
    """Ring of a w x h rectangle from (x0, y0) east-ish and south-ish, turned ``angle``° anticlockwise."""
    a = math.radians(angle)
    corners = [(0, 0), (w, 0), (w, -h), (0, -h), (0, 0)]
    return [ll(x0 + u * math.cos(a) - v * math.sin(a), y0 + u * math.sin(a) + v * math.cos(a)) for u, v in corners]


def write_geojson(path, area, no_fly=(), launch=None):
    features = [{"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [area]}}]
    for ring in no_fly:
        geometry = {"type": "Polygon", "coordinates": [ring]}
        features.append({"type": "Feature", "properties": {"role": "no-fly"}, "geometry": geometry})
    if launch is not None:
        point = {"type": "Point", "coordinates": launch}
        features.append({"type": "Feature", "properties": {"role": "launch"}, "geometry": point})
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return path


def write_kml(path, area, no_fly=()):
    def placemark(ring, role):
        coords = " ".join(f"{lon!r},{lat!r},0" for lon, lat in ring)
        data = f'<ExtendedData><Data name="role"><value>{role}</value></Data></ExtendedData>'
        return (
            f"<Placemark>{data}<Polygon><outerBoundaryIs><LinearRing><coordinates>{coords}"
            "</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>"
        )

    body = placemark(area, "area") + "".join(placemark(r, "no-fly") for r in no_fly)
    path.write_text(
        f'<?xml version="1.0"?><kml xmlns="http://www.opengis.net/kml/2.2"><Document>{body}</Document></kml>'
    )
    return path


def inside_launch(dx=5.0, dy=-5.0):
    return ll(X0 + dx, Y0 + dy)


@pytest.fixture
def field(tmp_path):
    return write_geojson(tmp_path / "rect.geojson", rect(X0, Y0, 200, 100))


def test_a_200_by_100_m_rectangle_at_10_m_heading_90_is_10_rows_by_20_columns(field):
    m = geo_map(field, cell_size=10, heading=90, launch=inside_launch())
    assert (m.height, m.width) == (10, 20) and m.free_cells == 200
    assert m.name == "rect" and m.starts == [(0, 0)]
    assert m.geo.crs == CRS and m.geo.heading == 90 and (m.geo.height, m.geo.width) == (10, 20)
    assert m.geo.origin == pytest.approx((X0, Y0), abs=1e-3)


def test_a_camera_footprint_and_overlap_give_the_cell_size(field):
    m = geo_map(field, footprint=25, overlap=0.6, heading=90, launch=inside_launch())
    assert m.geo.cell_size == pytest.approx(10) and (m.height, m.width) == (10, 20)


def test_a_no_fly_square_blocks_exactly_the_cells_it_covers_by_the_rule(tmp_path):
    area = rect(X0, Y0, 200, 100)
    aligned = rect(X0 + 50, Y0 - 30, 20, 20)  # cells (3,5) (3,6) (4,5) (4,6)
    m = geo_map(
        write_geojson(tmp_path / "a.geojson", area, [aligned]), cell_size=10, heading=90, launch=inside_launch()
    )
    assert {(r, c) for r in range(10) for c in range(20) if m.grid[r][c] == "#"} == {(3, 5), (3, 6), (4, 5), (4, 6)}
    # 15 x 15 m from (55, 35): covers 1/4, 1/2, 1/2 and all of four cells; free needs >= 0.5 free
    offset = rect(X0 + 55, Y0 - 35, 15, 15)
    m = geo_map(write_geojson(tmp_path / "b.geojson", area, [offset]), cell_size=10, heading=90, launch=inside_launch())
    assert [(r, c) for r in range(10) for c in range(20) if m.grid[r][c] == "#"] == [(4, 6)]
    strict = geo_map(tmp_path / "b.geojson", cell_size=10, heading=90, launch=inside_launch(), min_fraction=0.7)
    assert {(r, c) for r in range(10) for c in range(20) if strict.grid[r][c] == "#"} == {(3, 6), (4, 5), (4, 6)}


def test_heading_auto_on_a_rotated_rectangle_gives_a_full_grid(tmp_path):
    path = write_geojson(tmp_path / "turned.geojson", rect(X0, Y0, 200, 100, angle=30))
    m = geo_map(path, cell_size=10, heading="auto", launch=ll(X0 + 8, Y0 - 3))
    assert (m.height, m.width) == (10, 20) and m.free_cells == 200
    assert m.geo.heading == pytest.approx(60, abs=1e-3)
    fixed = geo_map(path, cell_size=10, heading=90, launch=ll(X0 + 8, Y0 - 3))
    assert "#" in "".join(fixed.grid)  # laid east-west the turned field leaves part-covered cells


def test_every_free_cell_centre_maps_back_to_its_cell_and_lies_in_the_area():
    m = geo_map(FIELD, cell_size=20)
    data = json.loads(FIELD.read_text())
    outer = next(f for f in data["features"] if f["properties"]["role"] == "area")["geometry"]["coordinates"][0]
    area = Polygon(outer)
    for r in range(m.height):
        for c in range(m.width):
            if m.grid[r][c] == ".":
                lon, lat = m.geo.cell_centre(r, c)
                assert m.geo.cell_of(lon, lat) == (r, c)
                assert area.contains(Point(lon, lat))


def test_the_launch_points_cell_is_the_start(field):
    m = geo_map(field, cell_size=10, heading=90, launch=ll(X0 + 123, Y0 - 47), n_uavs=2)
    assert m.starts == [(4, 12), (4, 12)]
    corner = geo_map(field, cell_size=10, heading=90, launch=ll(X0 + 200, Y0 - 100))  # on the boundary
    assert corner.starts == [(9, 19)]
    two = geo_map(field, cell_size=10, heading=90, launch=[ll(X0 + 1, Y0 - 1), ll(X0 + 199, Y0 - 99)], n_uavs=2)
    assert two.starts == [(0, 0), (9, 19)]


def test_a_launch_point_in_a_blocked_cell_takes_the_nearest_free_cell(tmp_path):
    path = write_geojson(tmp_path / "f.geojson", rect(X0, Y0, 200, 100), [rect(X0 + 50, Y0 - 30, 10, 10)])
    m = geo_map(path, cell_size=10, heading=90, launch=ll(X0 + 51, Y0 - 35))  # in (3,5), nearest (3,4)
    assert m.starts == [(3, 4)]
    big = write_geojson(tmp_path / "g.geojson", rect(X0, Y0, 200, 100), [rect(X0 + 50, Y0 - 30, 50, 50)])
    with pytest.raises(MapError, match="no free cell within one cell"):
        geo_map(big, cell_size=10, heading=90, launch=ll(X0 + 75, Y0 - 55))


def test_a_kml_of_the_same_area_gives_the_same_map(tmp_path):
    area, no_fly = rect(X0, Y0, 200, 100, angle=20), [rect(X0 + 60, Y0 - 30, 25, 15, angle=20)]
    a = geo_map(write_geojson(tmp_path / "f.geojson", area, no_fly), cell_size=10, launch=inside_launch(8, 1))
    b = geo_map(write_kml(tmp_path / "f.kml", area, no_fly), cell_size=10, launch=inside_launch(8, 1))
    assert a.to_dict() == b.to_dict()
    kml = geo_map(ROOT / "docs" / "examples" / "field.kml", cell_size=20)
    assert kml.to_dict() | {"name": "field"} == geo_map(FIELD, cell_size=20).to_dict()


def test_the_example_field_and_its_json_form():
    m = geo_map(FIELD, cell_size=20)
    assert (m.height, m.width) == (10, 15) and m.grid[3] == "..........##..." and m.starts == [(9, 0)]
    data = m.to_dict()
    assert set(data) == {"name", "grid", "starts", "geo"} and data["geo"]["crs"] == CRS
    assert len(json.dumps(data)) < 5000 and data["geo"]["outline"]
    assert GeoReference.from_dict(json.loads(json.dumps(data["geo"]))) == m.geo
    assert "geo" not in load_map("5x5").to_dict()


def test_the_config_group_and_its_unknown_keys():
    cfg = make_config("map=geo", f"map.path={FIELD}", "map.cell_size=25", "map.heading=auto")
    assert cfg.layout.name == "field" and cfg.layout.geo is not None
    cfg = make_config(
        "map=geo", f"map.path={FIELD}", "map.footprint=40", "map.overlap=0.5", "map.launch=[1.387034,43.6080723]"
    )
    assert cfg.layout.geo.cell_size == 20
    with pytest.raises(MapError, match=r"unknown key.*colour"):
        make_config("map=geo", f"map.path={FIELD}", "map.cell_size=25", "+map.colour=red")
    with pytest.raises(MapError, match=r"unknown key.*colour"):
        make_config("map=5x5", "+map.colour=red")
    with pytest.raises(MapError, match=r"map.path=FILE"):
        make_config("map=geo", "map.cell_size=25")
    # the old five-argument call is unchanged
    assert map_from_config("5x5", None, ["...", "..."], 1, None).to_dict() == {
        "name": "5x5",
        "grid": ["...", "..."],
        "starts": [[0, 0]],
    }


def bad(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("ring", "message"),
    [
        ([[1.4, 43.6], [1.401, 43.6], [1.401, 43.601], [1.4, 43.601]], "not closed"),
        ([[1.4, 43.6], [1.401, 43.601], [1.401, 43.6], [1.4, 43.601], [1.4, 43.6]], "Self-intersection"),
        ([[43.6, 1.4], [43.6, 191.4], [43.7, 1.4], [43.6, 1.4]], "out of range"),
        ([[1.4, 43.6], [1.4, 93.6], [1.5, 43.6], [1.4, 43.6]], "out of range"),
        ([[1.4, 43.6], [1.401, 43.6], [1.4, 43.6]], "at least 4 positions"),
    ],
)
def test_a_bad_polygon_is_one_map_error(tmp_path, ring, message):
    path = bad(tmp_path, "f.geojson", json.dumps({"type": "Polygon", "coordinates": [ring]}))
    with pytest.raises(MapError, match=message):
        geo_map(path, cell_size=10, launch=[1.4, 43.6])


def test_bad_options_are_one_map_error_each(field, tmp_path):
    launch = inside_launch()
    cases = [
        ({"cell_size": 0}, "positive number of metres"),
        ({"cell_size": -5}, "positive number of metres"),
        ({"cell_size": float("nan")}, "finite number"),
        ({"cell_size": "abc"}, "must be a number"),
        ({}, "needs map.cell_size"),
        ({"footprint": 20, "overlap": 1.0}, r"overlap must be in \[0, 1\)"),
        ({"footprint": 20, "overlap": -0.1}, r"overlap must be in \[0, 1\)"),
        ({"cell_size": 10, "footprint": 20}, "not both"),
        ({"cell_size": 10, "min_fraction": 0}, "min_fraction"),
        ({"cell_size": 10, "heading": "north"}, "heading must be a number"),
        ({"cell_size": 300}, "too small for one 300 m cell"),
        ({"cell_size": 0.1}, r"x2\d+ grid \(\d+ cells\); maps have at most 1048576"),
    ]
    for options, message in cases:
        with pytest.raises(MapError, match=message):
            geo_map(field, launch=launch, **options)
    with pytest.raises(MapError, match="no launch point"):
        geo_map(field, cell_size=10)
    with pytest.raises(MapError, match="outside the area"):
        geo_map(field, cell_size=10, launch=ll(X0 - 50, Y0))
    with pytest.raises(MapError, match="out of range"):
        geo_map(field, cell_size=10, launch=[43.6, 200])
    with pytest.raises(MapError, match=r"leave map.starts unset"):
        geo_map(field, cell_size=10, launch=launch, starts=[0, 0])


def test_a_grid_over_the_cell_limit_is_refused_before_rasterising(field):
    import time

    start = time.perf_counter()
    with pytest.raises(MapError, match="maps have at most 1048576"):
        geo_map(field, cell_size=0.01, launch=inside_launch())
    assert time.perf_counter() - start < 10  # milliseconds; rasterising 1e12 cells would take hours


def test_bad_files_are_one_map_error_each(tmp_path):
    with pytest.raises(MapError, match=r"unknown area format '.txt'"):
        geo_map(bad(tmp_path, "f.txt", "..."), cell_size=10, launch=[1.4, 43.6])
    with pytest.raises(MapError, match="area file not found"):
        geo_map(tmp_path / "none.geojson", cell_size=10, launch=[1.4, 43.6])
    with pytest.raises(MapError, match="not valid GeoJSON"):
        geo_map(bad(tmp_path, "g.geojson", '{"type": '), cell_size=10, launch=[1.4, 43.6])
    with pytest.raises(MapError, match="not valid KML"):
        geo_map(bad(tmp_path, "g.kml", "<kml><Placemark>"), cell_size=10, launch=[1.4, 43.6])
    line = {"type": "LineString", "coordinates": [[1.4, 43.6], [1.5, 43.6]]}
    with pytest.raises(MapError, match="unsupported geometry 'LineString'"):
        geo_map(bad(tmp_path, "l.geojson", json.dumps(line)), cell_size=10, launch=[1.4, 43.6])
    with pytest.raises(MapError, match="no area polygon"):
        geo_map(bad(tmp_path, "e.geojson", '{"type": "FeatureCollection", "features": []}'), cell_size=10)
    with pytest.raises(MapError, match="unknown image format"):
        image_map(bad(tmp_path, "p.gif", "GIF"))
    with pytest.raises(MapError, match="cannot read image"):
        image_map(bad(tmp_path, "p.png", "not a png"))


def test_a_separate_no_fly_file(tmp_path, field):
    no_fly = write_geojson(tmp_path / "nf.geojson", rect(X0 + 50, Y0 - 30, 20, 20))  # its area is no-fly here
    m = geo_map(field, cell_size=10, heading=90, launch=inside_launch(), no_fly=no_fly)
    assert m.free_cells == 196 and m.grid[3][5:7] == "##"


def test_missing_libraries_are_one_clear_error(monkeypatch, field):
    monkeypatch.setitem(sys.modules, "pyproj", None)
    with pytest.raises(MapError, match=r"pip install 'uavswarm\[geo\]'"):
        geo_map(field, cell_size=10, launch=inside_launch())
    picture = field.parent / "ok.png"
    iio.imwrite(picture, np.full((2, 2), 255, dtype=np.uint8))
    monkeypatch.setitem(sys.modules, "imageio.v3", None)
    with pytest.raises(MapError, match=r"map=image needs imageio"):
        image_map(picture)


def test_image_maps_one_pixel_or_a_block_per_cell(tmp_path):
    pixels = np.full((4, 6), 255, dtype=np.uint8)
    pixels[1, 1] = 0
    pixels[2, 4] = 127  # below half of 255: dark
    pixels[3, 5] = 128  # not dark
    path = tmp_path / "pic.png"
    iio.imwrite(path, pixels)
    m = image_map(path)
    assert m.name == "pic" and m.grid == ["......", ".#....", "....#.", "......"]
    blocks = np.full((4, 6), 255, dtype=np.uint8)
    blocks[0:2, 0:2] = [[0, 0], [0, 255]]  # 3 of 4 dark: obstacle
    blocks[0:2, 2:4] = [[0, 0], [255, 255]]  # 2 of 4: free
    blocks[2:4, 4:6] = 0
    iio.imwrite(path, np.stack([blocks] * 3, axis=2))  # RGB
    assert image_map(path, cell_pixels=2, starts=[0, 1]).grid == ["#..", "..#"]
    odd = np.full((5, 5), 255, dtype=np.uint8)
    odd[4, 4] = 0  # the 1x1 corner block
    iio.imwrite(path, odd)
    assert image_map(path, cell_pixels=2).grid == ["...", "...", "..#"]
    jpeg = np.full((16, 16), 255, dtype=np.uint8)
    jpeg[8:16, 8:16] = 0
    iio.imwrite(tmp_path / "pic.jpg", jpeg)
    assert image_map(tmp_path / "pic.jpg", cell_pixels=8).grid == ["..", ".#"]
    with pytest.raises(MapError, match="cell_pixels must be a positive integer"):
        image_map(path, cell_pixels=0)
    with pytest.raises(MapError, match="no free cell"):
        iio.imwrite(path, np.zeros((3, 3), dtype=np.uint8))
        image_map(path)
    cfg = make_config("map=image", f"map.path={tmp_path / 'pic.jpg'}", "map.cell_pixels=8")
    assert cfg.layout.grid == ["..", ".#"] and cfg.layout.name == "pic"
    example = image_map(ROOT / "docs" / "examples" / "field.png", cell_pixels=8, starts=[9, 0])
    assert example.grid == geo_map(FIELD, cell_size=20).grid  # the example field drawn 8 pixels a cell


def test_training_on_the_example_field_writes_its_geo_reference(tmp_path):
    out = tmp_path / "run"
    args = ["map=geo", f"map.path={FIELD}", "map.cell_size=25", "map.launch=[1.387034,43.6080723]", "episodes=1",
            "max_cycles=50", "seeds=[0]", "progress=false", f"hydra.run.dir={out}"]  # fmt: skip
    proc = subprocess.run(
        [sys.executable, "-m", "uavswarm.train", *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    results = json.loads((out / "results.json").read_text())
    assert results["map"]["name"] == "field" and results["map"]["geo"]["crs"] == CRS
    assert results["map"]["geo"]["height"] == len(results["map"]["grid"])
