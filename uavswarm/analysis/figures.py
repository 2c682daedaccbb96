"""The report's figures: box plots of best total actions, learning curves and best paths.

Every function takes the table's :class:`~uavswarm.analysis.table.Row` objects (and the planners'
yardsticks), writes one PNG and returns its path.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from uavswarm.analysis.table import Row, Yardstick
from uavswarm.task.plots import paths_figure, save_figure

MODEL_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
MODE_STYLES = {"local": "-", "global": "--"}


def config_name(row: Row) -> str:
    """``proposed local``, or ``proposed baseline`` with one UAV (local and global coincide)."""
    mode = "baseline" if row.key.uavs == 1 and row.key.mode == "local" else row.key.mode
    return f"{row.key.model} {mode}"


def _model_colours(rows: Sequence[Row]) -> dict[str, str]:
    models = list(dict.fromkeys(r.key.model for r in rows))
    return {m: MODEL_COLOURS[i % len(MODEL_COLOURS)] for i, m in enumerate(models)}


def box_plots(rows: Sequence[Row], yardsticks: dict[tuple[str, int], Yardstick], path: Path) -> Path:
    """One panel per map: a box (and the seeds as points) per swarm size and configuration.

    A dashed segment over the boxes of one swarm size marks the optimum where a planner proved it.
    """
    maps = list(dict.fromkeys(r.key.map for r in rows))
    colours = _model_colours(rows)
    cols = min(len(maps), 3)
    nrows = (len(maps) + cols - 1) // cols
    fig, axes = plt.subplots(nrows, cols, figsize=(5.2 * cols, 4.2 * nrows), squeeze=False)
    for ax in axes.flat[len(maps) :]:
        ax.axis("off")
    for ax, name in zip(axes.flat, maps):
        group = [r for r in rows if r.key.map == name]
        for x, row in enumerate(group):
            values = row.best_values
            colour = colours[row.key.model]
            if values:
                ax.boxplot(
                    [values],
                    positions=[x],
                    widths=0.6,
                    patch_artist=True,
                    boxprops={"facecolor": colour, "alpha": 0.35},
                    medianprops={"color": "black"},
                    showfliers=False,
                )
                jitter = np.linspace(-0.12, 0.12, len(values)) if len(values) > 1 else [0.0]
                ax.plot(x + np.asarray(jitter), values, "o", color=colour, markersize=3)
            else:
                ax.text(
                    x,
                    0.5,
                    "none\ncovered",
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="red",
                    transform=ax.get_xaxis_transform(),
                )
        for uavs in dict.fromkeys(r.key.uavs for r in group):
            y = yardsticks.get((name, uavs))
            xs = [x for x, r in enumerate(group) if r.key.uavs == uavs]
            if y is not None and y.optimum is not None:
                ax.hlines(y.optimum, xs[0] - 0.4, xs[-1] + 0.4, colors="black", linestyles="dashed", linewidth=1)
        ax.set_xticks(range(len(group)))
        ax.set_xticklabels([f"{r.key.uavs} UAV\n{config_name(r)}" for r in group], rotation=90, fontsize=6)
        ax.set_xlim(-0.6, len(group) - 0.4)
        ax.set_title(f"{name}: best total actions per seed", fontsize=9)
        ax.set_ylabel("total actions", fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        if not any(r.best_values for r in group):
            ax.set_yticks([])  # nothing covered: an axis of 0..1 would read as data
    fig.tight_layout()
    save_figure(fig, path)
    return path


def learning_curves(rows: Sequence[Row], yardsticks: dict[tuple[str, int], Yardstick], path: Path) -> Path:
    """Total actions per episode of one map's rows: a panel per swarm size, a line per configuration.

    The line is the mean over seeds, the band spans the lowest and highest seed. Episodes that did
    not cover the map stop at the flight budget, drawn dotted, so a curve at the budget is censored.
    """
    uav_counts = list(dict.fromkeys(r.key.uavs for r in rows))
    colours = _model_colours(rows)
    fig, axes = plt.subplots(1, len(uav_counts), figsize=(4.6 * len(uav_counts), 3.6), squeeze=False)
    for ax, uavs in zip(axes.flat, uav_counts):
        group = [r for r in rows if r.key.uavs == uavs]
        for row in group:
            length = min(len(s.episodes) for s in row.seeds)
            if length == 0:
                continue
            curves = np.array([[e["total_actions"] for e in s.episodes[:length]] for s in row.seeds], dtype=float)
            x = np.arange(length)
            colour = colours[row.key.model]
            style = MODE_STYLES.get(row.key.mode, ":")
            ax.plot(x, curves.mean(axis=0), style, color=colour, linewidth=1.3, label=config_name(row))
            ax.fill_between(x, curves.min(axis=0), curves.max(axis=0), color=colour, alpha=0.12)
        budgets = sorted({r.max_cycles * uavs for r in group if r.max_cycles})
        for b in budgets:
            ax.axhline(b, color="grey", linestyle=":", linewidth=1)
        y = yardsticks.get((group[0].key.map, uavs))
        if y is not None and y.optimum is not None:
            ax.axhline(y.optimum, color="black", linestyle="--", linewidth=1, label=f"optimum {y.optimum}")
        ax.set_title(
            f"{group[0].key.map}, {uavs} UAV{'s' if uavs > 1 else ''}{' (budget dotted)' if budgets else ''}",
            fontsize=9,
        )
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("episode", fontsize=8)
        ax.set_ylabel("total actions (mean, min-max over seeds)", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    fig.tight_layout()
    save_figure(fig, path)
    return path


def best_paths(rows: Sequence[Row], yardstick: Yardstick | None, path: Path) -> Path:
    """The best episode of each configuration (its best seed) on the map, then the planners' plans."""
    panels = []
    for row in rows:
        seed = row.best_seed
        if seed is None:
            panels.append((f"{config_name(row)}: none covered", None))
        else:
            b = seed.best
            panels.append(
                (f"{config_name(row)}: seed {seed.seed}, ep {b['episode']}, {b['total_actions']}", b.get("actions"))
            )
    if yardstick is not None:
        for label, plan in (("optimum", yardstick.optimum_plan), ("best planner", yardstick.best)):
            if plan is not None and plan.actions:
                panels.append((f"{label} ({plan.planner}): {plan.total_actions}", plan.actions))
    save_figure(paths_figure(rows[0].layout, panels), path)
    return path
