"""The DQN's configuration (``conf/model/dqn.yaml``, ``kind: dqn``); every key is documented
once, in that file."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

import yaml

from uavswarm.errors import UavswarmError
from uavswarm.task.rewards import Rewards
from uavswarm.validation import build, check_range, choice, hidden_sizes, integer


@dataclass(frozen=True)
class DQNConfig:
    """The DQN system: textbook targets, a target network, masking, self-imitation.

    The fields have no defaults: ``conf/model/dqn.yaml`` holds every value, documented once
    (:func:`preset` reads it)."""

    name: str
    hidden: list[int]
    hidden_activation: str
    lr: float
    gamma: float
    double: bool
    loss: str
    tau: float
    buffer_size: int
    batch_size: int
    learning_starts: int
    updates_per_cycle: int
    grad_clip: float
    frames: int
    epsilon_start: float
    epsilon_end: float
    epsilon_fraction: float
    masked: bool
    own_position_plane: bool
    reward: str
    step_cost: float
    coverage_bonus: float
    eval_every: int
    envs_per_seed: int
    epsilon_spread: float
    episode_cycles: int
    return_bound: bool
    team_reward: bool
    view: str
    explore: str
    imitation: float
    margin: float
    uav_identity: bool
    n_steps: int
    rewards: Rewards


# Past these the run is a typo rather than an experiment, and would fail allocating memory.
MAX_BUFFER = 10_000_000
MAX_ENVS = 4096


def config_from_dict(values: dict) -> DQNConfig:
    """Validate a ``model`` of kind ``dqn``."""
    values = dict(values)
    missing = sorted({f.name for f in fields(DQNConfig)} - set(values))
    if missing:
        raise UavswarmError(f"missing key(s) in model: {', '.join(missing)} (conf/model/dqn.yaml has them all)")
    rewards = build(Rewards, values.pop("rewards"), "model.rewards")
    hidden = hidden_sizes(values.pop("hidden"))
    model = build(DQNConfig, {**values, "hidden": hidden, "rewards": rewards}, "model")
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


# The model keys a budget rule's ``large`` may set (``conf/sweep/dqn.yaml`` reads exactly these
# and ``frames`` through ``${dqn_budget:KEY}``).
RULE_KEYS = ("envs_per_seed", "epsilon_fraction", "epsilon_end", "imitation")


def sized_budget(free_cells: int, rule: dict) -> dict:
    """The DQN's training budget by map size, one rule for every case (``conf/sweep/dqn.yaml``'s
    ``budget_rule``): a map with more than ``rule["above"]`` free cells trains for
    ``rule["frames_per_free_cell"]`` cycles per free cell with the settings in ``rule["large"]``;
    a smaller map keeps the model's defaults (an empty dict). A malformed rule is one
    :class:`UavswarmError`."""
    if not isinstance(rule, dict) or set(rule) != {"above", "frames_per_free_cell", "large"}:
        raise UavswarmError(f"budget_rule must have the keys above, frames_per_free_cell and large, got {rule!r}")
    above = integer(rule["above"], "budget_rule.above", 0)
    per_cell = integer(rule["frames_per_free_cell"], "budget_rule.frames_per_free_cell", 1)
    large = rule["large"]
    if not isinstance(large, dict) or not set(large) <= set(RULE_KEYS):
        raise UavswarmError(f"budget_rule.large may set only {', '.join(RULE_KEYS)}, got {large!r}")
    if free_cells <= above:
        return {}
    return {**large, "frames": per_cell * free_cells}


PRESET = Path(__file__).resolve().parents[3] / "conf" / "model" / "dqn.yaml"


def preset_values() -> dict:
    """The keys and values of ``conf/model/dqn.yaml`` (``kind`` left out)."""
    values = yaml.safe_load(PRESET.read_text())
    values.pop("kind", None)
    return values


def preset(**overrides) -> DQNConfig:
    """The DQN as ``conf/model/dqn.yaml`` configures it, with ``overrides``."""
    return replace(config_from_dict(preset_values()), **overrides)
