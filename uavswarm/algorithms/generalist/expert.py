"""Expert iteration over random maps (``method=expert``): the search distilled into the generalist.

The DQN stage (:mod:`~uavswarm.algorithms.generalist.trainer`) learns a policy that flies about
as well as its teacher, a hand-written rule. ``planner=policy``'s search, guided by that policy,
finds much shorter flights; this stage teaches the policy those flights, on maps it then never
sees again. Round ``k`` draws map ``k`` of its own stream of training maps
(:class:`~uavswarm.algorithms.generalist.maps.TrainingMaps`, tag :data:`EXPERT_MAPS`: never a
suite map, and not the DQN stage's maps), lets the search
(:func:`~uavswarm.algorithms.generalist.policy.search_alone`, ``expert_flights`` flights, no time
limit, so a round is the same on every run) fly it with the current network, and adds every state
of its best flight, with the move taken there, to a FIFO memory of ``buffer_size`` states
(TorchRL's ``TensorDictReplayBuffer``). Then ``expert_updates`` Adam steps of DQfD's large-margin
loss (:func:`~uavswarm.algorithms.generalist.trainer.margin_loss`) on ``batch_size`` states drawn
uniformly from the memory. Imitating the whole memory, not the last map alone, keeps what earlier
maps taught (as DAgger aggregates its data sets). This is expert iteration, as in AlphaZero or
ExIt, with the policy-guided sampling search as the expert and no value head; the fine-tuning on
one map (:mod:`~uavswarm.algorithms.generalist.tuning`) is the same loop on a single map.

Every ``expert_eval_every`` rounds (and before the first) the greedy policy flies the validation
maps; the weights with the fewest total actions per free cell there are kept as
``generalist.pt``, so the stage can only keep the starting weights or better ones. A checkpoint
at every evaluation, and at SIGINT/SIGTERM after the round in flight, holds the network, the
optimiser, the memory, both random streams and the history, so a stopped run resumes exactly.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from pathlib import Path

import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from tqdm import tqdm

from uavswarm.algorithms.generalist.config import GeneralistConfig
from uavswarm.algorithms.generalist.maps import TrainingMaps
from uavswarm.algorithms.generalist.policy import SEARCH_KINDS, SEARCH_TEMPERATURES, search_alone
from uavswarm.algorithms.generalist.trainer import (
    SUMMARY_FILE,
    evaluate_and_keep,
    log_entry,
    make_net,
    margin_loss,
    refuse_other_config,
)
from uavswarm.algorithms.generalist.tuning import flight_states
from uavswarm.results import write_json_atomic
from uavswarm.rl.checkpoint import CHECKPOINT_FILE, load_checkpoint, save_checkpoint
from uavswarm.rl.stopping import StopsOnSignal

EXPERT_MAPS = 12  # the stream tag of this stage's training maps (the DQN stage's is 11)
EXPERT_SEARCHES = {"branch": ("branch",), "all": SEARCH_KINDS}  # expert_search: the search's flight kinds


class ExpertIteration(StopsOnSignal):
    """One expert-iteration run into ``out_dir`` (see the module docstring), resumed from its
    checkpoint when one is there."""

    def __init__(self, cfg: GeneralistConfig, out_dir: Path):
        self.cfg, self.out_dir, self.logger = cfg, Path(out_dir), None
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.maps = TrainingMaps(cfg.seed, cfg.min_size, cfg.max_size, cfg.max_uavs, cfg.max_density, EXPERT_MAPS)
        self.net = make_net(cfg)
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)
        self.memory = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size), batch_size=cfg.batch_size)
        self.generator = torch.Generator().manual_seed(cfg.seed)  # the search's draws
        torch.manual_seed(cfg.seed)  # the memory's draws
        self.step = 0  # rounds (maps) done
        self.best = math.inf
        self.history: list[dict] = []
        self.seconds = 0.0
        self.checkpoint_path = self.out_dir / CHECKPOINT_FILE
        if self.checkpoint_path.exists():
            self.load(load_checkpoint(self.checkpoint_path))

    def state_dict(self) -> dict:
        return {
            "config": asdict(self.cfg),
            "step": self.step,
            "best": self.best,
            "history": self.history,
            "seconds": self.seconds,
            "net": self.net.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "memory": self.memory.state_dict(),
            "generator": self.generator.get_state(),
            "torch_rng": torch.get_rng_state(),
        }

    def load(self, state: dict) -> None:
        refuse_other_config(state["config"], self.cfg, self.checkpoint_path)
        self.step, self.best, self.seconds = int(state["step"]), float(state["best"]), float(state["seconds"])
        self.history = list(state["history"])
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.memory.load_state_dict(state["memory"])
        self.generator.set_state(state["generator"])
        torch.set_rng_state(state["torch_rng"])

    def round(self) -> dict:
        """Search map ``step`` with the current network, add its best flight to the memory and
        imitate the memory; the round's history entry."""
        cfg = self.cfg
        layout = self.maps(self.step)
        self.net.eval()
        greedy, best, flown = search_alone(
            self.net,
            layout,
            cfg.expert_flights,
            SEARCH_TEMPERATURES,
            self.generator,
            lambda: False,
            kinds=EXPERT_SEARCHES[cfg.expert_search],
        )
        self.memory.extend(flight_states(layout, self.net.radius, best.actions))
        self.net.train()
        for _ in range(cfg.expert_updates):
            loss = margin_loss(self.net, self.memory.sample(), cfg.margin)
            self.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.net.parameters(), cfg.grad_clip)
            self.optimizer.step()
        self.net.eval()
        return {
            "step": self.step + 1,
            "free_cells": layout.free_cells,
            "uavs": len(layout.starts),
            "greedy_per_cell": greedy.total_actions / layout.free_cells,
            "search_per_cell": best.total_actions / layout.free_cells,
            "flights": flown,
            "imitation_loss": float(loss.detach()),
        }

    def run(self) -> dict:
        """Run to ``cfg.expert_maps`` rounds; the summary written to ``training.json``."""
        cfg = self.cfg
        progress = tqdm(total=cfg.expert_maps, initial=self.step, desc="maps", disable=not cfg.progress)
        started = time.perf_counter() - self.seconds
        with self.stop_signals(), progress:
            if self.step == 0 and not self.history:
                evaluate_and_keep(self)  # the starting weights: kept unless the stage betters them
            while self.step < cfg.expert_maps:
                entry = self.round()
                self.step += 1
                self.history.append(entry)
                log_entry(self.logger, entry)
                progress.update(1)
                evaluated = self.step % cfg.expert_eval_every == 0 or self.step == cfg.expert_maps
                if evaluated:
                    evaluate_and_keep(self)
                if evaluated or self.stop_signal is not None:
                    self.seconds = time.perf_counter() - started
                    save_checkpoint(self.checkpoint_path, self.state_dict())
                if self.stop_signal is not None:
                    raise self.interrupted(f"after map {self.step}", self.checkpoint_path)
        self.seconds = time.perf_counter() - started
        summary = {
            "config": asdict(cfg),
            "steps": self.step,
            "seconds": self.seconds,
            "best_validation_actions_per_cell": self.best,
            "history": self.history,
        }
        write_json_atomic(self.out_dir / SUMMARY_FILE, summary)
        self.checkpoint_path.unlink(missing_ok=True)
        return summary
