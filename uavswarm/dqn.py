"""Beyond the paper: a DQN that learns short coverage paths, in the same pipeline and outputs.

The system (every part a documented option of ``conf/model/dqn.yaml``): TorchRL's ``DQNLoss``
with its TD(0) value estimator (``r + gamma * max_a Q'(s', a)``, nothing after coverage), Double
DQN, Huber loss, a target network moved by TorchRL's ``SoftUpdate``, Adam, a large FIFO replay
memory sampled uniformly, invalid moves masked when acting, exploring and in the target's max, a
fourth observation plane marking the observing UAV, and a reward that matches the metric (a cost
per action, a bonus per newly covered cell). The greedy policy is evaluated during training and
the best one kept: ``eval`` in ``results.json`` and ``networks.pt`` hold that policy.

UAVs decide simultaneously every cycle (the environment's lock-step semantics); each acting UAV
stores its transition to the true state after the cycle.
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Categorical
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss, SoftUpdate, ValueEstimators
from tqdm import tqdm

from uavswarm.config import DQNConfig, TrainConfig
from uavswarm.memory import SwarmMemories
from uavswarm.nets import SeedBatchedMLP, SwarmQNetwork
from uavswarm.results import best_episode
from uavswarm.training import (
    N_ACTIONS,
    EpisodeBook,
    finish_run,
    greedy_rollouts,
    log_episode,
    make_env,
    make_loggers,
    make_networks,
    make_policy,
    transition_of,
)


class DQNLearner:
    """DQN updates for every network row at once (rows = seeds, or seeds x UAVs in local mode).

    Args:
        mlp: the networks.
        model: the DQN's hyperparameters.
        n_actions: size of the action set.
    """

    def __init__(self, mlp: SeedBatchedMLP, model: DQNConfig, n_actions: int = N_ACTIONS):
        self.mlp = mlp
        self.model = model
        actor = QValueActor(
            nn.Sequential(nn.Flatten(start_dim=2), mlp),  # [R, B, C, H, W] -> [R, B, A]
            in_keys=["observation"],
            spec=Categorical(n_actions),
            action_space="categorical",
            action_mask_key="action_mask" if model.masked else None,
        )
        self.loss = DQNLoss(
            actor, loss_function=model.loss, delay_value=True, double_dqn=model.double, reduction="none"
        )
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=model.gamma)
        self.target_updater = SoftUpdate(self.loss, tau=model.tau)
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=model.lr)

    def update(self, batch: TensorDict) -> torch.Tensor:
        """One gradient step on ``batch`` ``[R, B]``; returns each row's loss ``[R]``."""
        per_row = self.loss(batch)["loss"].mean(-1)  # mean over the batch, one loss per row
        self.optimizer.zero_grad()
        per_row.sum().backward()  # rows do not share weights: each gets its own gradient
        clip_per_row(self.mlp.parameters(), self.model.grad_clip)
        self.optimizer.step()
        self.target_updater.step()
        return per_row.detach()


def clip_per_row(parameters, max_norm: float) -> None:
    """Clip each row's gradient norm on its own (a global clip would couple the seeds)."""
    grads = [p.grad for p in parameters if p.grad is not None]
    norms = torch.sqrt(sum(g.pow(2).flatten(1).sum(1) for g in grads))  # [R]
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))


def epsilon_at(model: DQNConfig, cycle: int) -> float:
    """Linear annealing from ``epsilon_start`` to ``epsilon_end`` over ``epsilon_fraction`` of the budget."""
    span = max(1.0, model.epsilon_fraction * model.frames)
    progress = min(1.0, cycle / span)
    return model.epsilon_start + progress * (model.epsilon_end - model.epsilon_start)


def train_dqn(cfg: TrainConfig, out_dir: Path) -> dict:
    """Train the DQN on every seed of ``cfg``; write the usual outputs into ``out_dir``."""
    torch.set_num_threads(cfg.threads)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model: DQNConfig = cfg.model
    S, n = len(cfg.seeds), cfg.n_uavs

    env = make_env(cfg, per_uav_steps=False)
    qnet = make_networks(cfg, env.n_planes * env.n_cells)
    policy, explorer = make_policy(cfg, qnet, env)
    learner = DQNLearner(qnet.mlp, model)
    obs_shape = env.full_observation_spec["agents", "observation"].shape[2:]
    memories = SwarmMemories(cfg.seeds, n, model.buffer_size, obs_shape, collective=cfg.mode == "global",
                             device=cfg.device, n_actions=N_ACTIONS)  # fmt: skip
    collector = Collector(env, policy, frames_per_batch=S, total_frames=S * model.frames,
                          auto_register_policy_transforms=False)  # fmt: skip
    loggers = make_loggers(cfg, out_dir)
    book = EpisodeBook(cfg)
    kept = KeptPolicies(cfg, qnet)
    memory_uavs = [0] if cfg.mode == "global" else list(range(n))

    for cycle, data in enumerate(tqdm(collector, total=model.frames, disable=not cfg.progress), start=1):
        data = data[:, 0]
        nxt = data["next"]
        for i in range(n):
            rows = nxt["agents", "acted"][:, i]
            book.record_action(i, data["cycles"][:, 0], data["agents", "action"][:, i],
                               nxt["agents", "reward"][:, i, 0], rows)  # fmt: skip
            transition = transition_of(data, i)
            transition.set("action_mask", data["agents", "action_mask"][:, i])
            transition.set(("next", "observation"), nxt["agents", "observation"][:, i])
            transition.set(("next", "action_mask"), nxt["agents", "action_mask"][:, i])
            memories.add(i, transition, rows)
        explorer.set_epsilon(epsilon_at(model, cycle))
        if min(min(memories.sizes(u)) for u in memory_uavs) >= max(model.learning_starts, 1):
            for _ in range(model.updates_per_cycle):
                batch = torch.stack([memories.sample(u, model.batch_size) for u in memory_uavs], dim=1)
                losses = learner.update(batch.reshape(-1, model.batch_size)).reshape(S, -1)
                book.record_loss(losses, torch.ones_like(losses, dtype=torch.bool))
        ended = nxt["done"][:, 0]
        if ended.any():
            for s, record, rate in book.end_episodes(ended, nxt, explorer.eps):
                log_episode(loggers[s], record, rate)
        if cycle % model.eval_every == 0 or cycle == model.frames:
            kept.evaluate(cycle, loggers)
    collector.shutdown()

    kept.restore()
    runs = [
        {
            "seed": seed,
            "episodes": book.records[s],
            "best": best_episode(book.records[s], book.plans[s]),
            "eval": kept.best[s],
        }
        for s, seed in enumerate(cfg.seeds)
    ]
    return finish_run(cfg, out_dir, qnet, runs, loggers)


class KeptPolicies:
    """The best greedy policy of each seed seen so far, with its weights.

    Better means: covers the map, then fewer total actions; until a policy covers, higher coverage.
    """

    def __init__(self, cfg: TrainConfig, qnet: SwarmQNetwork):
        self.cfg, self.qnet, self.mlp = cfg, qnet, qnet.mlp
        self.best: list[dict | None] = [None] * len(cfg.seeds)
        self.weights = [p.detach().clone() for p in self.mlp.parameters()]

    @staticmethod
    def _score(rollout: dict) -> tuple:
        return (not rollout["covered"], rollout["total_actions"] if rollout["covered"] else -rollout["coverage"])

    def evaluate(self, cycle: int, loggers: list) -> None:
        rollouts = greedy_rollouts(self.cfg, self.qnet)
        per_seed = self.mlp.nets_per_seed
        for s, rollout in enumerate(rollouts):
            loggers[s].log_scalar("eval/total_actions", float(rollout["total_actions"]), step=cycle)
            loggers[s].log_scalar("eval/coverage", float(rollout["coverage"]), step=cycle)
            if self.best[s] is None or self._score(rollout) < self._score(self.best[s]):
                self.best[s] = {**rollout, "cycle": cycle}
                rows = slice(s * per_seed, (s + 1) * per_seed)
                for kept, p in zip(self.weights, self.mlp.parameters()):
                    kept[rows] = p.detach()[rows]

    def restore(self) -> None:
        """Put each seed's kept weights back into the networks."""
        with torch.no_grad():
            for kept, p in zip(self.weights, self.mlp.parameters()):
                p.copy_(kept)
