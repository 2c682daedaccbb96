"""Fine-tuning the generalist on one map by search and imitation (``tune_method=search``).

A round: ``planner=policy``'s search (:func:`~uavswarm.algorithms.generalist.policy.search_alone`,
its openings and endgame included, ``tune_flights`` flights, no time limit, so a round is the same
on every run) flies the map with the current network; the shortest flight found in any round so far
is then imitated for ``tune_updates`` Adam steps of DQfD's large-margin loss
(:func:`~uavswarm.algorithms.generalist.trainer.margin_loss`) on all its states, so that the
network's greedy flight becomes that flight. The next round's search starts from there: its branches
and redraws leave the best flight where the tuned network now acts differently from the generalist,
and find what the zero-shot search, bound to the generalist's moves, cannot. This is expert
iteration on a single map with the policy-guided search as the expert. With ``tune_polish=K``
(``K > 0``) a round whose search found a flight shorter than the best so far (and above the lower
bound from the starts) first polishes it by ``planner=improve``'s route local search (the function
the entry point hands in, :func:`uavswarm.planners.policy.polish_flight`: cells moved between the
UAVs' routes and each route reordered, then ``K`` kicks, no time limit), and the polished flight,
where shorter, is the one imitated: the expert is then the search and a classical local search
together. It stops after
``tune_rounds`` rounds, or after ``tune_patience`` rounds in a row without a shorter flight. With
``tune_mode=local`` every UAV flies its own copy of the generalist
(:class:`~uavswarm.algorithms.generalist.net.LocalQNets`, the paper's local mode), and each copy
imitates only its own UAV's moves of the best flight.

TorchRL has no search-and-imitate loop; the pieces are the generalist's own search and the
margin loss the DQN trainer already adds to TorchRL's ``DQNLoss``. The weights whose greedy flight
of the map is the shortest are kept as ``generalist.pt`` (so ``planner=policy checkpoint=...``
flies it); a checkpoint after every round holds the network, the optimiser, the search's random
stream and the history, so a stopped run resumes exactly.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from uavswarm.algorithms.generalist import flight
from uavswarm.algorithms.generalist.config import GeneralistConfig
from uavswarm.algorithms.generalist.net import LocalQNets
from uavswarm.algorithms.generalist.policy import (
    SEARCH_TEMPERATURES,
    Rollout,
    flies_alone,
    flight_budget,
    fly_policy,
    save_weights,
    search_alone,
)
from uavswarm.algorithms.generalist.trainer import (
    SUMMARY_FILE,
    WEIGHTS_FILE,
    log_entry,
    make_net,
    margin_loss,
    refuse_other_config,
)
from uavswarm.errors import UavswarmError
from uavswarm.results import write_json_atomic
from uavswarm.rl.checkpoint import CHECKPOINT_FILE, load_checkpoint, save_checkpoint
from uavswarm.rl.stopping import StopsOnSignal
from uavswarm.task.maps import Map
from uavswarm.task.suite import case

# (map, flight's actions, kicks, seed) -> a flight as short or shorter: the entry point hands in
# planners.policy.polish_flight (the algorithms do not import the planners)
Polish = Callable[[Map, list[int], int, int], list[int]]


def flight_states(layout, radius: int, actions: list[int]) -> TensorDict:
    """Every state of the flight ``actions`` as the network sees it, with the move taken there as
    ``teacher`` (the key :func:`margin_loss` reads) and the UAV that took it as ``uav``."""
    window = flight.WindowFlight(layout, radius)
    seen, uavs = [], []
    for action in actions:
        seen.append(window.observe())
        uavs.append(window.turn)
        window.step(action)
    return TensorDict(
        {
            "observation": torch.from_numpy(np.stack([w for w, _, _ in seen])),
            "scalars": torch.from_numpy(np.stack([s for _, s, _ in seen])),
            "action_mask": torch.from_numpy(np.stack([v for _, _, v in seen])),
            "teacher": torch.tensor(actions, dtype=torch.long),
            "uav": torch.tensor(uavs, dtype=torch.long),
        },
        batch_size=[len(actions)],
    )


class SearchTuning(StopsOnSignal):
    """One search-and-imitation fine-tuning run into ``out_dir`` (see the module docstring),
    resumed from its checkpoint when one is there."""

    def __init__(self, cfg: GeneralistConfig, out_dir: Path, polish: Polish | None = None):
        if not cfg.init:
            raise UavswarmError("tune_method=search fine-tunes given weights: set init=FILE (e.g. the shipped one)")
        if cfg.tune_polish and polish is None:
            raise UavswarmError("tune_polish: no route local search was given to polish the flights with")
        self.cfg, self.out_dir, self.logger, self.polish = cfg, Path(out_dir), None, polish
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.layout = case(cfg.tune_map).layout()
        if not flies_alone(self.layout):  # search_alone's maps
            raise UavswarmError(f"tune_method=search: {cfg.tune_map} has more than {flight.MAX_FREE_CELLS} free cells")
        self.net = make_net(cfg)
        self.floor = flight.WindowFlight(self.layout, self.net.radius).least_actions_left()  # no flight is shorter
        if cfg.tune_mode == "local":
            self.net = LocalQNets.from_shared(self.net, len(self.layout.starts))
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)
        self.generator = torch.Generator().manual_seed(cfg.seed)
        self.step = 0  # rounds done
        self.stale = 0  # rounds in a row without a shorter flight
        self.best: Rollout | None = None
        self.kept = None  # total actions of the kept weights' greedy flight
        self.history: list[dict] = []
        self.seconds = 0.0
        self.checkpoint_path = self.out_dir / CHECKPOINT_FILE
        if self.checkpoint_path.exists():
            self.load(load_checkpoint(self.checkpoint_path))

    def state_dict(self) -> dict:
        return {
            "config": asdict(self.cfg),
            "step": self.step,
            "stale": self.stale,
            "best": None if self.best is None else [self.best.actions, self.best.fallback_moves],
            "kept": self.kept,
            "history": self.history,
            "seconds": self.seconds,
            "net": self.net.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "generator": self.generator.get_state(),
        }

    def load(self, state: dict) -> None:
        refuse_other_config(state["config"], self.cfg, self.checkpoint_path)
        self.step, self.stale, self.kept = int(state["step"]), int(state["stale"]), state["kept"]
        self.best = None if state["best"] is None else Rollout(list(state["best"][0]), int(state["best"][1]))
        self.history, self.seconds = list(state["history"]), float(state["seconds"])
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.generator.set_state(state["generator"])

    def round(self) -> dict:
        """Search with the current network, imitate the best flight so far, keep the weights if
        their greedy flight is the shortest yet; the round's history entry."""
        cfg, layout = self.cfg, self.layout
        self.net.eval()
        greedy, found, flown = search_alone(
            self.net, layout, cfg.tune_flights, SEARCH_TEMPERATURES, self.generator, lambda: False
        )
        searched = found.total_actions
        new = self.best is None or searched < self.best.total_actions
        if cfg.tune_polish and new and searched > self.floor:  # at the floor nothing is shorter
            found = self.polished(found)
        if self.best is None or found.total_actions < self.best.total_actions:
            self.best, self.stale = found, 0
        else:
            self.stale += 1
        batch = flight_states(layout, self.net.radius, self.best.actions)
        self.net.train()
        for _ in range(cfg.tune_updates):
            loss = margin_loss(self.net, batch, cfg.margin)
            self.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.net.parameters(), cfg.grad_clip)
            self.optimizer.step()
        self.net.eval()
        tuned = fly_policy(self.net, layout)[0]
        if self.kept is None or tuned.total_actions < self.kept:
            self.kept = tuned.total_actions
            row = {"case": cfg.tune_map, "total_actions": tuned.total_actions, "fallback_moves": tuned.fallback_moves}
            save_weights(self.out_dir / WEIGHTS_FILE, self.net, {"step": self.step + 1, "validation": [row]})
        return {
            "step": self.step + 1,
            "search_greedy_total_actions": greedy.total_actions,
            "search_best_total_actions": searched,
            "polished_total_actions": found.total_actions,
            "best_total_actions": self.best.total_actions,
            "tuned_greedy_total_actions": tuned.total_actions,
            "tuned_greedy_fallback_moves": tuned.fallback_moves,
            "flights": flown,
            "imitation_loss": float(loss.detach()),
        }

    def polished(self, found: Rollout) -> Rollout:
        """The search's new best flight polished by the route local search (``tune_polish`` kicks
        from the stream ``seed + round``, so the search's own stream is untouched and a polish
        that finds nothing shorter leaves the run as it was without it), or ``found``."""
        actions = self.polish(self.layout, found.actions, self.cfg.tune_polish, self.cfg.seed + self.step)
        if len(actions) >= found.total_actions:
            return found
        window = flight.WindowFlight(self.layout, self.net.radius)
        return Rollout(actions, flight.fly_prefix(window, actions, flight_budget(self.layout)[0]))

    def run(self) -> dict:
        """Fine-tune to ``cfg.tune_rounds`` rounds (or patience); the summary written to ``training.json``."""
        cfg = self.cfg
        started = time.perf_counter() - self.seconds
        with self.stop_signals():
            while self.step < cfg.tune_rounds and not (cfg.tune_patience and self.stale >= cfg.tune_patience):
                entry = self.round()
                self.step += 1
                self.seconds = time.perf_counter() - started
                entry["seconds"] = self.seconds
                self.history.append(entry)
                log_entry(self.logger, entry)
                if cfg.progress:
                    print(
                        f"round {self.step}: best flight {self.best.total_actions} actions, "
                        f"tuned greedy {entry['tuned_greedy_total_actions']}, {self.seconds:.0f} s",
                        flush=True,
                    )
                save_checkpoint(self.checkpoint_path, self.state_dict())
                if self.stop_signal is not None:
                    raise self.interrupted(f"after round {self.step}", self.checkpoint_path)
        summary = {
            "config": asdict(cfg),
            "steps": self.step,
            "seconds": self.seconds,
            "tune_map": cfg.tune_map,
            "best_total_actions": self.best.total_actions,
            "best_fallback_moves": self.best.fallback_moves,
            "best_actions": self.best.actions,
            "tuned_greedy_total_actions": self.kept,
            "history": self.history,
        }
        write_json_atomic(self.out_dir / SUMMARY_FILE, summary)
        self.checkpoint_path.unlink(missing_ok=True)
        return summary
