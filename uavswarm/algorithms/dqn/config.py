"""The DQN's configuration (``conf/model/dqn.yaml``, ``kind: dqn``); every key is documented
once, in that file."""

from __future__ import annotations

from dataclasses import dataclass, field

from uavswarm.errors import UavswarmError
from uavswarm.task.rewards import Rewards
from uavswarm.validation import build, check_range, choice, hidden_sizes, integer


@dataclass(frozen=True)
class DQNConfig:
    """The DQN system: textbook targets, a target network, masking, self-imitation."""

    name: str = "dqn"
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


# Past these the run is a typo rather than an experiment, and would fail allocating memory.
MAX_BUFFER = 10_000_000
MAX_ENVS = 4096


def config_from_dict(values: dict) -> DQNConfig:
    """Validate a ``model`` of kind ``dqn``."""
    values = dict(values)
    rewards = build(Rewards, values.pop("rewards", {}), "model.rewards")
    hidden = hidden_sizes(values.pop("hidden", [256, 256]))
    model = build(DQNConfig, values, "model")
    model = DQNConfig(**{**model.__dict__, "hidden": hidden, "rewards": rewards})
    choice(model.loss, "model.loss", ("smooth_l1", "l2"))
    choice(model.explore, "model.explore", ("uniform", "frontier"))
    if model.explore == "frontier" and not model.masked:
        raise UavswarmError("model.explore=frontier draws among allowed moves: it needs model.masked=true")
    choice(model.view, "model.view", ("egocentric", "absolute"))
    if model.view == "egocentric" and not model.own_position_plane:
        raise UavswarmError(
            "model.view=egocentric centres on the own-position plane: it needs model.own_position_plane=true"
        )
    choice(model.reward, "model.reward", ("coverage", "paper"))
    choice(model.hidden_activation, "model.hidden_activation", ("relu", "linear", "tanh"))
    check_range(model.lr, "model.lr", 0.0, 10.0, low_open=True)
    check_range(model.gamma, "model.gamma", 0.0, 1.0)
    check_range(model.tau, "model.tau", 0.0, 1.0, low_open=True)
    for key in ("batch_size", "updates_per_cycle", "frames", "eval_every", "n_steps"):
        integer(getattr(model, key), f"model.{key}", 1)
    integer(model.buffer_size, "model.buffer_size", 1, MAX_BUFFER)
    integer(model.envs_per_seed, "model.envs_per_seed", 1, MAX_ENVS)
    integer(model.learning_starts, "model.learning_starts", 0)
    integer(model.episode_cycles, "model.episode_cycles", 0)
    check_range(model.epsilon_spread, "model.epsilon_spread", 0.0, 100.0)
    check_range(model.imitation, "model.imitation", 0.0, 100.0)
    check_range(model.margin, "model.margin", 0.0, 100.0)
    for key in ("epsilon_start", "epsilon_end", "epsilon_fraction"):
        check_range(getattr(model, key), f"model.{key}", 0.0, 1.0)
    return model
