"""The generalist's settings (``conf/generalist.yaml`` documents every key once)."""

from __future__ import annotations

import re
from dataclasses import dataclass, fields
from pathlib import Path

from uavswarm.errors import UavswarmError
from uavswarm.task.suite import case, cases
from uavswarm.validation import build, check_range, integer

METHODS = ("dqn", "expert")
EXPERT_SEARCHES = ("branch", "all")
TUNE_METHODS = ("search", "dqn")
TUNE_MODES = ("global", "local")


@dataclass(frozen=True)
class GeneralistConfig:
    """What a generalist training run does; the fields have no defaults (the YAML holds them)."""

    seed: int
    # training maps
    min_size: int
    max_size: int
    max_uavs: int
    max_density: float
    # network
    radius: int
    channels: int
    hidden: int
    # DQN
    lr: float
    gamma: float
    tau: float
    batch_size: int
    buffer_size: int
    learning_starts: int
    update_every: int
    grad_clip: float
    imitation: float
    margin: float
    epsilon_start: float
    epsilon_end: float
    epsilon_fraction: float
    # expert iteration (method=expert)
    method: str
    expert_maps: int
    expert_search: str
    expert_flights: int
    expert_updates: int
    expert_eval_every: int
    # experience and bookkeeping
    envs: int
    steps: int
    eval_every: int
    eval_maps: int
    checkpoint_every: int
    init: str
    tune_map: str
    tune_method: str
    tune_mode: str
    tune_rounds: int
    tune_patience: int
    tune_flights: int
    tune_updates: int
    tune_polish: int
    device: str
    threads: int
    progress: bool


def config_from_dict(values: dict) -> GeneralistConfig:
    """Validate a plain dict into a :class:`GeneralistConfig` (one error line when wrong)."""
    missing = sorted({f.name for f in fields(GeneralistConfig)} - set(values))
    if missing:
        raise UavswarmError(f"generalist config lacks {', '.join(missing)}")
    cfg = build(GeneralistConfig, values, "generalist")
    integer(cfg.seed, "seed", 0)
    integer(cfg.min_size, "min_size", 2)
    integer(cfg.max_size, "max_size", cfg.min_size)
    integer(cfg.max_uavs, "max_uavs", 1)
    check_range(cfg.max_density, "max_density", 0.0, 0.5)
    for key in ("radius", "channels", "hidden", "batch_size", "update_every", "envs", "steps", "threads"):
        integer(getattr(cfg, key), key, 1)
    integer(cfg.buffer_size, "buffer_size", cfg.batch_size)
    integer(cfg.expert_eval_every, "expert_eval_every", 1)
    for key in ("tune_rounds", "tune_flights", "tune_updates", "expert_maps", "expert_flights", "expert_updates"):
        integer(getattr(cfg, key), key, 1)
    for key in ("learning_starts", "eval_every", "checkpoint_every", "tune_patience", "tune_polish"):
        integer(getattr(cfg, key), key, 0)
    integer(cfg.eval_maps, "eval_maps", 0, len(cases("validation")))  # 0: all of them
    if not re.fullmatch(r"cpu|cuda(:\d+)?", str(cfg.device)):
        raise UavswarmError(f"device must be cpu, cuda or cuda:N, got {cfg.device!r}")
    check_range(cfg.lr, "lr", 0.0, 1.0, low_open=True)
    check_range(cfg.gamma, "gamma", 0.0, 1.0)
    check_range(cfg.tau, "tau", 0.0, 1.0, low_open=True)
    check_range(cfg.grad_clip, "grad_clip", 0.0, 1e9, low_open=True)
    check_range(cfg.imitation, "imitation", 0.0, 1e6)
    check_range(cfg.margin, "margin", 0.0, 1e6)
    for key in ("epsilon_start", "epsilon_end", "epsilon_fraction"):
        check_range(getattr(cfg, key), key, 0.0, 1.0)
    if cfg.method not in METHODS:
        raise UavswarmError(f"method must be one of {', '.join(METHODS)}, got {cfg.method!r}")
    if cfg.expert_search not in EXPERT_SEARCHES:
        raise UavswarmError(f"expert_search must be one of {', '.join(EXPERT_SEARCHES)}, got {cfg.expert_search!r}")
    if cfg.method == "expert" and not cfg.init:
        raise UavswarmError("method=expert improves given weights: set init=FILE (e.g. the DQN stage's)")
    if cfg.method == "expert" and (cfg.tune_map or cfg.device != "cpu"):
        raise UavswarmError(
            "method=expert runs the search over random training maps on the CPU: "
            "leave tune_map empty and set device=cpu"
        )
    if cfg.tune_method not in TUNE_METHODS:
        raise UavswarmError(f"tune_method must be one of {', '.join(TUNE_METHODS)}, got {cfg.tune_method!r}")
    if cfg.tune_mode not in TUNE_MODES:
        raise UavswarmError(f"tune_mode must be one of {', '.join(TUNE_MODES)}, got {cfg.tune_mode!r}")
    if cfg.tune_mode == "local" and not (cfg.tune_map and cfg.tune_method == "search"):
        raise UavswarmError(
            "tune_mode=local (a network per UAV) is a search fine-tuning: set tune_map=CASE, tune_method=search"
        )
    if cfg.tune_map and cfg.tune_method == "search" and cfg.device != "cpu":
        raise UavswarmError(f"tune_method=search flies its flights on the CPU: set device=cpu, got {cfg.device!r}")
    if cfg.tune_map:
        case(cfg.tune_map)  # an unknown case is one error line, before anything is built
    if cfg.init and not Path(cfg.init).is_file():
        raise UavswarmError(f"init={cfg.init}: no such file (a generalist.pt to start from)")
    return cfg
