"""Where the grid lies on the Earth: the map's own ``geo`` or one built from an origin.

A map that came from a field carries ``"geo"`` (:meth:`GeoReference.to_dict`) in its ``map``
object. Any other map is placed from ``--origin LAT,LON`` (the outer corner of cell (0, 0)),
``--cell-size`` metres and ``--heading`` degrees, in the UTM zone of the origin (pyproj).
"""

from __future__ import annotations

import math

from uavswarm.errors import UavswarmError
from uavswarm.task.georef import GeoReference
from uavswarm.task.maps import Map


def parse_origin(text: str) -> tuple[float, float]:
    """``"LAT,LON"`` as two finite degrees in range.

    Raises:
        UavswarmError: not two numbers, or out of [-90, 90] x [-180, 180].
    """
    parts = text.split(",")
    try:
        lat, lon = (float(p) for p in parts) if len(parts) == 2 else (math.nan, math.nan)
    except ValueError:
        lat = lon = math.nan
    if not (math.isfinite(lat) and math.isfinite(lon)):
        raise UavswarmError(f"--origin must be LAT,LON in degrees (e.g. 43.6,1.4), got {text!r}")
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise UavswarmError(f"--origin {text!r} is out of range: latitude in [-90, 90], longitude in [-180, 180]")
    return lat, lon


def check_placement(origin: str | None, cell_size: float, heading: float) -> None:
    """Raises UavswarmError for a malformed origin, a cell size that is not positive, a heading
    that is not a finite number (checked whether or not the map needs them)."""
    if origin is not None:
        parse_origin(origin)
    if not (math.isfinite(cell_size) and cell_size > 0):
        raise UavswarmError(f"--cell-size must be a positive number of metres, got {cell_size:g}")
    if not math.isfinite(heading):
        raise UavswarmError(f"--heading must be a finite number of degrees, got {heading:g}")


def _pyproj():
    try:
        import pyproj
    except ImportError:
        raise UavswarmError("placing a map on the Earth needs pyproj: pip install 'uavswarm[geo]'") from None
    return pyproj


def utm_reference(layout: Map, lat: float, lon: float, cell_size: float = 10.0, heading: float = 90.0) -> GeoReference:
    """A geo-reference laying ``layout`` with the outer corner of cell (0, 0) at ``(lat, lon)``
    in the UTM zone (WGS 84) of that point.

    Raises:
        UavswarmError: a cell size that is not a positive number, or a point no UTM zone covers.
    """
    _pyproj()
    from pyproj import Transformer
    from pyproj.aoi import AreaOfInterest
    from pyproj.database import query_utm_crs_info

    check_placement(None, cell_size, heading)
    zones = query_utm_crs_info(datum_name="WGS 84", area_of_interest=AreaOfInterest(lon, lat, lon, lat))
    zones = [z for z in zones if z.name.startswith("WGS 84 / UTM zone")]
    if not zones:
        raise UavswarmError(f"no UTM zone covers the origin {lat:g},{lon:g} (UTM spans latitudes -80 to 84)")
    crs = f"{zones[0].auth_name}:{zones[0].code}"
    x, y = Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(lon, lat)
    return GeoReference(crs, (x, y), cell_size, heading, layout.height, layout.width)


def placement(
    layout: Map, map_dict: dict, origin: str | None, cell_size: float = 10.0, heading: float = 90.0
) -> GeoReference:
    """The map's own ``geo`` when it has one, else the UTM placement at ``origin``.

    Raises:
        UavswarmError: no ``geo`` and no origin, a bad origin or cell size, or a ``geo`` that
            does not fit the grid.
    """
    check_placement(origin, cell_size, heading)
    _pyproj()
    if map_dict.get("geo") is not None:
        geo = GeoReference.from_dict(map_dict["geo"])
        if (geo.height, geo.width) != (layout.height, layout.width):
            raise UavswarmError(
                f"the map's geo-reference is for {geo.height}x{geo.width} cells, its grid is "
                f"{layout.height}x{layout.width}"
            )
        return geo
    if origin is None:
        raise UavswarmError("the map has no geo-reference: place it with --origin LAT,LON (the corner of cell (0,0))")
    lat, lon = parse_origin(origin)
    return utm_reference(layout, lat, lon, cell_size, heading)
