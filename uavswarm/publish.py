"""Entry point: ``python -m uavswarm.publish [PAPER_DIR BUDGET_DIR ABLATION_DIR] [--to DIR] [--readme PATH]``.

Copies the reports of the paper sweep, the flight-budget experiment and the ablation (written by
``python -m uavswarm.report``, ``uavswarm.budget`` and ``uavswarm.ablation``) into ``docs/results/``
and fills the README's reproduction tables from the copies (``make results`` runs it last). The
work is done by :func:`uavswarm.analysis.publish.publish`.
"""

from __future__ import annotations

import argparse
import sys

from uavswarm.analysis.publish import publish
from uavswarm.errors import one_line_parser_errors, run_or_exit


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m uavswarm.publish", description=" ".join(__doc__.split("\n\n")[1].split())
    )
    parser.add_argument("paper", nargs="?", default="outputs/paper", help="the paper sweep (default: outputs/paper)")
    parser.add_argument("budget", nargs="?", default="outputs/budget", help="the budget experiment")
    parser.add_argument("ablation", nargs="?", default="outputs/ablation", help="the ablation")
    parser.add_argument("--to", default="docs/results", help="where the reports go (default: docs/results)")
    parser.add_argument("--readme", default="README.md", help="the README whose blocks are filled")
    one_line_parser_errors(parser)
    args = parser.parse_args(argv)
    written = run_or_exit(
        lambda: publish(args.paper, args.budget, args.ablation, args.to, args.readme), "publishing the results"
    )
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
