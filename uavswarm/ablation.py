"""Entry point: ``python -m uavswarm.ablation ABLATION_DIR [OTHER_DIR ...] [--paper-table PATH]``.

The nine fidelity switches undone one at a time, beside the authors' code and the paper's Table:
the runs of ``ABLATION_DIR`` (``make ablation``) and, for the same configurations and budget, those
of each ``OTHER_DIR`` (the paper sweep holds the authors' code); writes ``ablation.csv`` and
``ablation.md`` into ``ABLATION_DIR``. The work is done by
:func:`uavswarm.analysis.ablation.write_ablation_report`.
"""

from __future__ import annotations

import argparse
import sys

from uavswarm.algorithms.paper.config import FIDELITY_CHOICES
from uavswarm.analysis.ablation import write_ablation_report
from uavswarm.errors import one_line_parser_errors, run_or_exit


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m uavswarm.ablation", description=" ".join(__doc__.split("\n\n")[1].split())
    )
    parser.add_argument("directory", help="the ablation's sweep directory (e.g. outputs/ablation)")
    parser.add_argument("others", nargs="*", help="more sweeps of the same configurations (e.g. outputs/paper)")
    parser.add_argument(
        "--paper-table", default=None, help="the paper's published Table (default: docs/paper_table.csv)"
    )
    one_line_parser_errors(parser)
    args = parser.parse_args(argv)
    authors = {name: values[0] for name, values in FIDELITY_CHOICES.items()}
    textbook = {name: values[1] for name, values in FIDELITY_CHOICES.items()}
    report = run_or_exit(
        lambda: write_ablation_report(args.directory, authors, textbook, args.others, args.paper_table),
        "the ablation report",
    )
    print(f"{report.configurations} configuration(s), {report.variants} variant(s) beside the authors' code")
    for path in report.files:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
