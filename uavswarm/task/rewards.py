"""The paper's reward constants (its proposed system), defined once.

Per UAV action: a cell not visited in the cycle-start snapshot earns
``new_cell * (1 + max(rows, cols) / U)`` (U: the snapshot's unvisited cells), a visited one
``revisit - c / (rows * cols)`` (c: that UAV's revisit count, never reset), an invalid move
``invalid``. See docs/reproduction.md, "Rewards".
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Rewards:
    """Reward constants of the paper's reward (``model.rewards`` in the config)."""

    new_cell: float = 29.40
    revisit: float = -31.66
    invalid: float = -45.44


PAPER_REWARDS = Rewards()
