"""Entry point: ``python -m uavswarm.report SWEEP_DIR [--no-figures] [--paper-table PATH]``.

The paper's results table, statistics and figures of a sweep directory, beside the paper's
published Table and claims (``docs/paper_table.csv``, or ``--paper-table PATH``); the work is done by
:func:`uavswarm.analysis.report.make_report`.
"""

from __future__ import annotations

import argparse
import sys

from uavswarm.analysis.report import make_report
from uavswarm.errors import UavswarmError, exit_on_user_error


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m uavswarm.report",
        description="The paper's results table, statistics and figures for a sweep directory of uavswarm.train runs.",
    )
    parser.add_argument("sweep_dir", help="directory holding the runs (e.g. outputs/paper)")
    parser.add_argument("--no-figures", action="store_true", help="write the tables and statistics only")
    parser.add_argument(
        "--paper-table",
        default=None,
        help="the paper's published Table to compare with (default: docs/paper_table.csv)",
    )
    args = parser.parse_args(argv)
    try:
        try:
            report = make_report(args.sweep_dir, figures=not args.no_figures, paper_table=args.paper_table)
        except PermissionError as error:  # a sweep directory the user may read but not write
            raise UavswarmError(f"cannot write the report: {error}") from None
    except UavswarmError as error:
        exit_on_user_error(error)
    print(f"{len(report.rows)} configuration(s); {len(report.missing)} job(s) of the paper's grid missing")
    if report.skipped:
        print(f"{len(report.skipped)} file(s) skipped (listed in report.md):")
        for path, why in report.skipped:
            print(f"  {path}: {why}")
    for name in ("table", "stats", "paper", "claims", "report"):
        if name in report.files:
            print(f"{name}: {report.files[name]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
