"""Beyond the paper: a DQN that learns short coverage paths, in the same pipeline and outputs.

The system (every part a documented option of ``conf/model/dqn.yaml``): TorchRL's ``DQNLoss``
with a TD(0) value estimator (``r + gamma * max_a Q'(s', a)``, nothing after coverage) whose
target is raised to the return that actually followed the transition when that is higher
(``return_bound``, see :mod:`uavswarm.algorithms.dqn.memory`), Double DQN, Huber loss, a target network
moved by TorchRL's ``SoftUpdate``, Adam, large FIFO replay memories, invalid moves masked when
acting, exploring and in the target's max, a fourth observation plane marking the observing UAV,
a reward that matches the metric (a cost per action, a bonus per newly covered cell), shared by
the swarm (``team_reward``), and ``envs_per_seed`` environments per seed, each with its own
epsilon on a ladder from exploring to nearly greedy (as Ape-X's actors). The greedy policy is
evaluated during training and the best one kept: ``eval`` in ``results.json`` and
``networks.pt`` hold that policy.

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
from torchrl.objectives.value import TD0Estimator
from tqdm import tqdm

from uavswarm.algorithms.dqn.memory import EpisodeMemories
from uavswarm.config import DQNConfig, TrainConfig
from uavswarm.rl.experiment import (
    N_ACTIONS,
    EpisodeBook,
    finish_run,
    greedy_rollouts,
    log_episode,
    make_env,
    make_loggers,
    make_networks,
    make_policy,
)
from uavswarm.rl.nets import SwarmQNetwork


class LowerBoundTD0(TD0Estimator):
    """TD(0) targets raised to ``return_bound`` where that is higher.

    TorchRL's estimators have no place for a known lower bound on ``Q*``; in a deterministic
    environment an observed return is one, and clipping the target from below with it carries
    a good flight's value back to its first action at once instead of one step per update.
    """

    def value_estimate(self, tensordict, *args, **kwargs):
        target = super().value_estimate(tensordict, *args, **kwargs)
        return torch.maximum(target, tensordict["return_bound"].to(target.dtype))


class DQNLearner:
    """DQN updates for every network row at once (rows = seeds, or seeds x UAVs in local mode).

    Args:
        qnet: the swarm's networks (their MLP trains; their input features are reused).
        model: the DQN's hyperparameters.
        n_actions: size of the action set.
    """

    def __init__(self, qnet: SwarmQNetwork, model: DQNConfig, n_actions: int = N_ACTIONS):
        self.mlp = qnet.mlp
        self.model = model
        self.row_network = RowQNetwork(qnet)
        actor = QValueActor(
            self.row_network,  # [R, B, C, H, W] -> [R, B, A]
            in_keys=["observation", "uav"],
            spec=Categorical(n_actions),
            action_space="categorical",
            action_mask_key="action_mask" if model.masked else None,
        )
        self.loss = DQNLoss(
            actor, loss_function=model.loss, delay_value=True, double_dqn=model.double, reduction="none"
        )
        if model.return_bound:
            estimator = LowerBoundTD0(gamma=model.gamma, value_network=self.loss.value_network)
            keys = self.loss.tensor_keys
            estimator.set_keys(value=keys.value, reward=keys.reward, done=keys.done, terminated=keys.terminated)
            self.loss.make_value_estimator(estimator)
        else:
            self.loss.make_value_estimator(ValueEstimators.TD0, gamma=model.gamma)
        self.target_updater = SoftUpdate(self.loss, tau=model.tau)
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=model.lr, foreach=True)

    def update(self, batch: TensorDict, best: TensorDict | None = None, have: torch.Tensor | None = None):
        """One gradient step on ``batch`` ``[R, B]`` (and the margin loss on the best episodes'
        transitions ``best`` ``[R, K]`` of the rows in ``have``); returns each row's loss ``[R]``."""
        per_row = self.loss(batch)["loss"].mean(-1)  # mean over the batch, one loss per row
        if best is not None and self.model.imitation > 0:
            per_row = per_row + self.model.imitation * self.margin_loss(best) * have
        self.optimizer.zero_grad()
        per_row.sum().backward()  # rows do not share weights: each gets its own gradient
        clip_per_row(self.mlp.parameters(), self.model.grad_clip)
        self.optimizer.step()
        self.target_updater.step()
        return per_row.detach()

    def margin_loss(self, best: TensorDict) -> torch.Tensor:
        """DQfD's large-margin loss per row ``[R]``: ``max_a (Q(s, a) + margin [a != a_E]) - Q(s, a_E)``
        for the moves ``a_E`` of the best episode. TorchRL has no such term; it makes the greedy
        policy fly the best flight found so far (self-imitation) while TD learning looks for better."""
        q = self.row_network(best["observation"], best["uav"])  # [R, K, A]
        if self.model.masked:
            q = q.masked_fill(~best["action_mask"], float("-inf"))
        taken = best["action"].unsqueeze(-1)
        margins = torch.full_like(q, self.model.margin).scatter(-1, taken, 0.0)
        return ((q + margins).max(-1).values - q.gather(-1, taken).squeeze(-1)).mean(-1)


class RowQNetwork(nn.Module):
    """The swarm's networks on memory batches ``[R, B]`` already in network-row order."""

    def __init__(self, qnet: SwarmQNetwork):
        super().__init__()
        self.features = qnet.features  # holds no parameters: the loss's parameter copies are the MLP's
        self.mlp = qnet.mlp

    def forward(self, observation: torch.Tensor, uav: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.features(observation, uav))


def clip_per_row(parameters, max_norm: float) -> None:
    """Clip each row's gradient norm on its own (a global clip would couple the seeds)."""
    grads = [p.grad for p in parameters if p.grad is not None]
    norms = torch.sqrt(sum(g.pow(2).flatten(1).sum(1) for g in grads))  # [R]
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))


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


def train_dqn(cfg: TrainConfig, out_dir: Path) -> dict:
    """Train the DQN on every seed of ``cfg``; write the usual outputs into ``out_dir``."""
    torch.set_num_threads(cfg.threads)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model: DQNConfig = cfg.model
    S, n, E = len(cfg.seeds), cfg.n_uavs, model.envs_per_seed
    limit = episode_limit(cfg)

    env = make_env(cfg, per_uav_steps=False, envs_per_seed=E, max_cycles=limit)
    qnet = make_networks(cfg, env)  # one environment per seed: evaluation
    acting = SwarmQNetwork(qnet.mlp, n, envs_per_seed=E, view=qnet.view, identity=qnet.identity)
    policy, explorer = make_policy(cfg, acting, env)
    learner = DQNLearner(qnet, model)
    obs_shape = env.full_observation_spec["agents", "observation"].shape[2:]
    memories = EpisodeMemories(cfg.seeds, n, E, model.buffer_size, obs_shape, N_ACTIONS, limit, model.gamma,
                               collective=cfg.mode == "global", team_reward=model.team_reward, n_steps=model.n_steps,
                               device=cfg.device)  # fmt: skip
    collector = Collector(env, policy, frames_per_batch=S * E, total_frames=S * E * model.frames,
                          auto_register_policy_transforms=False)  # fmt: skip
    loggers = make_loggers(cfg, out_dir)
    book = EpisodeBook(S * E, n, limit, device=cfg.device)
    runs = SeedEpisodes(S)
    kept = KeptPolicies(cfg, qnet, limit)
    R = qnet.mlp.rows

    for cycle, data in enumerate(tqdm(collector, total=model.frames, disable=not cfg.progress), start=1):
        data = data[:, 0]
        nxt = data["next"]
        for i in range(n):
            book.record_action(i, data["cycles"][:, 0], data["agents", "action"][:, i],
                               nxt["agents", "reward"][:, i, 0], nxt["agents", "acted"][:, i])  # fmt: skip
        memories.write(data)
        ended = nxt["done"][:, 0]
        if ended.any():
            memories.close(ended, nxt["terminated"][:, 0])
            for b, record, rate in book.end_episodes(ended, nxt, explorer.eps):
                s = b // E
                runs.add(s, record, book.plans[b].pop(record["episode"]))
                log_episode(loggers[s], runs.records[s][-1], rate)
        explorer.set_epsilon(epsilon_at(model, cycle, E).repeat(S))
        if memories.smallest() >= max(model.learning_starts, 1):
            for _ in range(model.updates_per_cycle):
                losses = learner.update(memories.sample(model.batch_size), *memories.sample_best(model.batch_size))
                book.record_loss(losses.reshape(S, -1).repeat_interleave(E, 0),
                                 torch.ones(S * E, R // S, dtype=torch.bool))  # fmt: skip
        if cycle % model.eval_every == 0 or cycle == model.frames:
            kept.evaluate(cycle, loggers)
    collector.shutdown()

    kept.restore()
    final = greedy_rollouts(cfg, qnet)  # the kept policies under the run's whole flight budget
    results = [
        {"seed": seed, "episodes": runs.records[s], "best": runs.best[s], "eval": {**final[s], "cycle": kept.cycle[s]}}
        for s, seed in enumerate(cfg.seeds)
    ]
    return finish_run(cfg, out_dir, qnet, results, loggers)


class SeedEpisodes:
    """The training episodes of each seed (from all its environments, in the order they end)
    and the best covering one with its flight plan."""

    def __init__(self, n_seeds: int):
        self.records: list[list[dict]] = [[] for _ in range(n_seeds)]
        self.best: list[dict | None] = [None] * n_seeds

    def add(self, s: int, record: dict, plan: list[list[int]]) -> None:
        record = {**record, "episode": len(self.records[s])}
        self.records[s].append(record)
        best = self.best[s]
        if record["covered"] and (best is None or record["total_actions"] < best["total_actions"]):
            self.best[s] = {"episode": record["episode"], "total_actions": record["total_actions"], "actions": plan}


class KeptPolicies:
    """The best greedy policy of each seed seen so far, with its weights.

    Better means: covers the map, then fewer total actions; until a policy covers, higher coverage.
    """

    def __init__(self, cfg: TrainConfig, qnet: SwarmQNetwork, max_cycles: int):
        self.cfg, self.qnet, self.mlp, self.max_cycles = cfg, qnet, qnet.mlp, max_cycles
        self.best: list[dict | None] = [None] * len(cfg.seeds)
        self.cycle: list[int | None] = [None] * len(cfg.seeds)
        self.weights = [p.detach().clone() for p in self.mlp.parameters()]

    @staticmethod
    def _score(rollout: dict) -> tuple:
        return (not rollout["covered"], rollout["total_actions"] if rollout["covered"] else -rollout["coverage"])

    def evaluate(self, cycle: int, loggers: list) -> None:
        rollouts = greedy_rollouts(self.cfg, self.qnet, self.max_cycles)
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
