"""From a plan or a results file to mission files: the whole export in one call."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from uavswarm.errors import UavswarmError
from uavswarm.export.animation import gif_bytes, mp4_bytes
from uavswarm.export.flights import Flight, read_flight
from uavswarm.export.gis import geojson_text, kml_text
from uavswarm.export.mission import Mission, check_options, missions
from uavswarm.export.output import write_all
from uavswarm.export.placement import check_placement, placement
from uavswarm.export.qgc import plan_text
from uavswarm.export.wpl import wpl_text

FORMATS = ("plan", "wpl", "geojson", "kml", "gif", "mp4")
DEFAULT_FORMATS = ("plan", "wpl", "geojson", "kml", "gif")
GEO_FORMATS = ("plan", "wpl", "geojson", "kml")


@dataclass(frozen=True)
class Export:
    """What :func:`export` wrote: the flight, the missions (None without a geo format), how the
    grid was placed on the Earth (None without a geo format) and the files."""

    flight: Flight
    missions: list[Mission] | None
    placed: str | None
    files: list[Path]


def parse_formats(text: str | list[str] | tuple[str, ...]) -> tuple[str, ...]:
    names = [f.strip() for f in text.split(",")] if isinstance(text, str) else list(text)
    names = [f for f in names if f]
    unknown = [f for f in names if f not in FORMATS]
    if unknown or not names:
        raise UavswarmError(f"unknown format {', '.join(unknown) or '(none)'}: choose from {','.join(FORMATS)}")
    return tuple(dict.fromkeys(names))


def render(
    flight: Flight,
    formats: tuple[str, ...],
    origin: str | None = None,
    cell_size: float = 10.0,
    heading: float = 90.0,
    altitude: float = 30.0,
    speed: float = 5.0,
    separation: float = 0.0,
    merge: bool = False,
) -> tuple[dict[str, bytes], list[Mission] | None, str | None]:
    """Every file's name and content (nothing written), the missions and how the grid was placed."""
    check_options(altitude, speed, separation)
    check_placement(origin, cell_size, heading)
    files: dict[str, bytes] = {}
    plans = placed = None
    if any(f in GEO_FORMATS for f in formats):
        geo = placement(flight.map, flight.map_dict, origin, cell_size, heading)
        plans = missions(flight, geo, altitude, speed, separation, merge)
        how = "by the map's own geo-reference" if flight.map_dict.get("geo") is not None else f"at {origin}"
        ignored = " (--origin ignored)" if origin is not None and flight.map_dict.get("geo") is not None else ""
        placed = f"placed {how}{ignored}: {geo.crs}, {geo.cell_size:g} m cells, heading {geo.heading:g}"
    for name in formats:
        if name == "plan":
            files.update({f"uav{m.uav}.plan": plan_text(m).encode() for m in plans})
        elif name == "wpl":
            files.update({f"uav{m.uav}.waypoints": wpl_text(m).encode() for m in plans})
        elif name == "geojson":
            files["tracks.geojson"] = geojson_text(plans, flight.label).encode()
        elif name == "kml":
            files["tracks.kml"] = kml_text(plans, flight.label).encode()
        elif name == "gif":
            files["flight.gif"] = gif_bytes(flight)
        elif name == "mp4":
            files["flight.mp4"] = mp4_bytes(flight)
    return files, plans, placed


def export(
    source: str | Path,
    formats: str | tuple[str, ...] = DEFAULT_FORMATS,
    out: str | Path | None = None,
    flight: str | None = None,
    seed: int | None = None,
    **options,
) -> Export:
    """Export the flight in ``source`` to ``out`` (default: ``mission/`` beside the source file).

    ``options`` are :func:`render`'s (origin, cell_size, heading, altitude, speed, separation,
    merge). Every file is written atomically and only once all of them rendered.

    Raises:
        UavswarmError: bad input of any kind (one line, see :mod:`uavswarm.export`).
    """
    formats = parse_formats(formats)
    path, chosen = read_flight(source, flight, seed)
    contents, plans, placed = render(chosen, formats, **options)
    directory = Path(out) if out is not None else path.parent / "mission"
    written = write_all({directory / name: data for name, data in contents.items()})
    return Export(chosen, plans, placed, written)
