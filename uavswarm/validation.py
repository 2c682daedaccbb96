"""Validators that turn plain config values into typed ones, or one clear error line.

Shared by the entry points' config conversion and every learner's config module; they raise
:class:`~uavswarm.errors.UavswarmError` naming the key and the bad value.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

from uavswarm.errors import UavswarmError


def build(cls, values: Any, where: str):
    """The dataclass ``cls`` from the mapping ``values``: unknown keys and values of the wrong
    type (by the field's annotation: float, int, str) are errors."""
    if not isinstance(values, dict):
        raise UavswarmError(f"{where} must be a mapping, got {values!r}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise UavswarmError(f"unknown key(s) in {where}: {', '.join(unknown)}")
    out = {}
    for key, value in values.items():
        kind = known[key].type
        name = f"{where}.{key}"
        if kind == "float":
            out[key] = number(value, name)
        elif kind == "int":
            out[key] = integer(value, name)
        elif kind == "bool":
            out[key] = flag(value, name)
        elif kind == "str":
            if not isinstance(value, str):
                raise UavswarmError(f"{name} must be a string, got {value!r}")
            out[key] = value
        else:
            out[key] = value
    return cls(**out)


def number(value: Any, name: str) -> float:
    """A finite real number (NaN and infinities are errors: results.json is strict JSON)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UavswarmError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise UavswarmError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def integer(value: Any, name: str, minimum: int | None = None, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise UavswarmError(f"{name} must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise UavswarmError(f"{name} must be at least {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise UavswarmError(f"{name} must be at most {maximum}, got {value}")
    return value


def flag(value: Any, name: str) -> bool:
    if not isinstance(value, bool):
        raise UavswarmError(f"{name} must be true or false, got {value!r}")
    return value


def check_range(value: float, name: str, low: float, high: float, low_open: bool = False) -> None:
    if not (low < value <= high if low_open else low <= value <= high):
        bracket = "(" if low_open else "["
        raise UavswarmError(f"{name} must be in {bracket}{low}, {high}], got {value}")


def choice(value: Any, name: str, options: tuple[str, ...]) -> str:
    if value not in options:
        raise UavswarmError(f"{name} must be {' or '.join(options)}, got {value!r}")
    return value


def hidden_sizes(hidden: Any, name: str = "model.hidden") -> list[int]:
    """Hidden layer widths: a positive integer or a non-empty list of them."""
    if isinstance(hidden, int) and not isinstance(hidden, bool):
        hidden = [hidden]
    if (
        not isinstance(hidden, list)
        or not hidden
        or not all(isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in hidden)
    ):
        raise UavswarmError(f"{name} must be a positive integer or a list of them, got {hidden!r}")
    return hidden
