"""``python -m uavswarm.export SOURCE [options]``: mission files and an animation of a flight."""

from __future__ import annotations

import argparse
import sys

from uavswarm.errors import UavswarmError, exit_on_user_error
from uavswarm.export.exporter import DEFAULT_FORMATS, FORMATS, export
from uavswarm.export.flights import FLIGHTS


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line and exit status 2, as every entry point
        exit_on_user_error(UavswarmError(f"{message} (see python -m uavswarm.export --help)"))


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m uavswarm.export", description=__doc__)
    p.add_argument("source", help="a plan.json or a results.json (or the run directory holding one)")
    p.add_argument("--formats", default=",".join(DEFAULT_FORMATS), help=f"comma-separated, of {','.join(FORMATS)}")
    p.add_argument("--out", help="output directory (default: mission/ beside SOURCE)")
    p.add_argument("--flight", choices=FLIGHTS, help="a results.json's best (default) or eval flight")
    p.add_argument("--seed", type=int, help="a results.json's seed (default: the first with that flight)")
    p.add_argument("--origin", help="LAT,LON of the outer corner of cell (0,0), for maps without geo")
    p.add_argument("--cell-size", type=float, default=10.0, help="metres (default 10)")
    p.add_argument("--heading", type=float, default=90.0, help="bearing of the columns, degrees (default 90: east)")
    p.add_argument("--altitude", type=float, default=30.0, help="metres above home (default 30)")
    p.add_argument("--speed", type=float, default=5.0, help="m/s (default 5)")
    p.add_argument("--separation", type=float, default=0.0, help="UAV i flies at altitude + i * separation (default 0)")
    p.add_argument("--merge", action="store_true", help="keep the turning points of straight legs only")
    return p


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    try:
        result = export(
            args.source,
            args.formats,
            args.out,
            args.flight,
            args.seed,
            origin=args.origin,
            cell_size=args.cell_size,
            heading=args.heading,
            altitude=args.altitude,
            speed=args.speed,
            separation=args.separation,
            merge=args.merge,
        )
    except UavswarmError as error:
        exit_on_user_error(error)
    flight = result.flight
    print(f"{flight.label}: {len(flight.actions)} UAV(s), {flight.cycles} cycles on {flight.map.name}")
    if result.placed:
        print(f"  {result.placed}")
    shared = flight.shared()
    if shared and result.missions and args.separation == 0:
        cycles = sorted({k for k, _, _ in shared})
        print(
            f"  note: UAVs share a cell after {len(cycles)} cycle(s) (first: cycle {cycles[0]}); all fly at "
            f"{args.altitude:g} m: give --separation M to stack them"
        )
    for m in result.missions or []:
        print(f"  UAV {m.uav}: {len(m.waypoints)} waypoints at {m.altitude:g} m, {m.actions} actions")
    for path in result.files:
        print(f"wrote {path}")


if __name__ == "__main__":
    main(sys.argv[1:])
