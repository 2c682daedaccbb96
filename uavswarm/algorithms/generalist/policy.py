"""Flying the generalist: saved weights in, one UAV action at a time, out come the action sequences.

:func:`fly_policy` flies ``B`` rollouts of one map: on a map of up to
:data:`~uavswarm.algorithms.generalist.flight.MAX_FREE_CELLS` free cells one after the other in
:mod:`~uavswarm.algorithms.generalist.flight` (the environment's observations, computed
faster), on a larger one side by side in a :class:`~uavswarm.task.turns.TurnCoverageEnv`;
greedy over the Q-values of the valid moves (``temperature=0``), or drawn from their softmax at
a temperature, one per flight (the plan-time search). The fallback: a UAV that has flown
``stall`` actions (:func:`default_stall`) without covering a cell is flown, until it covers
one, along a shortest path to the nearest uncovered cell (:meth:`~uavswarm.task.turns.TurnCoverageEnv.shortest_moves`);
such actions are counted. Every rollout therefore covers the map: a fallback move shortens the
way to an uncovered cell.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from uavswarm.algorithms.generalist import flight, paths
from uavswarm.algorithms.generalist.endgame import Endgame
from uavswarm.errors import UavswarmError
from uavswarm.rl.checkpoint import read_torch_file
from uavswarm.task.maps import Map
from uavswarm.task.turns import TurnCoverageEnv

WEIGHTS_FORMAT = 2  # 2: the target field (plane 5, scalar 1) replaced the share field


@dataclass(frozen=True)
class Rollout:
    """One flight: the actions in the order they were taken (UAV ``t mod n`` takes action ``t``)."""

    actions: list[int]
    fallback_moves: int

    @property
    def total_actions(self) -> int:
        return len(self.actions)


def default_stall(layout: Map) -> int:
    """Actions without a new cell after which the fallback takes a UAV over: a map crossing,
    ``height + width`` or, on a map whose walls make some shortest path longer, the longest
    shortest path (:func:`~uavswarm.algorithms.generalist.paths.diameter`; an upper bound on it
    above 4,096 free cells), so that a UAV flying a shortest path to far work is never taken for
    a stalled one."""
    return max(layout.height + layout.width, paths.diameter(layout))


def flight_budget(layout: Map, stall: int | None = None) -> tuple[int, int]:
    """The fallback's ``stall`` (:func:`default_stall` unless given) and a flight's action
    budget: between two newly covered cells each UAV flies at most ``stall`` actions before the
    fallback takes it over and then at most ``free`` to an uncovered cell (a bound, never
    reached)."""
    stall = default_stall(layout) if stall is None else stall
    return stall, layout.free_cells * len(layout.starts) * (stall + layout.free_cells) + 1


def fly_policy(
    net: torch.nn.Module,
    layout: Map,
    rollouts: int = 1,
    temperature: float | torch.Tensor = 0.0,
    generator: torch.Generator | None = None,
    stall: int | None = None,
    deadline: Callable[[], bool] | None = None,
) -> list[Rollout]:
    """Fly ``rollouts`` flights of ``net`` over ``layout`` (see the module docstring).

    ``deadline()`` true stops the flights still in the air: only those already complete are
    returned (so a search honours its time limit); without it every flight is flown to the end.
    """
    check_swarm(net, layout)
    stall, budget = flight_budget(layout, stall)
    n = len(layout.starts)
    if flies_alone(layout):
        return _fly_window(net, layout, rollouts, temperature, generator, stall, budget, deadline)
    env = TurnCoverageEnv(
        lambda k: layout,
        rollouts,
        layout.height,
        layout.width,
        n,
        radius=net.radius,
        max_actions=lambda *_: budget,
    )
    td = env.reset()
    rows = torch.arange(rollouts)
    taken: list[torch.Tensor] = []
    fallback = torch.zeros(rollouts, dtype=torch.long)
    length = torch.full((rollouts,), -1, dtype=torch.long)
    with torch.no_grad():
        for t in range(budget):
            uav = env.turn if net.per_uav else None
            q = net(td["observation"], td["scalars"], uav).masked_fill(~td["action_mask"], float("-inf"))
            if torch.is_tensor(temperature) or temperature > 0:
                scale = torch.as_tensor(temperature, dtype=q.dtype).reshape(-1, 1)
                action = torch.multinomial(torch.softmax(q / scale, -1), 1, generator=generator)[:, 0]
            else:
                action = q.argmax(-1)
            stalled = env.streak[rows, env.turn] >= stall
            if stalled.any():
                action = torch.where(stalled, env.shortest_moves(), action)
                fallback += (stalled & (length < 0)).long()
            taken.append(action)
            td = env.step(td.set("action", action))["next"]
            ended = td["terminated"][:, 0] & (length < 0)
            length[ended] = t + 1
            if (length >= 0).all() or (deadline is not None and deadline()):
                break
    if deadline is not None:
        return [Rollout(r.actions, r.fallback_moves) for r in _complete(taken, length, fallback)]
    if (length < 0).any():
        raise UavswarmError(f"{layout.name}: the policy did not cover the map in {budget} actions")
    return _complete(taken, length, fallback)


def check_swarm(net: torch.nn.Module, layout: Map) -> None:
    """Refuse a network per UAV (a local fine-tuning's) on a map with another number of UAVs."""
    if net.per_uav and net.uavs != len(layout.starts):
        raise UavswarmError(
            f"{layout.name}: the checkpoint holds one network for each of {net.uavs} UAVs (tune_mode=local), "
            f"the map has {len(layout.starts)}"
        )


def flies_alone(layout: Map) -> bool:
    """Whether ``layout``'s flights fly one after the other without the environment."""
    return layout.free_cells <= flight.MAX_FREE_CELLS


# the temperatures of the search's flights, from nearly greedy to one action per unit of Q
SEARCH_TEMPERATURES = (0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5)
SEARCH_TOGETHER = 8  # flights in the air at once: one network call scores all their moves
# what the search's flights do, in turn: drawn whole; the best flight's first t actions (t
# uniform below its length), the rest drawn; the best flight with one move changed, the rest greedy
SEARCH_KINDS = ("whole", "redraw", "branch")
OPENING_STATES = 256  # the search first flies greedily from every distinct opening, as deep as this many
OPENING_WORK = 25_600  # ... and at most this many over the map's free cells (256 up to 100 free cells)


def search_alone(
    net: torch.nn.Module,
    layout: Map,
    rollouts: int,
    temperatures: tuple[float, ...],
    generator: torch.Generator,
    deadline: Callable[[], bool],
    together: int = SEARCH_TOGETHER,
    kinds: tuple[str, ...] = SEARCH_KINDS,
    endgame: bool = True,
    opening: int = OPENING_STATES,
) -> tuple[Rollout, Rollout, int]:
    """``planner=policy``'s flights where :func:`flies_alone`, all from one distance matrix: the
    greedy flight, then up to ``rollouts`` more, ``together`` at a time, until ``deadline()``. With
    several UAVs the first are the greedy completions of the map's :func:`openings` (at most
    ``opening`` of them, and at most :data:`OPENING_WORK` over its free cells; ``opening=0``: none):
    the first moves of the UAVs side by side, which a one-move change cannot rearrange (only when
    there are flights to fly). Then flight ``i`` is of kind ``SEARCH_KINDS[i mod 3]``: drawn whole,
    or a redraw of the best flight's end (each at temperature ``temperatures[(i // 3) mod len]``),
    or a branch of the best flight (:func:`branches`, the next in turn) flown greedily after the
    changed move. The best flight is the one with the fewest actions among those whose batch has
    landed; a flight is given up as soon as it cannot land in fewer actions than the best flight
    (:func:`~uavswarm.algorithms.generalist.flight.fly_many`'s ``bound``). The greedy flight, the
    best flight and the number of flights flown to their end or given up. It stops early when the
    best flight reaches the lower bound from the starts
    (:meth:`~uavswarm.algorithms.generalist.flight.WindowFlight.least_actions_left`): it is optimal.
    With ``endgame`` (the default), once every branch of the best flight has flown and none is
    shorter (a local optimum of the one-move changes), the endgame
    (:class:`~uavswarm.algorithms.generalist.endgame.Endgame`) flies its end again by exact
    search where that is shorter, and the branches of the shortened flight follow; its fixed
    node budget keeps the search the same on every run.
    ``kinds=("branch",)`` flies branches alone: a local search over one-move changes of the
    greedy flight, each completed greedily (the best of each batch that is shorter becomes the
    best flight: a rollout policy in Bertsekas' sense, never worse than the greedy flight), which
    stops once every branch of its best flight is flown (no openings)."""
    check_swarm(net, layout)
    window = flight.WindowFlight(layout, net.radius)
    floor = window.least_actions_left()  # no flight has fewer actions
    stall, budget = flight_budget(layout)
    flown = flight.fly(net, window, stall, budget)
    if flown is None:
        raise UavswarmError(f"{layout.name}: the policy did not cover the map in {budget} actions")
    finisher = Endgame(window) if endgame else None

    def finished(found: Rollout) -> Rollout:
        """A new best flight, its end shortened by the endgame where it can be."""
        if finisher is None or found.total_actions <= floor:
            return found
        actions = finisher.shorten(found.actions, deadline)
        if len(actions) == found.total_actions:
            return found
        return Rollout(actions, flight.fly_prefix(window, actions, stall))

    greedy = best = Rollout(*flown)
    polished = finisher is None  # whether the endgame has had the best flight
    twins = [window] + [window.twin() for _ in range(together - 1)]
    pending = branches(window, best.actions, stall, generator)
    only_branches = tuple(kinds) == ("branch",)
    most = min(opening, OPENING_WORK // layout.free_cells)  # an opening's flight costs more the larger the map
    # no openings for a plan of the greedy flight alone (rollouts=0): nothing would fly them
    queue = openings(window, stall, most) if rollouts and most and window.n > 1 and not only_branches else []
    queue.reverse()  # popped from the end: the first opening first
    count = started = 0
    while started < rollouts and best.total_actions > floor and not deadline():
        if not pending and not polished:  # no one-move change shortens the best flight: the endgame's turn
            polished, shorter = True, finished(best)
            if shorter is not best:
                best, pending = shorter, branches(window, shorter.actions, stall, generator)
            continue
        if only_branches and not pending:
            break
        temps, prefixes = [], []
        for i in range(started, min(started + len(twins), rollouts)):
            kind = kinds[i % len(kinds)]
            if only_branches and not pending:
                break
            if queue:
                prefixes.append(queue.pop())
                temps.append(0.0)
                continue
            if kind == "branch" and pending:
                t, move = pending.pop()
                prefixes.append([*best.actions[:t], move])
                temps.append(0.0)
                continue
            cut = int(torch.randint(len(best.actions), (1,), generator=generator)) if kind != "whole" else 0
            prefixes.append(best.actions[:cut])
            temps.append(temperatures[(i // len(kinds)) % len(temperatures)])
        started += len(temps)
        batch = flight.fly_many(
            net, twins[: len(temps)], stall, budget, temps, generator, deadline, prefixes, best.total_actions
        )
        landed = [done for done in batch if done]
        # every flight of the batch ended (landed or given up) unless the deadline cut it short
        count += len(landed) if deadline() else len(batch)
        shortest = min(landed, key=lambda done: len(done[0]), default=None)
        if shortest is not None and len(shortest[0]) < best.total_actions:
            best, polished = Rollout(*shortest), finisher is None
            pending = branches(window, best.actions, stall, generator)
    return greedy, best, count + 1


def branches(
    window: flight.WindowFlight, actions: list[int], stall: int, generator: torch.Generator
) -> list[tuple[int, int]]:
    """The one-move changes of the flight ``actions``, as ``(t, move)``: its first ``t`` actions,
    then ``move``, another valid move of the acting UAV, for every ``t`` where that UAV is not
    stalled (there the fallback decides), in an order drawn from ``generator`` (taken from the
    end). Leaves ``window`` restarted."""
    window.restart()
    choices = []
    for t, action in enumerate(actions):
        if window.streak[window.turn] < stall:
            valid = window.valid[window.pos[window.turn]]
            choices += [(t, other) for other in range(len(valid)) if valid[other] and other != action]
        window.step(action)
    window.restart()
    order = torch.randperm(len(choices), generator=generator).tolist()
    return [choices[k] for k in order]


def openings(window: flight.WindowFlight, stall: int, most: int) -> list[list[int]]:
    """The first actions of every distinct way to open the flight, as deep as there are at most
    ``most`` of them: breadth-first over valid moves (the fallback's where a UAV is stalled), one
    prefix per state (UAV positions, covered cells, turn) reached, in the order found. A prefix
    that covers the map is kept and not extended. Leaves ``window`` restarted."""
    level: list[list[int]] = [[]]
    while True:
        deeper, seen = [], set()
        for prefix in level:
            flight.fly_prefix(window, prefix, stall)
            if window.left == 0:
                deeper.append(prefix)
                continue
            here = window.pos[window.turn]
            if window.streak[window.turn] >= stall:
                window.observe()
                moves = [window.shortest_move()]
            else:
                moves = [a for a in range(len(window.valid[here])) if window.valid[here, a]]
            for action in moves:
                flight.fly_prefix(window, [*prefix, action], stall)
                state = (window.pos.tobytes(), window.uncovered.tobytes(), window.turn)
                if state not in seen:
                    seen.add(state)
                    deeper.append([*prefix, action])
        if len(deeper) > most or deeper == level:
            window.restart()
            return level
        level = deeper


def _fly_window(net, layout, rollouts, temperature, generator, stall, budget, deadline) -> list[Rollout]:
    """:func:`fly_policy`'s flights one after the other, without the environment."""
    if torch.is_tensor(temperature):
        temperatures = temperature.reshape(-1).expand(rollouts).tolist()
    else:
        temperatures = [float(temperature)] * rollouts
    window = flight.WindowFlight(layout, net.radius)  # its distance matrix serves every flight
    flights = []
    for temp in temperatures:
        flown = flight.fly(net, window, stall, budget, temp, generator, deadline)
        if flown is None:
            if deadline is not None and deadline():
                break
            raise UavswarmError(f"{layout.name}: the policy did not cover the map in {budget} actions")
        flights.append(Rollout(*flown))
    return flights


def _complete(taken: list[torch.Tensor], length: torch.Tensor, fallback: torch.Tensor) -> list[Rollout]:
    """The flights that covered the map, from the actions taken by all of them."""
    sequence = torch.stack(taken, 1)  # [B, T]
    return [Rollout(sequence[b, : length[b]].tolist(), int(fallback[b])) for b in range(len(length)) if length[b] >= 0]


def save_weights(path: Path, net: torch.nn.Module, info: dict) -> None:
    """Write ``net``'s weights, its settings and ``info`` (plain values) for :func:`load_weights`."""
    tmp = path.with_name(path.name + ".tmp")
    state = {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}
    torch.save(
        {"format": WEIGHTS_FORMAT, "kind": "generalist", "settings": net.settings(), "state": state, **info}, tmp
    )
    tmp.replace(path)


def load_weights(path: str | Path, device: str = "cpu"):
    """The network saved at ``path`` (weights only: a crafted file runs no code), and its info."""
    from uavswarm.algorithms.generalist.net import LocalQNets, WindowQNet

    path = Path(path)
    if not path.is_file():
        raise UavswarmError(f"policy checkpoint {'not found' if not path.exists() else 'is not a file'}: {path}")
    saved = read_torch_file(path, "policy checkpoint", device)
    if not isinstance(saved, dict) or saved.get("kind") != "generalist":
        raise UavswarmError(f"{path}: not a generalist policy checkpoint of this version of uavswarm")
    if saved.get("format") != WEIGHTS_FORMAT:
        raise UavswarmError(
            f"{path}: not a generalist policy checkpoint of this version of uavswarm (weights format "
            f"{saved.get('format')!r}, this version reads {WEIGHTS_FORMAT}: train them again, make generalist)"
        )
    try:
        settings, state = saved["settings"], saved["state"]
        kind = LocalQNets if "uavs" in settings else WindowQNet
        if not (type(settings.get("radius")) is int and settings["radius"] >= 1):  # no tensor's shape shows it
            raise ValueError(f"the window's radius must be a positive integer, got {settings.get('radius')!r}")
        with torch.device("meta"):  # the shapes the settings declare, before anything is allocated
            shapes = {k: tuple(v.shape) for k, v in kind(**settings).state_dict().items()}
        if shapes != {k: tuple(v.shape) for k, v in state.items()}:
            raise ValueError(f"its tensors do not match the network its settings declare ({settings})")
        if not all(torch.isfinite(v).all() for v in state.values()):
            raise ValueError("its weights hold NaN or infinity")
        net = kind(**settings)
        net.load_state_dict(state)
    except (KeyError, TypeError, RuntimeError, ValueError, AttributeError) as error:
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise UavswarmError(f"{path}: incompatible policy checkpoint ({first[:200]})") from None
    net.to(device).eval()
    info = {k: v for k, v in saved.items() if k not in ("format", "kind", "settings", "state")}
    return net, info
