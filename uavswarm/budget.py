"""Entry point: ``python -m uavswarm.budget BUDGET_DIR [OTHER_DIR ...] [--paper-table PATH]``.

The flight-budget experiment beside the paper's Table: per budget (``max_cycles``), reading of the
result and cell, the reproduction's mean ± std and its agreement with the paper's. The runs of
``BUDGET_DIR`` (``make budget``) and, for the same configurations, those of each ``OTHER_DIR``
(the paper sweep, for 1000 cycles); writes ``budget.csv``, ``budget_agreement.csv`` and
``budget.md`` into ``BUDGET_DIR``. The work is done by :func:`uavswarm.analysis.budget.write_budget_report`.
"""

from __future__ import annotations

import argparse
import sys

from uavswarm.analysis.budget import write_budget_report
from uavswarm.errors import one_line_parser_errors, run_or_exit


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m uavswarm.budget", description=" ".join(__doc__.split("\n\n")[1].split())
    )
    parser.add_argument("directory", help="the budget experiment's sweep directory (e.g. outputs/budget)")
    parser.add_argument("others", nargs="*", help="more sweeps of the same configurations (e.g. outputs/paper)")
    parser.add_argument(
        "--paper-table", default=None, help="the paper's published Table (default: docs/paper_table.csv)"
    )
    one_line_parser_errors(parser)
    args = parser.parse_args(argv)
    report = run_or_exit(
        lambda: write_budget_report(args.directory, args.others, args.paper_table), "the budget report"
    )
    print(f"{report.cells} cell(s) at max_cycles {', '.join(map(str, report.budgets))}")
    for path in report.files:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
