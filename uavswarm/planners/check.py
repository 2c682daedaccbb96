"""Flying a plan's action lists without the environment, to check the figures a file claims.

:func:`fly_actions` is the pure-Python twin of :func:`uavswarm.task.replay.replay` (which flies a
plan in the TorchRL :class:`~uavswarm.task.env.CoverageEnv`, and so needs torch): the same
lock-step semantics, tested against it on random action sequences. Cycles run UAV 0, 1, ...,
n-1 in turn; coverage is checked after each single action and the episode ends at the action
that completes it (the UAVs after it in that cycle do not act); an action off the map or into an
obstacle leaves the UAV in place and counts, as an invalid action. Codes: 0 north (row - 1),
1 east, 2 south, 3 west, 4 hover (stays, a valid action).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from uavswarm.errors import UavswarmError
from uavswarm.task.maps import MOVES, Map


@dataclass(frozen=True)
class Flown:
    """What a plan's actions do on its map (the figures :class:`~uavswarm.planners.core.Plan` claims).

    Attributes:
        total_actions: every UAV's actions, up to the one completing coverage.
        cycles: cycles begun, the last one possibly partial.
        covered: whether every free cell was visited.
        coverage: the fraction of free cells visited.
        invalid_actions: moves off the map or into an obstacle (hover is valid).
        sum_path_lengths: per UAV the actions up to its last move onto a cell no UAV had visited.
    """

    total_actions: int
    cycles: int
    covered: bool
    coverage: float
    invalid_actions: int
    sum_path_lengths: int


def fly_actions(layout: Map, actions: Sequence[Sequence[int]]) -> Flown:
    """Fly ``actions`` (one list of codes per UAV, in cycle order) on ``layout`` from its starts.

    The plan must be what an episode of exactly its length takes: every UAV acts in every cycle
    until coverage completes, and nothing comes after that (as :func:`uavswarm.task.replay.replay`
    requires, with ``max_cycles`` the plan's length).

    Raises:
        UavswarmError: a wrong number of action lists, a code outside 0..4, actions listed after
            the episode ended or missing before it did.
    """
    n = len(layout.starts)
    if len(actions) != n:
        raise UavswarmError(f"the plan has {len(actions)} action lists for {n} UAV(s)")
    for i, moves in enumerate(actions):
        for k, a in enumerate(moves):
            if isinstance(a, bool) or not isinstance(a, int) or not 0 <= a < len(MOVES):
                raise UavswarmError(f"UAV {i}'s action {k} is {a!r}, not an action code 0..{len(MOVES) - 1}")
    free = layout.free_cells
    position = [tuple(s) for s in layout.starts]
    visited = set(position)
    length = max((len(a) for a in actions), default=0)
    total = invalid = cycles = 0
    useful = [0] * n
    done = False
    for k in range(length):
        if done:
            raise UavswarmError(f"the plan goes on after the episode ended (cycle {k})")
        acted = [False] * n
        for i in range(n):
            if done:
                break  # coverage completed earlier in this cycle: the later UAVs do not act
            acted[i] = True
            r, c = position[i]
            # a UAV the plan lists no action for still acts (north, as replay() sends); the check
            # below then rejects the plan
            dr, dc = MOVES[actions[i][k] if k < len(actions[i]) else 0]
            total += 1
            if layout.is_free(r + dr, c + dc):
                position[i] = (r + dr, c + dc)
                if position[i] not in visited:
                    visited.add(position[i])
                    useful[i] = k + 1
            else:
                invalid += 1
            done = len(visited) == free
        listed = [k < len(a) for a in actions]
        if acted != listed:
            raise UavswarmError(f"cycle {k}: the plan lists actions for UAVs {listed} but {acted} acted")
        cycles += 1
    return Flown(
        total_actions=total,
        cycles=cycles,
        covered=done,
        coverage=len(visited) / free,
        invalid_actions=invalid,
        sum_path_lengths=sum(useful),
    )
