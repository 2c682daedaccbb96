"""Figures: flight paths drawn on their map (``paths.png``)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from uavswarm.task.maps import MOVES, Map

UAV_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:cyan")


def path_cells(layout: Map, start: tuple[int, int], actions: Sequence[int]) -> list[tuple[int, int]]:
    """Cells a UAV occupies after each action (an invalid action leaves it in place)."""
    cells = [tuple(start)]
    for a in actions:
        r, c = cells[-1]
        dr, dc = MOVES[a]
        cells.append((r + dr, c + dc) if layout.is_free(r + dr, c + dc) else (r, c))
    return cells


def draw_paths(ax, layout: Map, actions: Sequence[Sequence[int]] | None, title: str) -> None:
    """Draw the map (obstacles dark) and each UAV's path in its own colour on ``ax``."""
    grid = [[0.0 if ch == "." else 1.0 for ch in row] for row in layout.grid]
    ax.imshow(grid, cmap="Greys", vmin=0, vmax=1.6)
    ax.set_xticks(range(layout.width))
    ax.set_yticks(range(layout.height))
    ax.set_xticks([x - 0.5 for x in range(layout.width + 1)], minor=True)
    ax.set_yticks([y - 0.5 for y in range(layout.height + 1)], minor=True)
    ax.grid(which="minor", color="lightgray", linewidth=0.5)
    ax.tick_params(which="both", length=0, labelsize=6)
    ax.set_title(title, fontsize=8)
    if not actions:
        ax.text(layout.width / 2 - 0.5, layout.height / 2 - 0.5, "no plan", ha="center", va="center", color="red")
        return
    n = len(actions)
    for i, (start, moves) in enumerate(zip(layout.starts, actions)):
        cells = path_cells(layout, start, moves)
        # offset each UAV a little so that shared segments stay visible
        off = (i - (n - 1) / 2) * 0.12
        xs = [c + off for _, c in cells]
        ys = [r + off for r, _ in cells]
        colour = UAV_COLOURS[i % len(UAV_COLOURS)]
        ax.plot(xs, ys, "-", color=colour, linewidth=1.2, alpha=0.8, label=f"UAV {i} ({len(moves)})")
        ax.plot(xs[0], ys[0], "o", color=colour, markersize=5)
        ax.plot(xs[-1], ys[-1], "s", color=colour, markersize=5)
    ax.legend(fontsize=6, loc="upper right", framealpha=0.6)


def paths_figure(layout: Map, panels: Sequence[tuple[str, Sequence[Sequence[int]] | None]]) -> Figure:
    """One panel per ``(title, actions)``, side by side."""
    count = max(len(panels), 1)
    cols = min(count, 5)
    rows = (count + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows), squeeze=False)
    for ax in axes.flat[len(panels) :]:
        ax.axis("off")
    for ax, (title, actions) in zip(axes.flat, panels):
        draw_paths(ax, layout, actions, title)
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path) -> None:
    fig.savefig(path, dpi=120)
    plt.close(fig)
