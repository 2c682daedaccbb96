"""Entry point: ``python -m uavswarm.compare DQN_DIR [--paper DIR]`` — the DQN against the optimum.

``python -m uavswarm.compare --generalist docs/generalist/table.csv [--paper DIR]`` sets the
generalist's paper cases beside the paper's Table and the reproduction instead
(:func:`uavswarm.analysis.generalist_paper.generalist_beside_paper`, ``paper.md`` beside the CSV).

Beside the DQN: the paper's published Table (``docs/paper_table.csv``) and, with ``--paper``,
the reproduced paper system, labelled with that sweep's protocol (e.g. "reproduction (paper-quick:
3 seeds, 4 episodes, 200 cycles — a smoke test, not the paper's protocol)"). Writes
``comparison.csv`` and ``comparison.md`` into ``DQN_DIR``; the work is done by
:func:`uavswarm.analysis.compare.write_comparison`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uavswarm.analysis.compare import write_comparison
from uavswarm.analysis.generalist_paper import generalist_beside_paper
from uavswarm.errors import UavswarmError, exit_on_user_error, one_line_parser_errors, run_or_exit


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uavswarm.compare", description=__doc__.splitlines()[0])
    parser.add_argument("directory", type=Path, nargs="?", help="a make dqn-table sweep (DQN runs and plan.json files)")
    parser.add_argument(
        "--generalist", type=Path, default=None, help="the generalist table's CSV instead of a DQN sweep"
    )
    parser.add_argument("--paper", type=Path, default=None, help="a paper sweep: the proposed system's column")
    parser.add_argument(
        "--paper-table", type=Path, default=None, help="the paper's published Table (default: docs/paper_table.csv)"
    )
    one_line_parser_errors(parser)
    args = parser.parse_args(argv)
    if (args.directory is None) == (args.generalist is None):
        exit_on_user_error(UavswarmError("give either a DQN sweep directory or --generalist TABLE_CSV"))
    if args.generalist is not None:
        text = run_or_exit(lambda: generalist_beside_paper(args.generalist, args.paper), "the comparison")
    else:
        text = run_or_exit(lambda: write_comparison(args.directory, args.paper, args.paper_table), "the comparison")
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
