"""Entry point: ``python -m uavswarm.plan map=9x9 uavs=3 planner=optimal [objective=...] [key=value ...]``.

Composes the Hydra config (``conf/plan.yaml``), plans, prints the plan's figures and writes
``plan.json`` (:mod:`uavswarm.planners.plan_file`) and ``plan.png`` (each UAV's path on the map)
into the Hydra output directory under ``outputs/``. Both are written only once the plan exists,
so a failed run never replaces an earlier run's outputs. ``-m planner=optimal,greedy`` sweeps.
"""

from __future__ import annotations

import os
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from uavswarm.cli import guard
from uavswarm.errors import UavswarmError, exit_on_user_error
from uavswarm.planners import Plan, make_plan, write_plan
from uavswarm.task.maps import map_from_config

GROUPS = ["map", "planner"]
FIGURE_FILE = "plan.png"


@hydra.main(config_path="../conf", config_name="plan", version_base="1.3")
def main(cfg: DictConfig) -> int:
    try:
        plan = plan_from_config(OmegaConf.to_container(cfg, resolve=True))
    except UavswarmError as error:
        exit_on_user_error(error)
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    write_figure(out_dir / FIGURE_FILE, plan)
    path = write_plan(out_dir, plan)
    print(summary_text(plan))
    print(f"plan: {path}")
    return plan.total_actions


def plan_from_config(values: dict) -> Plan:
    """Validate the composed config (a plain dict) and plan."""
    uavs = values.get("uavs")
    if isinstance(uavs, bool) or not isinstance(uavs, int) or uavs < 1:
        raise UavswarmError(f"uavs must be a positive integer, got {uavs!r}")
    map_cfg = values.get("map") or {}
    layout = map_from_config(map_cfg.get("name"), map_cfg.get("path"), map_cfg.get("grid"), uavs, map_cfg.get("starts"))
    options = dict(values.get("planner") or {})
    name = options.pop("name", None)
    return make_plan(layout, name, objective=values.get("objective"), time_limit=values.get("time_limit"), **options)


def summary_text(plan: Plan) -> str:
    """The plan's figures, one per line."""
    proof = "proven optimal" if plan.optimal else f"not proven optimal (lower bound {plan.bound})"
    uavs = len(plan.map.starts)
    return "\n".join(
        [
            f"{plan.planner} on {plan.map.name} with {uavs} UAV(s): {plan.objective} {plan.value}, {proof}",
            f"total actions: {plan.total_actions}",
            f"cycles: {plan.cycles}",
            f"sum of path lengths: {plan.sum_path_lengths}",
            f"covered: {plan.covered}",
            f"seconds: {plan.seconds:.2f}",
        ]
    )


def write_figure(path: Path, plan: Plan) -> None:
    """``plan.png``: the map with each UAV's path in its own colour (written atomically)."""
    # The plotting module brings in torch (through the environment's move table): load it only
    # once a plan exists.
    from uavswarm.task.plots import paths_figure, save_figure

    proof = "optimal" if plan.optimal else f"bound {plan.bound}"
    title = f"{plan.planner}: {plan.total_actions} actions\n{plan.objective} {plan.value} ({proof})"
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    save_figure(paths_figure(plan.map, [(title, plan.actions)]), tmp)
    os.replace(tmp, path)


if __name__ == "__main__":
    guard(groups=GROUPS)
    main()
