"""What a run writes into its directory: ``results.json`` (schema in :mod:`uavswarm.results`),
TensorBoard runs (one per seed), ``networks.pt`` and ``paths.png``; and the greedy rollouts
that ``results.json`` reports."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.record.loggers import get_logger

from uavswarm.results import make_results, write_results
from uavswarm.rl.config import TrainConfig
from uavswarm.rl.nets import SwarmQNetwork, save_swarm
from uavswarm.task.env import CoverageEnv
from uavswarm.task.plots import paths_figure, save_figure


class SeedLogger:
    """A seed's TensorBoard run (TorchRL's logger) that remembers the scalars it logged.

    A resumed run starts its TensorBoard files afresh and logs that history again, so that the
    steps logged after the last checkpoint by the killed process are neither lost nor doubled.
    """

    def __init__(self, out_dir: Path, seed: int):
        self.logger = get_logger(
            "tensorboard", logger_name=str(out_dir / "tensorboard"), experiment_name=f"seed_{seed}"
        )
        self.history: list[tuple[str, float, int]] = []

    def log_scalar(self, name: str, value: float, step: int) -> None:
        self.history.append((name, float(value), int(step)))
        self.logger.log_scalar(name, float(value), step=step)

    def log_history(self, history: list) -> None:
        for name, value, step in history:
            self.log_scalar(name, value, step)

    def log_hparams(self, hparams: dict) -> None:
        self.logger.log_hparams(hparams)

    @property
    def experiment(self):
        """The ``SummaryWriter`` (figures)."""
        return self.logger.experiment


def make_loggers(cfg: TrainConfig, out_dir: Path) -> list[SeedLogger]:
    """One TensorBoard run per seed, so that the seeds' curves overlay."""
    return [SeedLogger(out_dir, s) for s in cfg.seeds]


def log_episode(logger, record: dict, agent_steps_per_s: float) -> None:
    step = record["episode"]
    for key in ("total_actions", "coverage", "return", "epsilon", "loss", "invalid_actions"):
        if record[key] is not None:  # a diverged loss is recorded as null
            logger.log_scalar(f"train/{key}", float(record[key]), step=step)
    logger.log_scalar("time/agent_steps_per_s", agent_steps_per_s, step=step)


@torch.no_grad()
def greedy_rollouts(env: CoverageEnv, policy) -> list[dict]:
    """Roll ``policy`` out greedily (epsilon 0) in ``env``, one episode per row, within its budget."""
    S, n = env.batch_size[0], env.n_uavs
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


def config_record(cfg: TrainConfig) -> dict:
    """The resolved configuration as stored in ``results.json`` (and checked on resume)."""
    return {
        "map": cfg.layout.name,
        "uavs": cfg.n_uavs,
        "mode": cfg.mode,
        "algorithm": cfg.kind,
        "model": asdict(cfg.model),
        "fidelity": asdict(cfg.fidelity),
        "seeds": list(cfg.seeds),
        "episodes": cfg.episodes,
        "max_cycles": cfg.max_cycles,
        "device": cfg.device,
        "threads": cfg.threads,
    }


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
