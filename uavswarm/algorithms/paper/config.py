"""The paper's learner's configuration (``conf/model/proposed.yaml``, ``puente2022.yaml``) and
its fidelity switches (``conf/fidelity/``); docs/reproduction.md explains each switch."""

from __future__ import annotations

from dataclasses import dataclass, field

from uavswarm.errors import UavswarmError
from uavswarm.task.rewards import Rewards
from uavswarm.validation import build, check_range, choice, hidden_sizes, integer

# Every departure of the authors' code from textbook Q-learning (docs/reproduction.md,
# "Fidelity switches"): first value the authors' behaviour (the default), second the textbook
# (or as-described) alternative.
FIDELITY_CHOICES: dict[str, tuple[str, str]] = {
    "td_target": ("argmax_index", "max_value"),
    "output": ("softmax", "linear"),
    "train_map_plane": ("zeros", "map"),
    "obstacle_marking": ("after_first_cycle", "never"),
    "positions_plane": ("trail", "current"),
    "global_net_reset": ("every_episode", "never"),
    "uav_identity": ("none", "own_plane"),
    "global_memory": ("per_uav", "collective"),
    "next_state": ("own_move", "after_cycle"),
}


@dataclass(frozen=True)
class Fidelity:
    """The nine fidelity switches; the defaults reproduce the authors' code."""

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
class Exploration:
    """Epsilon-greedy, epsilon multiplied by ``decay`` after every episode, never below ``floor``."""

    epsilon: float = 0.49
    decay: float = 0.93
    floor: float = 0.05


@dataclass(frozen=True)
class PaperConfig:
    """One of the paper's learning systems (a preset of ``conf/model/``, ``kind: paper``)."""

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


ACTIVATIONS = ("relu", "linear", "tanh")
# The paper's memory is 60 transitions; far larger ones only cost memory and time (each update
# fits the whole memory), so a size past this is a typo, not an experiment.
MAX_MEMORY = 100_000


def config_from_dict(values: dict) -> PaperConfig:
    """Validate a ``model`` of kind ``paper``."""
    values = dict(values)
    rewards = build(Rewards, values.pop("rewards", {}), "model.rewards")
    exploration = build(Exploration, values.pop("exploration", {}), "model.exploration")
    hidden = hidden_sizes(values.pop("hidden", [1013]))
    model = build(PaperConfig, values, "model")
    model = PaperConfig(**{**model.__dict__, "hidden": hidden, "rewards": rewards, "exploration": exploration})
    choice(model.hidden_activation, "model.hidden_activation", ACTIVATIONS)
    choice(model.optimizer, "model.optimizer", ("sgd", "rmsprop"))
    check_range(model.lr, "model.lr", 0.0, 10.0, low_open=True)
    check_range(model.gamma, "model.gamma", 0.0, 1.0)
    check_range(model.rmsprop_rho, "model.rmsprop_rho", 0.0, 1.0)
    integer(model.memory_size, "model.memory_size", 1, MAX_MEMORY)
    integer(model.epochs, "model.epochs", 1)
    integer(model.batch_size, "model.batch_size", 1)
    if model.batch_size < model.memory_size:
        raise UavswarmError(
            f"model.batch_size ({model.batch_size}) must be at least model.memory_size ({model.memory_size}): "
            "the paper's learner fits the whole memory as one batch"
        )
    ex = model.exploration
    check_range(ex.epsilon, "model.exploration.epsilon", 0.0, 1.0)
    check_range(ex.decay, "model.exploration.decay", 0.0, 1.0)
    check_range(ex.floor, "model.exploration.floor", 0.0, 1.0)
    return model


def fidelity_from_dict(values: dict) -> Fidelity:
    """Validate the ``fidelity`` switches."""
    fidelity = build(Fidelity, values, "fidelity")
    for key, choices in FIDELITY_CHOICES.items():
        value = getattr(fidelity, key)
        if value not in choices:
            raise UavswarmError(f"fidelity.{key} must be {choices[0]} or {choices[1]}, got {value!r}")
    return fidelity
