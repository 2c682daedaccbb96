"""Hydra's composed training config (a plain dict) into a typed :class:`TrainConfig`, once, at
the entry point.

Every value is validated here or by its learner's ``config_from_dict``; a bad value, an unknown
key (``+foo=1``, a misspelt ``model.lrr``) or a key the chosen learner does not use is one
:class:`~uavswarm.errors.UavswarmError` line. Every key is documented once, in ``conf/``.
"""

from __future__ import annotations

from uavswarm.algorithms import learner
from uavswarm.algorithms.paper.config import Fidelity, fidelity_from_dict
from uavswarm.errors import UavswarmError
from uavswarm.rl.config import TrainConfig
from uavswarm.task.maps import map_from_group
from uavswarm.validation import flag, integer

# Top-level keys of conf/config.yaml; `budget_rule` is the DQN budget rule of conf/sweep/dqn.yaml,
# read by interpolation into model.* and ignored afterwards.
KNOWN_KEYS = frozenset(
    {
        *("map", "model", "mode", "fidelity", "uavs", "seeds", "episodes", "max_cycles"),
        *("device", "threads", "progress", "checkpoint_every", "budget_rule"),
    }
)
MAX_SEEDS = 1000


def train_config_from_dict(cfg: dict) -> TrainConfig:
    """Validate the composed training config into a :class:`TrainConfig`."""
    unknown = sorted(set(cfg) - KNOWN_KEYS)
    if unknown:
        raise UavswarmError(f"unknown key(s): {', '.join(unknown)} (conf/config.yaml lists the keys)")
    uavs = cfg.get("uavs")
    if isinstance(uavs, bool) or not isinstance(uavs, int) or uavs < 1:
        raise UavswarmError(f"uavs must be a positive integer, got {uavs!r}")
    mode = cfg.get("mode", {}).get("name") if isinstance(cfg.get("mode"), dict) else cfg.get("mode")
    if mode not in ("local", "global"):
        raise UavswarmError(f"mode must be local or global, got {mode!r}")
    map_cfg = cfg.get("map") or {}
    layout = map_from_group(map_cfg, uavs)
    model_values = dict(cfg.get("model") or {})
    kind = model_values.pop("kind", "paper")
    package = learner(kind)
    model = package.config_from_dict(model_values)
    fidelity = fidelity_from_dict(cfg.get("fidelity") or {})
    if kind != "paper" and fidelity != Fidelity():
        raise UavswarmError(
            f"the fidelity switches describe the authors' learner; model={model.name} is textbook by construction"
        )
    return TrainConfig(
        layout=layout,
        max_cycles=integer(cfg.get("max_cycles"), "max_cycles", 1),
        kind=kind,
        model=model,
        mode=mode,
        fidelity=fidelity,
        seeds=_seeds(cfg.get("seeds")),
        episodes=integer(cfg.get("episodes"), "episodes", 1),
        device=_device(cfg.get("device", "cpu")),
        threads=integer(cfg.get("threads", 1), "threads", 1),
        progress=flag(cfg.get("progress", True), "progress"),
        checkpoint_every=integer(cfg.get("checkpoint_every", 0), "checkpoint_every", 0),
    )


def _seeds(seeds) -> list[int]:
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        seeds = [seeds]
    if (
        not isinstance(seeds, list)
        or not seeds
        or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)
    ):
        raise UavswarmError(f"seeds must be a non-empty list of non-negative integers, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise UavswarmError(f"seeds must be distinct, got {seeds}")
    if len(seeds) > MAX_SEEDS:
        raise UavswarmError(f"at most {MAX_SEEDS} seeds run in one process, got {len(seeds)}")
    return seeds


def _device(device) -> str:
    import torch  # only for a config that is otherwise valid

    if not isinstance(device, str):
        raise UavswarmError(f"device must be a string such as cpu or cuda, got {device!r}")
    try:
        dev = torch.device(device)
    except RuntimeError:
        raise UavswarmError(f"unknown device {device!r}") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise UavswarmError(f"device {device!r} requested but no CUDA GPU is available")
    return device
