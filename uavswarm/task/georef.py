"""Where a grid lies on the Earth: the geo-reference kept beside a map that came from a field.

The grid is laid in a metric projected CRS (the UTM zone of the area, through pyproj): its
corner ``origin`` is the outer corner of cell (0, 0); columns increase along the compass
bearing ``heading`` (degrees clockwise from north; 90 = east) and rows along ``heading + 90``,
so with ``heading`` 90 row 0 is the northern edge, as in a text map. Cells are ``cell_size``
metres square. ``outline`` (optional, for drawing) holds the flyable area's rings in
``(lon, lat)``; ``to_dict`` writes it only when present.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from uavswarm.errors import UavswarmError


@dataclass(frozen=True)
class GeoReference:
    """The placement of a ``height`` x ``width`` grid in ``crs`` (see the module docstring)."""

    crs: str
    origin: tuple[float, float]
    cell_size: float
    heading: float
    height: int
    width: int
    outline: tuple[tuple[tuple[float, float], ...], ...] | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cell_size) and self.cell_size > 0):
            raise UavswarmError(f"the cell size must be a positive number of metres, got {self.cell_size!r}")

    @cached_property
    def _axes(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Unit vectors (east, north) of the column and the row directions."""
        h = math.radians(self.heading)
        return (math.sin(h), math.cos(h)), (math.sin(h + math.pi / 2), math.cos(h + math.pi / 2))

    @cached_property
    def _to_lonlat(self):
        from pyproj import Transformer

        return Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)

    @cached_property
    def _from_lonlat(self):
        from pyproj import Transformer

        return Transformer.from_crs("EPSG:4326", self.crs, always_xy=True)

    def local_to_xy(self, u: float, v: float) -> tuple[float, float]:
        """Projected ``(x, y)`` of the point ``u`` metres along the columns, ``v`` along the rows."""
        (cx, cy), (rx, ry) = self._axes
        return self.origin[0] + u * cx + v * rx, self.origin[1] + u * cy + v * ry

    def xy_to_local(self, x: float, y: float) -> tuple[float, float]:
        (cx, cy), (rx, ry) = self._axes
        dx, dy = x - self.origin[0], y - self.origin[1]
        return dx * cx + dy * cy, dx * rx + dy * ry

    def cell_centre(self, row: int, col: int) -> tuple[float, float]:
        """``(lon, lat)`` of the centre of cell ``(row, col)``."""
        x, y = self.local_to_xy((col + 0.5) * self.cell_size, (row + 0.5) * self.cell_size)
        return self._to_lonlat.transform(x, y)

    def cell_of(self, lon: float, lat: float) -> tuple[int, int] | None:
        """The cell holding ``(lon, lat)``, or ``None`` outside the grid."""
        u, v = self.xy_to_local(*self._from_lonlat.transform(lon, lat))
        row, col = math.floor(v / self.cell_size), math.floor(u / self.cell_size)
        return (row, col) if 0 <= row < self.height and 0 <= col < self.width else None

    def to_dict(self) -> dict:
        data = {
            "crs": self.crs,
            "origin": list(self.origin),
            "cell_size": self.cell_size,
            "heading": self.heading,
            "height": self.height,
            "width": self.width,
        }
        if self.outline is not None:
            data["outline"] = [[list(p) for p in ring] for ring in self.outline]
        return data

    @classmethod
    def from_dict(cls, data: dict) -> GeoReference:
        try:
            return cls(
                str(data["crs"]),
                (float(data["origin"][0]), float(data["origin"][1])),
                float(data["cell_size"]),
                float(data["heading"]),
                int(data["height"]),
                int(data["width"]),
                _outline(data.get("outline")),
            )
        except (KeyError, TypeError, ValueError, IndexError) as error:
            raise UavswarmError(f"not a geo-reference ({type(error).__name__}: {error})") from None


def _outline(rings) -> tuple[tuple[tuple[float, float], ...], ...] | None:
    if rings is None:
        return None
    return tuple(tuple((float(p[0]), float(p[1])) for p in ring) for ring in rings)
