"""The CSV files and Markdown cells that the report and the comparison both write, and the
all-or-nothing way they are put in place (:func:`staged_outputs`)."""

from __future__ import annotations

import contextlib
import csv
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path


def write_csv(path: Path, columns: list[str], records: list[dict]) -> Path:
    """Write ``records`` (dicts keyed by ``columns``) as a CSV file with a header; None is an empty cell."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(records)
    return path


def csv_cell(value):
    """``value`` for a CSV record: an empty cell for None."""
    return "" if value is None else value


def from_csv_cell(cell):
    """A CSV record's ``cell`` back: None for an empty cell."""
    return None if cell == "" else cell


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


@contextlib.contextmanager
def staged_outputs(directory: Path, names: Sequence[str]) -> Iterator[Path]:
    """A fresh folder inside ``directory`` to write the outputs ``names`` (files or folders) into;
    when the ``with`` block ends without an error they replace those in ``directory`` together.

    An error inside the block leaves ``directory`` as it was: the previous outputs untouched and
    no new one. Each file moves with ``os.replace`` (atomic); a folder replaces the old folder
    whole (no stale file of an earlier run survives). Should a move itself fail, the outputs
    already moved are put back to the previous ones. The staging folder is removed in every case.
    Outputs of ``names`` the block did not write are left as they are.
    """
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=directory))
    try:
        yield staging
        _publish(staging, directory, [n for n in names if (staging / n).exists()])
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _publish(staging: Path, directory: Path, names: list[str]) -> None:
    previous = staging / ".previous"  # the old outputs, to put back should a move fail
    previous.mkdir()
    kept: set[str] = set()  # names whose old output is in ``previous``
    placed: list[str] = []  # names whose new output is in ``directory``
    try:
        for name in names:
            new, target, old = staging / name, directory / name, previous / name
            if target.exists():
                if new.is_dir():
                    os.replace(target, old)  # a folder: set the old one aside, then move the new in
                else:
                    shutil.copy2(target, old)  # a file: os.replace below overwrites it atomically
                kept.add(name)
            os.replace(new, target)
            placed.append(name)
    except BaseException:
        for name in reversed(names):
            target, old = directory / name, previous / name
            if name in placed:
                if target.is_dir():
                    shutil.rmtree(target)
                elif name not in kept:
                    target.unlink(missing_ok=True)
            if name in kept:
                os.replace(old, target)
        raise
