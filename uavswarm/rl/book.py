"""Episode bookkeeping: the running figures of every environment row's episode and the records
of the finished ones (what ``results.json`` lists per episode)."""

from __future__ import annotations

import math
import time

import torch
from tensordict import TensorDict

from uavswarm.errors import UavswarmError


def _finite(value: float) -> float | None:
    """``None`` for a diverged (non-finite) figure: results.json is strict JSON."""
    return value if math.isfinite(value) else None


class EpisodeBook:
    """Per-row running figures of the current episode and the records of finished ones.

    Args:
        rows: environment rows (one per seed for the paper's learners).
        n_uavs: UAVs per row.
        max_cycles: the longest episode.
        episodes: a row is ``finished`` after this many episodes (``None``: never).
        device: where the ``finished`` flags live.
    """

    def __init__(self, rows: int, n_uavs: int, max_cycles: int, episodes: int | None = None, device="cpu"):
        S, n = rows, n_uavs
        self.n_uavs, self.episodes = n_uavs, episodes
        self.episode = [0] * S
        self.records: list[list[dict]] = [[] for _ in range(S)]
        self.plans: list[dict[int, list[list[int]]]] = [{} for _ in range(S)]
        self.finished = torch.zeros(S, dtype=torch.bool, device=device)  # beside the env's flags
        self.returns = torch.zeros(S, dtype=torch.float64)
        self.loss_sum = torch.zeros(S, dtype=torch.float64)
        self.loss_count = torch.zeros(S, dtype=torch.long)
        self.started = [time.perf_counter()] * S
        self.actions = torch.zeros(S, max_cycles, n, dtype=torch.long)  # [S, cycle, uav]
        self.acted = torch.zeros(S, max_cycles, n, dtype=torch.bool)

    def record_action(self, uav: int, cycle: torch.Tensor, action: torch.Tensor, reward, rows) -> None:
        """Note UAV ``uav``'s action and reward ``[S]`` for the rows in ``rows``."""
        cycle, action, reward, rows = cycle.cpu(), action.cpu(), reward.cpu(), rows.cpu()
        idx = rows.nonzero().flatten()
        self.actions[idx, cycle[idx], uav] = action[idx]
        self.acted[idx, cycle[idx], uav] = True
        self.returns += torch.where(rows, reward.double(), 0.0)

    def record_loss(self, loss: torch.Tensor, rows: torch.Tensor) -> None:
        """Add the losses ``[S, k]`` of the networks that trained (``rows`` ``[S, k]``)."""
        loss, rows = loss.cpu(), rows.cpu()
        self.loss_sum += torch.where(rows, loss.double(), 0.0).sum(1)
        self.loss_count += rows.long().sum(1)

    def end_episodes(self, rows: torch.Tensor, final: TensorDict, epsilon: torch.Tensor) -> list[tuple]:
        """Close the episodes of the rows in ``rows``: ``(row, record, agent-steps/s)`` each.

        The rate is wall-clock and goes to TensorBoard only: ``results.json`` stays reproducible.
        """
        closed = []
        final = final.cpu()
        for s in rows.nonzero().flatten().tolist():
            cycles = int(final["cycles"][s])
            acted = self.acted[s, :cycles]
            plan = [self.actions[s, :cycles, i][acted[:, i]].tolist() for i in range(self.n_uavs)]
            seconds = time.perf_counter() - self.started[s]
            record = {
                "episode": self.episode[s],
                "total_actions": int(final["total_actions"][s]),
                "cycles": cycles,
                "covered": bool(final["terminated"][s]),
                "coverage": float(final["coverage"][s]),
                "invalid_actions": int(final["invalid_actions"][s]),
                "return": float(self.returns[s]),
                "epsilon": float(epsilon[s]),
                "loss": _finite(float(self.loss_sum[s] / max(int(self.loss_count[s]), 1))),
            }
            self.records[s].append(record)
            self.plans[s][self.episode[s]] = plan
            self.episode[s] += 1
            self.finished[s] = self.episodes is not None and self.episode[s] >= self.episodes
            self.returns[s] = self.loss_sum[s] = 0.0
            self.loss_count[s] = 0
            self.actions[s] = 0
            self.acted[s] = False
            self.started[s] = time.perf_counter()
            closed.append((s, record, record["total_actions"] / max(seconds, 1e-9)))
        return closed

    _TENSORS = ("finished", "returns", "loss_sum", "loss_count", "actions", "acted")

    def state_dict(self) -> dict:
        """Everything but the wall-clock start times (which only feed TensorBoard's rates)."""
        return {
            "episode": list(self.episode),
            "records": [list(r) for r in self.records],
            "plans": [dict(p) for p in self.plans],
            **{name: getattr(self, name).clone() for name in self._TENSORS},
        }

    def load_state_dict(self, state: dict) -> None:
        for name in self._TENSORS:
            mine = getattr(self, name)
            if state[name].shape != mine.shape:
                raise UavswarmError(
                    f"checkpoint does not match this run: episode book {name} is {tuple(state[name].shape)}, "
                    f"expected {tuple(mine.shape)}"
                )
            mine.copy_(state[name])
        self.episode = list(state["episode"])
        self.records = [list(r) for r in state["records"]]
        self.plans = [dict(p) for p in state["plans"]]
        self.started = [time.perf_counter()] * len(self.episode)
