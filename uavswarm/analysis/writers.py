"""The CSV files and Markdown cells that the report and the comparison both write."""

from __future__ import annotations

import csv
from pathlib import Path


def write_csv(path: Path, columns: list[str], records: list[dict]) -> Path:
    """Write ``records`` (dicts keyed by ``columns``) as a CSV file with a header; None is an empty cell."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(records)
    return path


def md_table(header: list[str], body: list[list[str]]) -> list[str]:
    """The lines of a Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(cells) + " |" for cells in body]


def fixed(value: float | None, digits: int = 1, missing: str = "–") -> str:
    """``value`` with ``digits`` decimals, or ``missing`` when there is none."""
    return missing if value is None else f"{value:.{digits}f}"


def plus_minus(mean: float | None, std: float | None, missing: str = "–") -> str:
    """``mean ± std`` with one decimal; just the mean when ``std`` is None (fewer than two values)."""
    text = fixed(mean, missing=missing)
    return text if std is None else f"{text} ± {fixed(std)}"
