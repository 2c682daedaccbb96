"""Entry point: ``python -m uavswarm.plan map=9x9 uavs=3 planner=optimal [objective=...] [key=value ...]``.

Composes the Hydra config (``conf/plan.yaml``), plans, prints the plan's figures and writes
``plan.json`` (:mod:`uavswarm.planners.plan_file`) and ``plan.png`` (each UAV's path on the map)
into the Hydra output directory under ``outputs/``. Both are written only once the plan exists,
so a failed run never replaces an earlier run's outputs. ``-m planner=optimal,greedy`` sweeps.

Sizes are checked before the map is built: a map file over ``MAX_MAP_FILE_BYTES`` is not read,
and a map over the planners' limits (:func:`uavswarm.planners.core.check_size`: 1,000,000 cells,
free cells x UAVs, no more UAVs than free cells) is refused before its start cells are laid out.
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
from uavswarm.planners.core import MAX_CELLS, check_size
from uavswarm.task.maps import map_from_group, parse_grid, read_map_file

GROUPS = ["map", "planner"]
FIGURE_FILE = "plan.png"
# A map file larger than this holds more than MAX_CELLS cells in either format ("." / "#" per
# cell, or numbers with separators): it is refused unread.
MAX_MAP_FILE_BYTES = 16 * MAX_CELLS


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
    check_map_size(map_cfg, uavs)
    layout = map_from_group(map_cfg, uavs)
    if map_cfg.get("kind") in ("geo", "image", "random"):  # their size is known once built
        check_size(layout.name, layout.height * layout.width, layout.free_cells, uavs)
    options = dict(values.get("planner") or {})
    name = options.pop("name", None)
    return make_plan(layout, name, objective=values.get("objective"), time_limit=values.get("time_limit"), **options)


def check_map_size(map_cfg: dict, uavs: int) -> None:
    """Refuse a map too large to plan, or with fewer free cells than ``uavs``, before it is built.

    Anything else wrong with the map is left to :func:`~uavswarm.task.maps.map_from_config`,
    which reports it in its own words.
    """
    path, grid = map_cfg.get("path"), map_cfg.get("grid")
    if map_cfg.get("kind") in ("geo", "image"):
        return  # not a text map: checked once built (geo maps bound their cells before rasterising)
    if path and path != "???":
        file = Path(path)
        if not file.is_file():
            return
        size = file.stat().st_size
        if size > MAX_MAP_FILE_BYTES:
            raise UavswarmError(
                f"map file {file} has {size:,} bytes, more than a map of at most {MAX_CELLS:,} cells takes "
                f"({MAX_MAP_FILE_BYTES:,}): use a smaller map"
            )
        rows = read_map_file(file)
        name = map_cfg.get("name") or file.stem
    elif isinstance(grid, list | tuple) and grid and all(isinstance(row, str) for row in grid):
        name = map_cfg.get("name") or "map"
        rows = parse_grid("\n".join(grid), name)
    else:
        return
    check_size(name, len(rows) * len(rows[0]), sum(row.count(".") for row in rows), uavs)


def summary_text(plan: Plan) -> str:
    """The plan's figures, one per line."""
    gap = "" if plan.gap is None else f", gap at most {100 * plan.gap:.1f}%"
    proof = "proven optimal" if plan.optimal else f"not proven optimal (lower bound {plan.bound}{gap})"
    uavs = len(plan.map.starts)
    return "\n".join(
        [
            f"{plan.planner} on {plan.map.name} with {uavs} UAV(s): {plan.objective} {plan.value}, {proof}",
            f"total actions: {plan.total_actions}",
            f"cycles: {plan.cycles}",
            f"sum of path lengths: {plan.sum_path_lengths}",
            f"covered: {plan.covered}",
            f"seconds: {plan.seconds:.2f}",
            *(f"{key.replace('_', ' ')}: {value}" for key, value in plan.details.items()),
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
    guard("plan", groups=GROUPS)
    main()
