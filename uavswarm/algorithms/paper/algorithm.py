"""The paper's learner in the experiment loop (docs/reproduction.md, "Training cadence").

As in the authors' code, the environment's UAVs act in turn (UAV 0, 1, ..., n-1 in each cycle,
all against the cycle-start snapshot); after each action that UAV's transition is stored and its
network (local) or the shared one (global) is fitted on the whole memory before the next UAV
decides. Epsilon decays after each episode of each seed.

Global mode steps the environment one UAV action at a time: the next UAV decides with the
shared network already fitted on the previous UAV's transition. Local mode steps whole cycles:
UAV ``i``'s network sees only UAV ``i``'s transitions, so fitting all of them after the cycle,
in one batched update, is the same computation.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential

from uavswarm.algorithms.paper.learner import PaperLearner
from uavswarm.results import best_episode
from uavswarm.rl.algorithm import Algorithm
from uavswarm.rl.book import EpisodeBook
from uavswarm.rl.buffers import SwarmMemories
from uavswarm.rl.config import TrainConfig
from uavswarm.rl.exploration import PerSeedEGreedy
from uavswarm.rl.outputs import greedy_rollouts
from uavswarm.rl.parts import N_ACTIONS, make_actor, make_env, make_qnet
from uavswarm.task.env import CoverageEnv


def env_options(cfg: TrainConfig) -> dict:
    """The fidelity switches that shape observations (``obstacle_marking``, ``positions_plane``,
    ``uav_identity``, ``next_state``)."""
    fid = cfg.fidelity
    return dict(
        own_position_plane=fid.uav_identity == "own_plane",
        mark_obstacles=fid.obstacle_marking == "after_first_cycle",
        position_trail=fid.positions_plane == "trail",
        solo_observation=fid.next_state == "own_move",
    )


def make_policy(cfg: TrainConfig, qnet, env: CoverageEnv):
    """Greedy over the swarm's networks, then per-seed epsilon-greedy over all 4 actions."""
    ex = cfg.model.exploration
    explorer = PerSeedEGreedy(cfg.seeds, N_ACTIONS, ex.epsilon, ex.decay, ex.floor)
    return TensorDictSequential(make_actor(qnet, masked=False), explorer.to(cfg.device)), explorer


def transition_of(data: TensorDict, uav: int) -> TensorDict:
    """UAV ``uav``'s transition ``[S]`` (its next state is set once it exists)."""
    nxt = data["next"]
    return TensorDict(
        {
            "observation": data["agents", "observation"][:, uav],
            "action": data["agents", "action"][:, uav],
            "next": {"reward": nxt["agents", "reward"][:, uav], "terminated": nxt["agents", "completes"][:, uav, None]},
        },
        batch_size=data.batch_size,
    )


class PaperAlgorithm(Algorithm):
    """The proposed system and puente2022 (``kind: paper``), with every fidelity switch."""

    def __init__(self, cfg: TrainConfig):
        super().__init__(cfg)
        n = cfg.n_uavs
        per_uav = cfg.mode == "global"
        self.steps_per_cycle = n if per_uav else 1
        self.episodes, self.episode_cycles = cfg.episodes, cfg.max_cycles
        self.env = make_env(cfg, env_options(cfg), per_uav_steps=per_uav)
        self.qnet = make_qnet(cfg, self.env, output=cfg.fidelity.output)
        self.policy, self.explorer = make_policy(cfg, self.qnet, self.env)
        self.learner = PaperLearner(self.qnet.mlp, cfg.model, cfg.fidelity, N_ACTIONS, map_plane=self.env.map_plane)
        collective = cfg.mode == "global" and cfg.fidelity.global_memory == "collective"
        obs_shape = self.env.full_observation_spec["agents", "observation"].shape[2:]
        self.memories = SwarmMemories(cfg.seeds, n, cfg.model.memory_size, obs_shape, collective, cfg.device)
        self.after_cycle = cfg.fidelity.next_state == "after_cycle"
        self.pending: list[tuple[int, TensorDict, torch.Tensor]] = []

    def on_step(self, step: int, data: TensorDict, book: EpisodeBook) -> None:
        nxt = data["next"]
        per_uav = self.steps_per_cycle > 1
        for i in self.acting_uavs(step):
            self.pending.append((i, transition_of(data, i), nxt["agents", "acted"][:, i] & ~book.finished))
        if self.after_cycle and step % self.steps_per_cycle:
            return  # the textbook next state exists only once the cycle is over
        key = ("agents", "observation") if self.after_cycle else ("agents", "solo_observation")
        memories, learner = self.memories, self.learner
        for i, transition, rows in self.pending:
            transition.set(("next", "observation"), nxt[key][:, i])
            memories.add(i, transition, rows)
            if per_uav and rows.any():  # the shared network: store, fit, then the next UAV's transition
                batch, mask = memories.batch(i)
                book.record_loss(learner.update(batch, mask, rows)[:, None], rows[:, None])
        if not per_uav:
            S, n = len(self.cfg.seeds), self.cfg.n_uavs
            rows = torch.stack([r for _, _, r in self.pending], dim=1)  # [S, n]
            if rows.any():
                batches = [memories.batch(i) for i in range(n)]
                batch = torch.stack([b for b, _ in batches], dim=1).reshape(S * n, -1)
                mask = torch.stack([m for _, m in batches], dim=1).reshape(S * n, -1)
                losses = learner.update(batch, mask, rows.reshape(-1)).reshape(S, n)
                book.record_loss(losses, rows)
        self.pending.clear()

    def on_episodes_end(self, ended: torch.Tensor, final: TensorDict, closed: list[tuple], book) -> list[tuple]:
        self.explorer.end_episode(ended)
        if self.cfg.mode == "global" and self.cfg.fidelity.global_net_reset == "every_episode":
            self.learner.recreate(ended & ~book.finished)
        return closed

    def finished(self, cycle: int, book: EpisodeBook) -> bool:
        return bool(book.finished.all())

    def final_runs(self, book: EpisodeBook) -> list[dict]:
        """Every episode, the best covering one, and a greedy rollout of the final networks."""
        env = make_env(self.cfg, env_options(self.cfg), per_uav_steps=False)
        policy, _ = make_policy(self.cfg, self.qnet, env)
        evaluations = greedy_rollouts(env, policy)
        return [
            {
                "seed": seed,
                "episodes": book.records[s],
                "best": best_episode(book.records[s], book.plans[s]),
                "eval": evaluations[s],
            }
            for s, seed in enumerate(self.cfg.seeds)
        ]
