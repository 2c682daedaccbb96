"""Checkpoints of a run's whole state, written atomically and read without unpickling code.

A checkpoint holds only tensors and plain containers (dicts, lists, tuples, numbers, strings,
None), so ``torch.load(weights_only=True)`` reads it: a crafted file cannot run code.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from uavswarm.errors import UavswarmError

CHECKPOINT_FILE = "checkpoint.pt"
FORMAT = 1  # raised whenever the layout of the state changes


def save_checkpoint(path: Path, state: dict) -> None:
    """Write ``state`` to ``path`` atomically: a crash mid-write leaves the previous checkpoint."""
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"format": FORMAT, **state}, tmp)
    os.replace(tmp, path)


def read_torch_file(path: Path, what: str, map_location: str = "cpu", remedy: str = ""):
    """``torch.load`` of ``path``, weights only (no code runs); one error line naming ``what``
    (and ending in ``remedy``) when torch cannot read it."""
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except Exception as error:  # torch raises many kinds (a text file: KeyError) for what it did not write
        raise UavswarmError(
            f"{path}: not a readable {what} (not a file that torch.save wrote, or a damaged one: "
            f"{type(error).__name__}){remedy}"
        ) from None


def load_checkpoint(path: Path) -> dict:
    """Read a checkpoint written by :func:`save_checkpoint` (weights only: no code runs)."""
    state = read_torch_file(path, "checkpoint", remedy="; delete it to start afresh")
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise UavswarmError(f"{path}: not a checkpoint of this version of uavswarm; delete it to start afresh")
    return state


def generator_states(generators: list[torch.Generator]) -> list[torch.Tensor]:
    """The states of random streams, to restore with :func:`set_generator_states`."""
    return [g.get_state() for g in generators]


def set_generator_states(generators: list[torch.Generator], states: list[torch.Tensor]) -> None:
    if len(states) != len(generators):
        raise UavswarmError(
            f"checkpoint does not match this run: {len(states)} random streams, expected {len(generators)}"
        )
    for g, s in zip(generators, states):
        g.set_state(s)
