"""Training the generalist: build the parts, then loop (one DQN over a stream of random maps).

TorchRL's pieces throughout: a ``Collector`` steps ``envs`` replicas of
:class:`~uavswarm.task.turns.TurnCoverageEnv` (each its own map, a new one at every reset) with
a ``QValueActor`` (invalid moves masked) and ``EGreedyModule`` exploration; transitions go to a
uniform ``TensorDictReplayBuffer``; ``DQNLoss`` (Double DQN, Huber, TD(0) value estimator) with
``SoftUpdate`` target updates and Adam learns from it, with DQfD's large-margin loss towards a
teacher's moves (:func:`margin_loss`; ``imitation`` weighs it, 0 is plain DQN). Every ``eval_every`` steps the greedy
policy flies the suite's validation maps (never the test maps) and the weights with the fewest
total actions per free cell there are kept as ``generalist.pt``.

DQN fine-tuning (``init=generalist.pt tune_map=CASE tune_method=dqn``): the same loop with every
replica on the one suite case ``CASE`` (for example ``paper-9x9-3uav``), starting from the given
weights; the weights whose greedy flight of that map is shortest are kept. The default
fine-tuning, ``tune_method=search``, is :mod:`~uavswarm.algorithms.generalist.tuning`.

Checkpoints (every ``checkpoint_every`` steps, and at SIGINT/SIGTERM) hold the whole state:
networks, optimiser, exploration, replay memory, the replicas and the collector's next input,
the torch random state and the logged history, so a resumed run continues exactly.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, SoftUpdate, ValueEstimators
from tqdm import tqdm

from uavswarm.algorithms.generalist.config import GeneralistConfig
from uavswarm.algorithms.generalist.maps import TrainingMaps
from uavswarm.algorithms.generalist.net import LocalQNets, WindowQNet
from uavswarm.algorithms.generalist.policy import fly_policy, load_weights, save_weights
from uavswarm.errors import UavswarmError
from uavswarm.results import config_differences, write_json_atomic
from uavswarm.rl.checkpoint import CHECKPOINT_FILE, load_checkpoint, save_checkpoint
from uavswarm.rl.stopping import StopsOnSignal
from uavswarm.task.suite import case, cases
from uavswarm.task.turns import N_MOVES, TurnCoverageEnv

WEIGHTS_FILE = "generalist.pt"
SUMMARY_FILE = "training.json"
LOG_EVERY = 200  # steps between two logged intervals (loss, training episodes)
STORED = ("observation", "scalars", "action_mask", "action", "teacher")
STORED_NEXT = ("observation", "scalars", "action_mask", "reward", "done", "terminated")


def make_env(cfg: GeneralistConfig) -> TurnCoverageEnv:
    """Replicas on the run's training maps, or all on the one map being fine-tuned on."""
    if cfg.tune_map:
        layout = case(cfg.tune_map).layout()
        n = len(layout.starts)
        return TurnCoverageEnv(
            lambda k: layout, cfg.envs, layout.height, layout.width, n, radius=cfg.radius, device=cfg.device
        )
    maps = TrainingMaps(cfg.seed, cfg.min_size, cfg.max_size, cfg.max_uavs, cfg.max_density)
    return TurnCoverageEnv(
        maps, cfg.envs, cfg.max_size, cfg.max_size, cfg.max_uavs, radius=cfg.radius, device=cfg.device
    )


def make_net(cfg: GeneralistConfig) -> WindowQNet:
    """A fresh network (from the run's seed), or the weights of ``cfg.init`` to fine-tune."""
    if cfg.init:
        net, _ = load_weights(cfg.init, cfg.device)
        if net.per_uav:
            raise UavswarmError(
                f"{cfg.init}: a tune_mode=local checkpoint (a network per UAV); start from a shared one"
            )
        if net.radius != cfg.radius:
            raise UavswarmError(f"{cfg.init}: its window radius is {net.radius}, this run's radius={cfg.radius}")
        return net.train()
    torch.manual_seed(cfg.seed)
    return WindowQNet(cfg.radius, cfg.channels, cfg.hidden).to(cfg.device)


def make_actor(net: WindowQNet) -> QValueActor:
    return QValueActor(
        net,
        in_keys=["observation", "scalars"],
        spec=Categorical(N_MOVES),
        action_space="categorical",
        action_mask_key="action_mask",
    )


def make_loss(cfg: GeneralistConfig, actor: QValueActor) -> tuple[DQNLoss, SoftUpdate, torch.optim.Optimizer]:
    loss = DQNLoss(actor, loss_function="smooth_l1", delay_value=True, double_dqn=True)
    loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
    return loss, SoftUpdate(loss, tau=cfg.tau), torch.optim.Adam(loss.parameters(), lr=cfg.lr)


def margin_loss(net: WindowQNet | LocalQNets, batch: TensorDict, margin: float) -> torch.Tensor:
    """DQfD's large-margin loss towards the teacher's moves: ``max_a (Q(s, a) + margin [a != a_T])
    - Q(s, a_T)``, valid moves only. TorchRL has no such term; it starts the policy as the teacher
    (a shortest path into the acting UAV's share of the map) and lets the TD loss overrule the
    teacher where it learns that another move costs ``margin`` actions less."""
    q = net(batch["observation"], batch["scalars"], batch.get("uav", None)).masked_fill(
        ~batch["action_mask"], float("-inf")
    )
    teacher = batch["teacher"].unsqueeze(-1)
    margins = torch.full_like(q, margin).scatter(-1, teacher, 0.0)
    return ((q + margins).max(-1).values - q.gather(-1, teacher).squeeze(-1)).mean()


def validation_score(net: WindowQNet, limit: int = 0, tune_map: str = "") -> tuple[float, list[dict]]:
    """Mean total actions per free cell of the greedy policy on the validation maps (the first
    ``limit`` of them when ``limit`` > 0), or on the map being fine-tuned on."""
    net.eval()
    rows = []
    for item in [case(tune_map)] if tune_map else cases("validation")[: limit or None]:
        layout = item.layout()
        flight = fly_policy(net, layout)[0]
        rows.append(
            {
                "case": item.name,
                "total_actions": flight.total_actions,
                "fallback_moves": flight.fallback_moves,
                "per_cell": flight.total_actions / layout.free_cells,
            }
        )
    net.train()
    return sum(r["per_cell"] for r in rows) / len(rows), rows


def evaluate_and_keep(run) -> None:
    """Fly the validation maps (or the map tuned on) greedily with ``run.net``; add the entry to
    ``run.history`` and its logger, and save the weights as ``generalist.pt`` in ``run.out_dir``
    when they fly best yet (``run.best``). ``run``: a :class:`GeneralistRun` or an
    :class:`~uavswarm.algorithms.generalist.expert.ExpertIteration`."""
    score, rows = validation_score(run.net, run.cfg.eval_maps, run.cfg.tune_map)
    entry = {"step": run.step, "validation_actions_per_cell": score}
    entry["validation_fallback_moves"] = sum(r["fallback_moves"] for r in rows)
    if score < run.best:
        run.best = score
        save_weights(run.out_dir / WEIGHTS_FILE, run.net, {"step": run.step, "validation": rows})
    run.history.append(entry)
    log_entry(run.logger, entry)


def refuse_other_config(
    saved: dict, cfg: GeneralistConfig, path: Path, remedy: str = "use another run directory or delete the checkpoint"
) -> None:
    """One error line (ending in ``remedy``) when the checkpoint or summary at ``path`` was written
    by another configuration than ``cfg`` (the keys that change no result aside)."""
    # checkpoints from before the keys: the one shared network, no polish
    saved = {"tune_mode": "global", "tune_polish": 0, **saved}
    differ = [key for key, _, _ in config_differences(saved, asdict(cfg))]
    ignored = {"progress", "checkpoint_every", "threads"}
    if not (cfg.tune_map and cfg.tune_method == "search"):
        ignored.add("tune_polish")  # only a search fine-tuning polishes
    differ = [k for k in differ if k not in ignored]
    if differ:
        raise UavswarmError(f"{path} was written by another configuration (differs in {', '.join(differ)}); {remedy}")


def finished_run(out_dir: Path, cfg: GeneralistConfig) -> bool:
    """Whether ``out_dir`` holds a finished run (its ``training.json``) of ``cfg``; one error line
    when the summary cannot be read or was written by another configuration."""
    path = out_dir / SUMMARY_FILE
    if not path.exists():
        return False
    try:
        saved = json.loads(path.read_text())["config"]
        if not isinstance(saved, dict):
            raise TypeError(type(saved).__name__)
    except (OSError, ValueError, KeyError, TypeError) as error:
        why = type(error).__name__
        raise UavswarmError(f"{path}: not a readable run summary ({why}); delete it to train again") from None
    refuse_other_config(saved, cfg, path, "use another run directory, or delete it to train again")
    return True


def attach_logger(run, logger) -> None:
    """Give a built run (:class:`GeneralistRun`, or the fine-tuning's or expert iteration's) its
    TensorBoard ``logger``, and log the history it resumed with: a run that fails to build (bad
    weights, another configuration's checkpoint) leaves no log file in its folder."""
    run.logger = logger
    for entry in run.history:
        log_entry(logger, entry)


def log_entry(logger, entry: dict) -> None:
    """Every number of a history ``entry`` to the TensorBoard ``logger`` (if any) at its step."""
    if logger is not None:
        for key, value in entry.items():
            if key != "step" and isinstance(value, (int, float)):
                logger.log_scalar(key, value, step=entry["step"])


class GeneralistRun(StopsOnSignal):
    """One training run into ``out_dir``, resumed from its checkpoint when one is there."""

    def __init__(self, cfg: GeneralistConfig, out_dir: Path):
        self.cfg, self.out_dir, self.logger = cfg, Path(out_dir), None
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.env = make_env(cfg)
        self.net = make_net(cfg)
        actor = make_actor(self.net)
        self.explore = EGreedyModule(
            self.env.action_spec,
            eps_init=cfg.epsilon_start,
            eps_end=cfg.epsilon_end,
            annealing_num_steps=max(1, int(cfg.epsilon_fraction * cfg.steps * cfg.envs)),
            action_mask_key="action_mask",
        )
        self.policy = TensorDictSequential(actor, self.explore)
        self.loss, self.updater, self.optimizer = make_loss(cfg, actor)
        self.memory = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.buffer_size, device=cfg.device), batch_size=cfg.batch_size
        )
        torch.manual_seed(cfg.seed)
        self.collector = Collector(
            self.env, self.policy, frames_per_batch=cfg.envs, total_frames=-1, auto_register_policy_transforms=False
        )
        self.step = 0
        self.best = math.inf
        self.history: list[dict] = []  # one entry per evaluation and per logged interval
        # since the last logged interval (checkpointed, so that a resumed run logs the same entries)
        self.losses: list[float] = []
        self.returns: list[int] = []
        self.seconds = 0.0
        self.checkpoint_path = self.out_dir / CHECKPOINT_FILE
        if self.checkpoint_path.exists():
            self.load(load_checkpoint(self.checkpoint_path))

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict:
        return {
            "config": asdict(self.cfg),
            "step": self.step,
            "best": self.best,
            "seconds": self.seconds,
            "history": self.history,
            "losses": self.losses,
            "returns": self.returns,
            "net": self.net.state_dict(),
            "loss": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "explore": self.explore.state_dict(),
            "memory": self.memory.state_dict(),
            "env": self.env.get_state(),
            "carrier": self.collector._carrier.to_dict(),
            "torch_rng": torch.get_rng_state(),
        }

    def load(self, state: dict) -> None:
        refuse_other_config(state["config"], self.cfg, self.checkpoint_path)
        self.step, self.best, self.seconds = int(state["step"]), float(state["best"]), float(state["seconds"])
        self.history = list(state["history"])
        self.losses, self.returns = list(state.get("losses", [])), list(state.get("returns", []))
        self.net.load_state_dict(state["net"])
        self.loss.load_state_dict(state["loss"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.explore.load_state_dict(state["explore"])
        self.memory.load_state_dict(state["memory"])
        self.env.set_state(state["env"])
        carrier = self.collector._carrier
        self.collector._carrier = carrier.update(TensorDict(state["carrier"], batch_size=carrier.batch_size))
        torch.set_rng_state(state["torch_rng"])

    # ------------------------------------------------------------------ the loop
    def _log(self, entry: dict) -> None:
        log_entry(self.logger, entry)

    def evaluate(self) -> None:
        evaluate_and_keep(self)

    def run(self) -> dict:
        """Train to ``cfg.steps`` collector steps; returns the summary written to ``training.json``."""
        cfg = self.cfg
        progress = tqdm(total=cfg.steps, initial=self.step, desc="steps", disable=not cfg.progress)
        started = time.perf_counter() - self.seconds
        with self.stop_signals(), progress:
            if self.step < cfg.steps:
                for data in self.collector:
                    self.step += 1
                    data = data.reshape(-1)
                    stored = data.select(*STORED, *(("next", k) for k in STORED_NEXT))
                    self.memory.extend(stored)
                    self.explore.step(cfg.envs)
                    done = data["next", "done"].view(-1)
                    if done.any():
                        self.returns += data["next", "total_actions"].view(-1)[done].tolist()
                    ready = len(self.memory) >= max(cfg.learning_starts, cfg.batch_size)
                    if ready and self.step % cfg.update_every == 0:
                        batch = self.memory.sample()
                        loss = self.loss(batch)["loss"]
                        if cfg.imitation > 0:
                            loss = loss + cfg.imitation * margin_loss(self.net, batch, cfg.margin)
                        self.optimizer.zero_grad()
                        loss.backward()
                        torch.nn.utils.clip_grad_norm_(self.net.parameters(), cfg.grad_clip)
                        self.optimizer.step()
                        self.updater.step()
                        self.losses.append(float(loss.detach()))
                    progress.update(1)
                    if self.step % LOG_EVERY == 0:
                        entry = {"step": self.step, "epsilon": float(self.explore.eps)}
                        if self.losses:
                            entry["loss"] = sum(self.losses) / len(self.losses)
                        if self.returns:
                            entry["train_episode_actions"] = sum(self.returns) / len(self.returns)
                        self.history.append(entry)
                        self._log(entry)
                        self.losses, self.returns = [], []
                    if cfg.eval_every and self.step % cfg.eval_every == 0:
                        self.evaluate()
                    if self.step >= cfg.steps:
                        break
                    if self.stop_signal is not None:
                        self.seconds = time.perf_counter() - started
                        save_checkpoint(self.checkpoint_path, self.state_dict())
                        raise self.interrupted(f"at step {self.step}", self.checkpoint_path)
                    if cfg.checkpoint_every and self.step % cfg.checkpoint_every == 0:
                        self.seconds = time.perf_counter() - started
                        save_checkpoint(self.checkpoint_path, self.state_dict())
        self.seconds = time.perf_counter() - started
        if not (self.out_dir / WEIGHTS_FILE).exists() or not cfg.eval_every:
            self.evaluate()
        summary = {
            "config": asdict(cfg),
            "steps": self.step,
            "transitions": self.step * cfg.envs,
            "seconds": self.seconds,
            "best_validation_actions_per_cell": self.best,
            "history": self.history,
        }
        write_json_atomic(self.out_dir / SUMMARY_FILE, summary)
        self.collector.shutdown()
        self.checkpoint_path.unlink(missing_ok=True)
        return summary
