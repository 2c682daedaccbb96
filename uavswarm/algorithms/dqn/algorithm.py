"""Beyond the paper: a DQN that learns short coverage paths, in the experiment loop.

The system (every part a documented option of ``conf/model/dqn.yaml``; the update in
:mod:`uavswarm.algorithms.dqn.learner`): large FIFO replay memories, invalid moves masked when
acting, exploring and in the target's max, a fourth observation plane marking the observing UAV
seen through an egocentric view, a reward that matches the metric (a cost per action, a bonus
per newly covered cell), shared by the swarm (``team_reward``), and ``envs_per_seed``
environments per seed, each with its own epsilon on a ladder from exploring to nearly greedy
(as Ape-X's actors). The greedy policy is evaluated during training and the best one kept:
``eval`` in ``results.json`` and ``networks.pt`` hold that policy.

UAVs decide simultaneously every cycle (the environment's lock-step semantics); each acting UAV
stores its transition to the true state after the cycle.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential

from uavswarm.algorithms.dqn.config import DQNConfig
from uavswarm.algorithms.dqn.learner import DQNLearner
from uavswarm.algorithms.dqn.memory import EpisodeMemories
from uavswarm.results import best_episode
from uavswarm.rl.algorithm import Algorithm
from uavswarm.rl.book import EpisodeBook
from uavswarm.rl.config import TrainConfig
from uavswarm.rl.exploration import PerSeedEGreedy
from uavswarm.rl.nets import SwarmQNetwork
from uavswarm.rl.outputs import greedy_rollouts
from uavswarm.rl.parts import N_ACTIONS, make_actor, make_env, make_qnet


def env_options(model: DQNConfig) -> dict:
    """Textbook observations (no obstacle marking, no trail) and the DQN's own reward."""
    return dict(
        own_position_plane=model.own_position_plane,
        mark_obstacles=False,
        position_trail=False,
        reward=model.reward,
        step_cost=model.step_cost,
        coverage_bonus=model.coverage_bonus,
        frontier_mask=model.explore == "frontier",
    )


def make_policy(cfg: TrainConfig, qnet: SwarmQNetwork, env):
    """Greedy over the masked Q-values, then epsilon-greedy per environment (set by the loop)."""
    model: DQNConfig = cfg.model
    prefer = ("agents", "frontier_mask") if model.explore == "frontier" else None
    explorer = PerSeedEGreedy(
        cfg.seeds,
        N_ACTIONS,
        model.epsilon_start,
        1.0,
        0.0,
        masked=model.masked,
        envs_per_seed=qnet.envs_per_seed,
        prefer_key=prefer,
    )
    return TensorDictSequential(make_actor(qnet, masked=model.masked), explorer.to(cfg.device)), explorer


def epsilon_at(model: DQNConfig, cycle: int, envs: int) -> torch.Tensor:
    """Each environment's epsilon ``[envs]`` after ``cycle`` cycles.

    A base value anneals linearly from ``epsilon_start`` to ``epsilon_end`` over
    ``epsilon_fraction`` of the budget; environment ``e`` of a seed uses
    ``base ** (1 + epsilon_spread * e / (envs - 1))``, a ladder from exploring to nearly greedy.
    """
    span = max(1.0, model.epsilon_fraction * model.frames)
    progress = min(1.0, cycle / span)
    base = model.epsilon_start + progress * (model.epsilon_end - model.epsilon_start)
    ladder = torch.arange(envs, dtype=torch.float64) / max(envs - 1, 1)
    return torch.tensor(base, dtype=torch.float64) ** (1.0 + model.epsilon_spread * ladder)


def episode_limit(cfg: TrainConfig) -> int:
    """Cycles of a training episode: ``model.episode_cycles``, or by default three times the
    cycles one free cell per UAV and cycle would take (never above the run's flight budget)."""
    model: DQNConfig = cfg.model
    auto = -(-3 * cfg.layout.free_cells // cfg.n_uavs)
    return min(model.episode_cycles or auto, cfg.max_cycles)


class DQNAlgorithm(Algorithm):
    """The DQN (``kind: dqn``): ``model.frames`` cycles of ``envs_per_seed`` environments per seed."""

    episodes = None  # the budget is model.frames cycles

    def __init__(self, cfg: TrainConfig):
        super().__init__(cfg)
        model: DQNConfig = cfg.model
        S, n, E = len(cfg.seeds), cfg.n_uavs, model.envs_per_seed
        self.model, self.rows_per_seed, self.budget_cycles = model, E, model.frames
        self.episode_cycles = limit = episode_limit(cfg)
        self.env = make_env(cfg, env_options(model), per_uav_steps=False, envs_per_seed=E, max_cycles=limit)
        egocentric = model.view == "egocentric"
        identity = model.uav_identity and cfg.mode == "global" and n > 1
        self.qnet = make_qnet(cfg, self.env, output="linear", egocentric=egocentric, identity=identity)
        acting = SwarmQNetwork(self.qnet.mlp, n, envs_per_seed=E, view=self.qnet.view, identity=self.qnet.identity)
        self.policy, self.explorer = make_policy(cfg, acting, self.env)
        self.learner = DQNLearner(self.qnet, model)
        obs_shape = self.env.full_observation_spec["agents", "observation"].shape[2:]
        self.memories = EpisodeMemories(
            cfg.seeds,
            n,
            E,
            model.buffer_size,
            obs_shape,
            N_ACTIONS,
            limit,
            model.gamma,
            collective=cfg.mode == "global",
            team_reward=model.team_reward,
            n_steps=model.n_steps,
            device=cfg.device,
        )
        self.records: list[list[dict]] = [[] for _ in range(S)]  # each seed's episodes, in the order they end
        self.best: list[dict | None] = [None] * S  # each seed's best covering episode, with its plan
        self.kept = KeptPolicies(cfg, self.qnet, limit)

    def on_step(self, step: int, data: TensorDict, book: EpisodeBook) -> None:
        self.memories.write(data)

    def on_episodes_end(self, ended: torch.Tensor, final: TensorDict, closed: list[tuple], book) -> list[tuple]:
        """Close the episodes in the memories and number them per seed, over its environments."""
        self.memories.close(ended, final["terminated"][:, 0])
        logged = []
        for b, record, rate in closed:
            s = b // self.rows_per_seed
            plan = book.plans[b].pop(record["episode"])  # only the seed's best is kept
            record = {**record, "episode": len(self.records[s])}
            self.records[s].append(record)
            # the better of the kept best and this episode (every episode's plan is not kept)
            kept = self.best[s]
            pool = [record] if kept is None else [self.records[s][kept["episode"]], record]
            plans = {record["episode"]: plan, **({kept["episode"]: kept["actions"]} if kept else {})}
            self.best[s] = best_episode(pool, plans)
            logged.append((s, record, rate))
        return logged

    def on_cycle_end(self, cycle: int, book: EpisodeBook, loggers: list) -> None:
        model, S = self.model, len(self.cfg.seeds)
        self.explorer.set_epsilon(epsilon_at(model, cycle, self.rows_per_seed).repeat(S))
        if self.memories.smallest() >= max(model.learning_starts, 1):
            R = self.qnet.mlp.rows
            for _ in range(model.updates_per_cycle):
                losses = self.learner.update(
                    self.memories.sample(model.batch_size), *self.memories.sample_best(model.batch_size)
                )
                book.record_loss(
                    losses.reshape(S, -1).repeat_interleave(self.rows_per_seed, 0),
                    torch.ones(S * self.rows_per_seed, R // S, dtype=torch.bool),
                )
        if cycle % model.eval_every == 0 or cycle == model.frames:
            self.kept.evaluate(cycle, loggers)

    def finished(self, cycle: int, book: EpisodeBook) -> bool:
        return cycle >= self.model.frames

    def final_runs(self, book: EpisodeBook) -> list[dict]:
        """The kept greedy policies, rolled out again under the run's whole flight budget."""
        self.kept.restore()
        final = greedy_rollouts(*self.kept.rollout_parts(self.cfg.max_cycles))
        return [
            {
                "seed": seed,
                "episodes": self.records[s],
                "best": self.best[s],
                "eval": {**final[s], "cycle": self.kept.cycle[s]},
            }
            for s, seed in enumerate(self.cfg.seeds)
        ]

    def state_dict(self) -> dict:
        return {
            **super().state_dict(),
            "records": [list(r) for r in self.records],
            "best": list(self.best),
            "kept": self.kept.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.records = [list(r) for r in state["records"]]
        self.best = list(state["best"])
        self.kept.load_state_dict(state["kept"])


class KeptPolicies:
    """The best greedy policy of each seed seen so far, with its weights.

    Better means: covers the map, then fewer total actions; until a policy covers, higher coverage.
    """

    def __init__(self, cfg: TrainConfig, qnet: SwarmQNetwork, max_cycles: int):
        self.cfg, self.qnet, self.mlp, self.max_cycles = cfg, qnet, qnet.mlp, max_cycles
        self.best: list[dict | None] = [None] * len(cfg.seeds)
        self.cycle: list[int | None] = [None] * len(cfg.seeds)
        self.weights = [p.detach().clone() for p in self.mlp.parameters()]

    def rollout_parts(self, max_cycles: int):
        """A one-environment-per-seed copy of the task and the greedy policy over ``qnet``."""
        env = make_env(self.cfg, env_options(self.cfg.model), per_uav_steps=False, max_cycles=max_cycles)
        policy, _ = make_policy(self.cfg, self.qnet, env)
        return env, policy

    @staticmethod
    def _score(rollout: dict) -> tuple:
        return (not rollout["covered"], rollout["total_actions"] if rollout["covered"] else -rollout["coverage"])

    def evaluate(self, cycle: int, loggers: list) -> None:
        rollouts = greedy_rollouts(*self.rollout_parts(self.max_cycles))
        per_seed = self.mlp.nets_per_seed
        for s, rollout in enumerate(rollouts):
            loggers[s].log_scalar("eval/total_actions", float(rollout["total_actions"]), step=cycle)
            loggers[s].log_scalar("eval/coverage", float(rollout["coverage"]), step=cycle)
            if self.best[s] is None or self._score(rollout) < self._score(self.best[s]):
                self.best[s], self.cycle[s] = rollout, cycle
                rows = slice(s * per_seed, (s + 1) * per_seed)
                for kept, p in zip(self.weights, self.mlp.parameters()):
                    kept[rows] = p.detach()[rows]

    def restore(self) -> None:
        """Put each seed's kept weights back into the networks."""
        with torch.no_grad():
            for kept, p in zip(self.weights, self.mlp.parameters()):
                p.copy_(kept)

    def state_dict(self) -> dict:
        return {"best": list(self.best), "cycle": list(self.cycle), "weights": [w.clone() for w in self.weights]}

    def load_state_dict(self, state: dict) -> None:
        self.best, self.cycle = list(state["best"]), list(state["cycle"])
        for kept, saved in zip(self.weights, state["weights"]):
            kept.copy_(saved)
