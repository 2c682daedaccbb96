"""Entry point: ``python -m uavswarm.compare DQN_DIR [--paper DIR]`` — the DQN against the optimum.

Writes ``comparison.csv`` and ``comparison.md`` into ``DQN_DIR``; the records come from
:func:`uavswarm.analysis.compare.comparison_records`.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from uavswarm.analysis.compare import COLUMNS, comparison_markdown, comparison_records
from uavswarm.errors import UavswarmError, exit_on_user_error


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uavswarm.compare", description=__doc__.splitlines()[0])
    parser.add_argument("directory", type=Path, help="a make dqn-table sweep (DQN runs and plan.json files)")
    parser.add_argument("--paper", type=Path, default=None, help="a paper sweep: the proposed system's column")
    args = parser.parse_args(argv)
    try:
        for d in [args.directory] + ([args.paper] if args.paper else []):
            if not d.is_dir():
                raise UavswarmError(f"{d}: no such directory")
        records = comparison_records(args.directory, args.paper)
        text = comparison_markdown(records)
        try:
            with (args.directory / "comparison.csv").open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=COLUMNS)
                writer.writeheader()
                writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in records)
            (args.directory / "comparison.md").write_text(text)
        except PermissionError as error:
            raise UavswarmError(f"cannot write the comparison: {error}") from None
    except UavswarmError as error:
        exit_on_user_error(error)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
