"""Typed training configuration, converted once from Hydra's composed dict at the entry point.

The library never sees Hydra: :func:`train_config_from_dict` validates a plain dict (what
``OmegaConf.to_container`` returns) into dataclasses and raises
:class:`~uavswarm.errors.UavswarmError` with one clear line for any bad value. Every key is
documented once, in ``conf/`` (the YAML files).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import torch

from uavswarm.errors import UavswarmError
from uavswarm.task.maps import Map, map_from_config

# Every departure of the authors' code from textbook Q-learning (PAPER.md), first value = the
# authors' behaviour (the default), second = the textbook (or as-described) alternative.
FIDELITY_CHOICES: dict[str, tuple[str, str]] = {
    "td_target": ("argmax_index", "max_value"),  # 1
    "output": ("softmax", "linear"),  # 2
    "train_map_plane": ("zeros", "map"),  # 3
    "obstacle_marking": ("after_first_cycle", "never"),  # 4
    "positions_plane": ("trail", "current"),  # 5
    "global_net_reset": ("every_episode", "never"),  # 6
    "uav_identity": ("none", "own_plane"),  # 7
    "global_memory": ("per_uav", "collective"),  # 8
    "next_state": ("own_move", "after_cycle"),  # 9
}


@dataclass(frozen=True)
class Fidelity:
    """The nine departure switches; defaults reproduce the authors' code."""

    td_target: str = "argmax_index"
    output: str = "softmax"
    train_map_plane: str = "zeros"
    obstacle_marking: str = "after_first_cycle"
    positions_plane: str = "trail"
    global_net_reset: str = "every_episode"
    uav_identity: str = "none"
    global_memory: str = "per_uav"
    next_state: str = "own_move"


@dataclass(frozen=True)
class Rewards:
    new_cell: float = 29.40
    revisit: float = -31.66
    invalid: float = -45.44


@dataclass(frozen=True)
class Exploration:
    epsilon: float = 0.49
    decay: float = 0.93
    floor: float = 0.05


@dataclass(frozen=True)
class ModelConfig:
    """One learning system (a preset of ``conf/model/``)."""

    name: str = "proposed"
    hidden: list[int] = field(default_factory=lambda: [1013])
    hidden_activation: str = "relu"
    optimizer: str = "sgd"
    lr: float = 0.01
    rmsprop_rho: float = 0.9
    rmsprop_eps: float = 1e-7
    gamma: float = 0.83
    memory_size: int = 60
    batch_size: int = 63
    epochs: int = 2
    rewards: Rewards = field(default_factory=Rewards)
    exploration: Exploration = field(default_factory=Exploration)


@dataclass(frozen=True)
class DQNConfig:
    """The DQN system (``conf/model/dqn.yaml``): textbook targets, a target network, masking."""

    name: str = "dqn"
    kind: str = "dqn"
    hidden: list[int] = field(default_factory=lambda: [256, 256])
    hidden_activation: str = "relu"
    lr: float = 5e-4
    gamma: float = 0.98
    double: bool = True
    loss: str = "smooth_l1"
    tau: float = 0.01
    buffer_size: int = 50_000
    batch_size: int = 128
    learning_starts: int = 500
    updates_per_cycle: int = 1
    grad_clip: float = 10.0
    frames: int = 3_000
    epsilon_start: float = 0.5
    epsilon_end: float = 0.2
    epsilon_fraction: float = 0.5
    masked: bool = True
    own_position_plane: bool = True
    reward: str = "coverage"
    step_cost: float = 1.0
    coverage_bonus: float = 1.0
    eval_every: int = 250
    envs_per_seed: int = 16
    epsilon_spread: float = 7.0
    episode_cycles: int = 0
    return_bound: bool = True
    team_reward: bool = True
    view: str = "egocentric"
    explore: str = "frontier"
    imitation: float = 1.0
    margin: float = 0.8
    uav_identity: bool = True
    n_steps: int = 1
    rewards: Rewards = field(default_factory=Rewards)


@dataclass(frozen=True)
class TrainConfig:
    """A whole training run: map, swarm, system, budget."""

    layout: Map
    mode: str
    model: ModelConfig | DQNConfig
    fidelity: Fidelity
    seeds: list[int]
    episodes: int
    max_cycles: int
    device: str = "cpu"
    threads: int = 1
    progress: bool = True

    @property
    def n_uavs(self) -> int:
        return len(self.layout.starts)

    @property
    def n_nets(self) -> int:
        return 1 if self.mode == "global" else self.n_uavs


def _build(cls, values: Any, where: str):
    if not isinstance(values, dict):
        raise UavswarmError(f"{where} must be a mapping, got {values!r}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise UavswarmError(f"unknown key(s) in {where}: {', '.join(unknown)}")
    out = {}
    for key, value in values.items():
        kind = known[key].type
        name = f"{where}.{key}"
        if kind == "float":
            out[key] = _number(value, name)
        elif kind == "int":
            out[key] = _integer(value, name)
        elif kind == "str":
            if not isinstance(value, str):
                raise UavswarmError(f"{name} must be a string, got {value!r}")
            out[key] = value
        else:
            out[key] = value
    return cls(**out)


def _number(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UavswarmError(f"{name} must be a number, got {value!r}")
    return float(value)


def _integer(value: Any, name: str, minimum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise UavswarmError(f"{name} must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise UavswarmError(f"{name} must be at least {minimum}, got {value}")
    return value


def _check_range(value: float, name: str, low: float, high: float, low_open: bool = False) -> None:
    if not (low < value <= high if low_open else low <= value <= high):
        bracket = "(" if low_open else "["
        raise UavswarmError(f"{name} must be in {bracket}{low}, {high}], got {value}")


def dqn_config_from_dict(values: dict) -> DQNConfig:
    """Validate a ``model`` of kind ``dqn``."""
    values = dict(values)
    rewards = _build(Rewards, values.pop("rewards", {}), "model.rewards")
    hidden = _hidden(values.pop("hidden", [256, 256]))
    for flag in ("double", "masked", "own_position_plane", "return_bound", "team_reward", "uav_identity"):
        if flag in values and not isinstance(values[flag], bool):
            raise UavswarmError(f"model.{flag} must be true or false, got {values[flag]!r}")
    model = _build(DQNConfig, values, "model")
    model = DQNConfig(**{**model.__dict__, "hidden": hidden, "rewards": rewards})
    if model.loss not in ("smooth_l1", "l2"):
        raise UavswarmError(f"model.loss must be smooth_l1 or l2, got {model.loss!r}")
    if model.explore not in ("uniform", "frontier"):
        raise UavswarmError(f"model.explore must be uniform or frontier, got {model.explore!r}")
    if model.explore == "frontier" and not model.masked:
        raise UavswarmError("model.explore=frontier draws among allowed moves: it needs model.masked=true")
    if model.view not in ("egocentric", "absolute"):
        raise UavswarmError(f"model.view must be egocentric or absolute, got {model.view!r}")
    if model.view == "egocentric" and not model.own_position_plane:
        raise UavswarmError(
            "model.view=egocentric centres on the own-position plane: it needs model.own_position_plane=true"
        )
    if model.reward not in ("coverage", "paper"):
        raise UavswarmError(f"model.reward must be coverage or paper, got {model.reward!r}")
    if model.hidden_activation not in ("relu", "linear", "tanh"):
        raise UavswarmError(f"model.hidden_activation must be relu, linear or tanh, got {model.hidden_activation!r}")
    _check_range(model.lr, "model.lr", 0.0, 10.0, low_open=True)
    _check_range(model.gamma, "model.gamma", 0.0, 1.0)
    _check_range(model.tau, "model.tau", 0.0, 1.0, low_open=True)
    for key in ("buffer_size", "batch_size", "updates_per_cycle", "frames", "eval_every", "envs_per_seed", "n_steps"):
        _integer(getattr(model, key), f"model.{key}", 1)
    _integer(model.learning_starts, "model.learning_starts", 0)
    _integer(model.episode_cycles, "model.episode_cycles", 0)
    _check_range(model.epsilon_spread, "model.epsilon_spread", 0.0, 100.0)
    _check_range(model.imitation, "model.imitation", 0.0, 100.0)
    _check_range(model.margin, "model.margin", 0.0, 100.0)
    for key in ("epsilon_start", "epsilon_end", "epsilon_fraction"):
        _check_range(getattr(model, key), f"model.{key}", 0.0, 1.0)
    return model


def _hidden(hidden) -> list[int]:
    if isinstance(hidden, int):
        hidden = [hidden]
    if not isinstance(hidden, list) or not hidden or not all(isinstance(h, int) and h > 0 for h in hidden):
        raise UavswarmError(f"model.hidden must be a positive integer or a list of them, got {hidden!r}")
    return hidden


def model_config_from_dict(values: dict) -> ModelConfig | DQNConfig:
    """Validate the ``model`` config group (``kind: paper`` or ``kind: dqn``)."""
    values = dict(values)
    kind = values.pop("kind", "paper")
    if kind == "dqn":
        return dqn_config_from_dict(values)
    if kind != "paper":
        raise UavswarmError(f"model.kind must be paper or dqn, got {kind!r}")
    rewards = _build(Rewards, values.pop("rewards", {}), "model.rewards")
    exploration = _build(Exploration, values.pop("exploration", {}), "model.exploration")
    hidden = _hidden(values.pop("hidden", [1013]))
    model = _build(ModelConfig, values, "model")
    model = ModelConfig(**{**model.__dict__, "hidden": hidden, "rewards": rewards, "exploration": exploration})
    if model.hidden_activation not in ("relu", "linear", "tanh"):
        raise UavswarmError(f"model.hidden_activation must be relu, linear or tanh, got {model.hidden_activation!r}")
    if model.optimizer not in ("sgd", "rmsprop"):
        raise UavswarmError(f"model.optimizer must be sgd or rmsprop, got {model.optimizer!r}")
    _check_range(model.lr, "model.lr", 0.0, 10.0, low_open=True)
    _check_range(model.gamma, "model.gamma", 0.0, 1.0)
    _check_range(model.rmsprop_rho, "model.rmsprop_rho", 0.0, 1.0)
    _integer(model.memory_size, "model.memory_size", 1)
    _integer(model.epochs, "model.epochs", 1)
    _integer(model.batch_size, "model.batch_size", 1)
    if model.batch_size < model.memory_size:
        raise UavswarmError(
            f"model.batch_size ({model.batch_size}) must be at least model.memory_size ({model.memory_size}): "
            "the paper's learner fits the whole memory as one batch"
        )
    ex = model.exploration
    _check_range(ex.epsilon, "model.exploration.epsilon", 0.0, 1.0)
    _check_range(ex.decay, "model.exploration.decay", 0.0, 1.0)
    _check_range(ex.floor, "model.exploration.floor", 0.0, 1.0)
    return model


def fidelity_from_dict(values: dict) -> Fidelity:
    """Validate the ``fidelity`` switches."""
    fidelity = _build(Fidelity, values, "fidelity")
    for key, choices in FIDELITY_CHOICES.items():
        value = getattr(fidelity, key)
        if value not in choices:
            raise UavswarmError(f"fidelity.{key} must be {choices[0]} or {choices[1]}, got {value!r}")
    return fidelity


def train_config_from_dict(cfg: dict) -> TrainConfig:
    """Validate the composed training config (a plain dict) into a :class:`TrainConfig`."""
    uavs = cfg.get("uavs")
    if isinstance(uavs, bool) or not isinstance(uavs, int) or uavs < 1:
        raise UavswarmError(f"uavs must be a positive integer, got {uavs!r}")
    mode = cfg.get("mode", {}).get("name") if isinstance(cfg.get("mode"), dict) else cfg.get("mode")
    if mode not in ("local", "global"):
        raise UavswarmError(f"mode must be local or global, got {mode!r}")
    map_cfg = cfg.get("map") or {}
    layout = map_from_config(map_cfg.get("name"), map_cfg.get("path"), map_cfg.get("grid"), uavs, map_cfg.get("starts"))
    seeds = cfg.get("seeds")
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        seeds = [seeds]
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise UavswarmError(f"seeds must be a non-empty list of non-negative integers, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise UavswarmError(f"seeds must be distinct, got {seeds}")
    device = cfg.get("device", "cpu")
    if not isinstance(device, str):
        raise UavswarmError(f"device must be a string such as cpu or cuda, got {device!r}")
    try:
        dev = torch.device(device)
    except RuntimeError:
        raise UavswarmError(f"unknown device {device!r}") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise UavswarmError(f"device {device!r} requested but no CUDA GPU is available")
    model = model_config_from_dict(cfg.get("model") or {})
    fidelity = fidelity_from_dict(cfg.get("fidelity") or {})
    if isinstance(model, DQNConfig) and fidelity != Fidelity():
        raise UavswarmError(
            "the fidelity switches describe the authors' learner; model=dqn is textbook by construction"
        )
    return TrainConfig(
        layout=layout,
        mode=mode,
        model=model,
        fidelity=fidelity,
        seeds=seeds,
        episodes=_integer(cfg.get("episodes"), "episodes", 1),
        max_cycles=_integer(cfg.get("max_cycles"), "max_cycles", 1),
        device=device,
        threads=_integer(cfg.get("threads", 1), "threads", 1),
        progress=bool(cfg.get("progress", True)),
    )
