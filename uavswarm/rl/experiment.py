"""Training the paper's system: build the parts, then loop (``python -m uavswarm.train``).

One process trains every seed at once: the environment, the networks, exploration and memories
carry a seed dimension, and no seed's numbers depend on which others share the batch.

The loop follows the authors' code: the environment steps one UAV action at a time (UAV 0, 1,
..., n-1 in each cycle, all against the cycle-start snapshot); after each action that UAV's
transition is stored and its network (local) or the shared one (global) is fitted on the whole
memory before the next UAV decides. Epsilon decays after each episode of each seed.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import Categorical
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import QValueActor
from torchrl.record.loggers import get_logger
from tqdm import tqdm

from uavswarm.algorithms.paper.learner import PaperLearner
from uavswarm.config import DQNConfig, TrainConfig
from uavswarm.results import best_episode, make_results, write_results
from uavswarm.rl.buffers import SwarmMemories
from uavswarm.rl.exploration import PerSeedEGreedy
from uavswarm.rl.nets import EgocentricView, SeedBatchedMLP, SwarmQNetwork, save_swarm
from uavswarm.task.env import CoverageEnv
from uavswarm.task.plots import paths_figure, save_figure

N_ACTIONS = 4


# ---------------------------------------------------------------------------- the parts
def make_env(
    cfg: TrainConfig, per_uav_steps: bool, envs_per_seed: int = 1, max_cycles: int | None = None
) -> CoverageEnv:
    """The environment: the paper's rewards and the fidelity switches that shape observations
    (4, 5, 7, 9) for the paper's learners; the DQN's own reward and observation options.

    ``envs_per_seed`` replicas per seed (rows ``s * envs_per_seed + e``); ``max_cycles`` replaces
    the run's flight budget (the DQN's shorter training episodes)."""
    model, fid = cfg.model, cfg.fidelity
    if isinstance(model, DQNConfig):
        options = dict(own_position_plane=model.own_position_plane, mark_obstacles=False, position_trail=False,
                       reward=model.reward, step_cost=model.step_cost, coverage_bonus=model.coverage_bonus,
                       frontier_mask=model.explore == "frontier")  # fmt: skip
    else:
        options = dict(
            own_position_plane=fid.uav_identity == "own_plane",
            mark_obstacles=fid.obstacle_marking == "after_first_cycle",
            position_trail=fid.positions_plane == "trail",
            solo_observation=fid.next_state == "own_move",
        )
    return CoverageEnv(
        cfg.layout.grid,
        cfg.n_uavs,
        (len(cfg.seeds) * envs_per_seed,),
        starts=cfg.layout.starts,
        max_cycles=max_cycles or cfg.max_cycles,
        per_uav_steps=per_uav_steps,
        new_cell_reward=model.rewards.new_cell,
        revisit_reward=model.rewards.revisit,
        invalid_reward=model.rewards.invalid,
        device=cfg.device,
        **options,
    )


def make_networks(cfg: TrainConfig, env: CoverageEnv) -> SwarmQNetwork:
    """One network per UAV (local) or one shared (global), each with weights per seed; the DQN
    may look through the egocentric view (``model.view``)."""
    dqn = isinstance(cfg.model, DQNConfig)
    view = EgocentricView(env.height, env.width) if dqn and cfg.model.view == "egocentric" else None
    identity = dqn and cfg.model.uav_identity and cfg.mode == "global" and cfg.n_uavs > 1
    in_features = view.out_features(env.n_planes) if view is not None else env.n_planes * env.n_cells
    sizes = [in_features + (cfg.n_uavs if identity else 0), *cfg.model.hidden, N_ACTIONS]
    output = "linear" if dqn else cfg.fidelity.output
    mlp = SeedBatchedMLP(cfg.seeds, sizes, cfg.model.hidden_activation, output, cfg.n_nets)
    return SwarmQNetwork(mlp, cfg.n_uavs, view=view, identity=identity).to(cfg.device)


def make_policy(cfg: TrainConfig, qnet: SwarmQNetwork, env: CoverageEnv):
    """Greedy ``QValueActor`` over the swarm's networks, then per-seed epsilon-greedy."""
    dqn = isinstance(cfg.model, DQNConfig)
    masked = dqn and cfg.model.masked
    actor = QValueActor(
        qnet,
        in_keys=[("agents", "observation")],
        spec=Categorical(N_ACTIONS),
        action_space="categorical",
        action_key=("agents", "action"),
        action_value_key=("agents", "action_value"),
        chosen_action_value_key=("agents", "chosen_action_value"),
        action_mask_key=("agents", "action_mask") if masked else None,
    )
    if dqn:  # epsilon follows the loop's linear schedule
        prefer = ("agents", "frontier_mask") if cfg.model.explore == "frontier" else None
        explorer = PerSeedEGreedy(cfg.seeds, N_ACTIONS, cfg.model.epsilon_start, 1.0, 0.0, masked=masked,
                                  envs_per_seed=qnet.envs_per_seed, prefer_key=prefer)  # fmt: skip
    else:
        ex = cfg.model.exploration
        explorer = PerSeedEGreedy(cfg.seeds, N_ACTIONS, ex.epsilon, ex.decay, ex.floor)
    return TensorDictSequential(actor, explorer.to(cfg.device)), explorer


def make_memories(cfg: TrainConfig, env: CoverageEnv) -> SwarmMemories:
    collective = cfg.mode == "global" and cfg.fidelity.global_memory == "collective"
    obs_shape = env.full_observation_spec["agents", "observation"].shape[2:]
    return SwarmMemories(cfg.seeds, cfg.n_uavs, cfg.model.memory_size, obs_shape, collective, cfg.device)


def make_loggers(cfg: TrainConfig, out_dir: Path) -> list:
    """One TensorBoard run per seed, so that the seeds' curves overlay."""
    return [
        get_logger("tensorboard", logger_name=str(out_dir / "tensorboard"), experiment_name=f"seed_{s}")
        for s in cfg.seeds
    ]


# ---------------------------------------------------------------------------- bookkeeping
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
        """Note UAV ``uav``'s action and reward ``[S]`` for the seeds in ``rows``."""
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
        """Close the episodes of the seeds in ``rows``: ``(seed index, record, agent-steps/s)``.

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
                "loss": float(self.loss_sum[s] / max(int(self.loss_count[s]), 1)),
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


# ---------------------------------------------------------------------------- the loop
@dataclass
class Parts:
    """Everything the loop works with."""

    env: CoverageEnv
    qnet: SwarmQNetwork
    explorer: PerSeedEGreedy
    learner: PaperLearner
    memories: SwarmMemories
    collector: Collector
    loggers: list
    book: EpisodeBook


def build(cfg: TrainConfig, out_dir: Path) -> Parts:
    """Build the environment, networks, policy, learner, memories, collector and loggers.

    Global mode steps the environment one UAV action at a time: the next UAV decides with the
    shared network already fitted on the previous UAV's transition, as in the authors' loop.
    Local mode steps whole cycles: UAV ``i``'s network sees only UAV ``i``'s transitions, so
    fitting all of them after the cycle, in one batched update, is the same computation.
    """
    out_dir = Path(out_dir)
    env = make_env(cfg, per_uav_steps=cfg.mode == "global")
    qnet = make_networks(cfg, env)
    policy, explorer = make_policy(cfg, qnet, env)
    learner = PaperLearner(qnet.mlp, cfg.model, cfg.fidelity, N_ACTIONS, map_plane=env.map_plane)
    memories = make_memories(cfg, env)
    collector = Collector(
        env, policy, frames_per_batch=len(cfg.seeds), total_frames=-1, auto_register_policy_transforms=False
    )
    return Parts(env, qnet, explorer, learner, memories, collector, make_loggers(cfg, out_dir),
                 EpisodeBook(len(cfg.seeds), cfg.n_uavs, cfg.max_cycles, cfg.episodes, cfg.device))  # fmt: skip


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


def loop(cfg: TrainConfig, parts: Parts, max_steps: int | None = None) -> int:
    """Run until every seed has trained its episodes (or ``max_steps`` env steps); returns the steps."""
    S, n = len(cfg.seeds), cfg.n_uavs
    memories, learner, book = parts.memories, parts.learner, parts.book
    per_uav = parts.env.per_uav_steps
    after_cycle = cfg.fidelity.next_state == "after_cycle"
    pending: list[tuple[int, TensorDict, torch.Tensor]] = []
    progress = tqdm(total=S * cfg.episodes, desc="episodes", disable=not cfg.progress, dynamic_ncols=True)

    step = 0
    for step, data in enumerate(parts.collector, start=1):
        data = data[:, 0]  # [S]: one UAV action (global) or one cycle (local) of every seed
        nxt = data["next"]
        uavs = [(step - 1) % n] if per_uav else list(range(n))
        for i in uavs:
            rows = nxt["agents", "acted"][:, i] & ~book.finished
            book.record_action(i, data["cycles"][:, 0], data["agents", "action"][:, i],
                               nxt["agents", "reward"][:, i, 0], rows)  # fmt: skip
            pending.append((i, transition_of(data, i), rows))
        cycle_over = uavs[-1] == n - 1
        if after_cycle and not cycle_over:
            continue  # the textbook next state exists only once the cycle is over
        key = ("agents", "observation") if after_cycle else ("agents", "solo_observation")
        for i, transition, rows in pending:
            transition.set(("next", "observation"), nxt[key][:, i])
            memories.add(i, transition, rows)
            if per_uav and rows.any():  # the shared network: store, fit, then the next UAV's transition
                batch, mask = memories.batch(i)
                book.record_loss(learner.update(batch, mask, rows)[:, None], rows[:, None])
        if not per_uav:
            rows = torch.stack([r for _, _, r in pending], dim=1)  # [S, n]
            if rows.any():
                batches = [memories.batch(i) for i in range(n)]
                batch = torch.stack([b for b, _ in batches], dim=1).reshape(S * n, -1)
                mask = torch.stack([m for _, m in batches], dim=1).reshape(S * n, -1)
                losses = learner.update(batch, mask, rows.reshape(-1)).reshape(S, n)
                book.record_loss(losses, rows)
        pending.clear()
        if not cycle_over:
            continue

        ended = nxt["done"][:, 0] & ~book.finished
        if ended.any():
            for s, record, rate in book.end_episodes(ended, nxt, parts.explorer.eps):
                log_episode(parts.loggers[s], record, rate)
                progress.update(1)
            parts.explorer.end_episode(ended)
            if cfg.mode == "global" and cfg.fidelity.global_net_reset == "every_episode":
                learner.recreate(ended & ~book.finished)
        if bool(book.finished.all()) or (max_steps is not None and step >= max_steps):
            break
    progress.close()
    return step


def train(cfg: TrainConfig, out_dir: Path) -> dict:
    """Train every seed of ``cfg``; write results, logs, weights and figures into ``out_dir``."""
    torch.set_num_threads(cfg.threads)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    parts = build(cfg, out_dir)
    loop(cfg, parts)
    parts.collector.shutdown()
    evaluations = greedy_rollouts(cfg, parts.qnet)
    book = parts.book
    runs = [
        {
            "seed": seed,
            "episodes": book.records[s],
            "best": best_episode(book.records[s], book.plans[s]),
            "eval": evaluations[s],
        }
        for s, seed in enumerate(cfg.seeds)
    ]
    return finish_run(cfg, out_dir, parts.qnet, runs, parts.loggers)


@torch.no_grad()
def greedy_rollouts(cfg: TrainConfig, qnet: SwarmQNetwork, max_cycles: int | None = None) -> list[dict]:
    """Roll out the networks greedily (epsilon 0) under the run's flight budget (or ``max_cycles``)."""
    env = make_env(cfg, per_uav_steps=False, max_cycles=max_cycles)
    policy, _ = make_policy(cfg, qnet, env)
    S, n = len(cfg.seeds), cfg.n_uavs
    plans: list[list[list[int]]] = [[[] for _ in range(n)] for _ in range(S)]
    running = torch.ones(S, dtype=torch.bool)
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(env.max_cycles):
            td = env.step(policy(td))
            acted = td["next", "agents", "acted"].cpu()
            actions = td["agents", "action"].cpu()
            for s in running.nonzero().flatten().tolist():
                for i in range(n):
                    if acted[s, i]:
                        plans[s][i].append(int(actions[s, i]))
            final = td["next"]
            running &= ~final["done"][:, 0].cpu()
            if not running.any():
                break
            td = final
    return [
        {
            "total_actions": int(final["total_actions"][s]),
            "covered": bool(final["terminated"][s]),
            "coverage": float(final["coverage"][s]),
            "actions": plans[s],
        }
        for s in range(S)
    ]


def log_episode(logger, record: dict, agent_steps_per_s: float) -> None:
    step = record["episode"]
    for key in ("total_actions", "coverage", "return", "epsilon", "loss", "invalid_actions"):
        logger.log_scalar(f"train/{key}", float(record[key]), step=step)
    logger.log_scalar("time/agent_steps_per_s", agent_steps_per_s, step=step)


def finish_run(cfg: TrainConfig, out_dir: Path, qnet: SwarmQNetwork, runs: list[dict], loggers: list) -> dict:
    """Write ``results.json``, the weights, ``paths.png`` and the TensorBoard extras."""
    config = config_record(cfg)
    results = make_results(config, cfg.layout.to_dict(), runs)
    save_swarm(qnet, out_dir / "networks.pt")
    panels = []
    for run, logger in zip(runs, loggers):
        best = run["best"]
        outcome = f"episode {best['episode']}, {best['total_actions']} actions" if best else "none covered"
        title = f"seed {run['seed']}: {outcome}"
        panels.append((title, best["actions"] if best else None))
        logger.log_hparams(flat_hparams(config))
        if best:
            fig = paths_figure(cfg.layout, [(title, best["actions"])])
            logger.experiment.add_figure("best/paths", fig, global_step=best["episode"])
        logger.experiment.flush()
    save_figure(paths_figure(cfg.layout, panels), out_dir / "paths.png")
    write_results(out_dir, results)
    return results


def config_record(cfg: TrainConfig) -> dict:
    """The resolved configuration as stored in ``results.json``."""
    return {
        "map": cfg.layout.name,
        "uavs": cfg.n_uavs,
        "mode": cfg.mode,
        "model": asdict(cfg.model),
        "fidelity": asdict(cfg.fidelity),
        "seeds": list(cfg.seeds),
        "episodes": cfg.episodes,
        "max_cycles": cfg.max_cycles,
        "device": cfg.device,
        "threads": cfg.threads,
    }


def flat_hparams(config: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flat_hparams(value, f"{name}."))
        elif isinstance(value, (int, float, str, bool)):
            flat[name] = value
        else:
            flat[name] = str(value)
    return flat
