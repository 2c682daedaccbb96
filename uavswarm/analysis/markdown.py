"""``report.md``: the paper's tables, the planners, the statistics and the figures as Markdown."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from uavswarm.analysis.stats import ALPHA
from uavswarm.analysis.sweep import JobKey, Scan, paper_grid
from uavswarm.analysis.table import Row, Yardstick, config_label, metric_values
from uavswarm.analysis.writers import fixed, md_table, plus_minus
from uavswarm.results import mean_std


def _val(value: float | str) -> float | None:
    return None if value == "" else value


def _p(value: float | str) -> str:
    return "" if value == "" else f"{value:.3g}"


def _cell(values: list[int], n_seeds: int, ratio: float | None = None) -> str:
    s = mean_std(values)
    if not s["n"]:
        return f"none (0/{n_seeds})"
    text = plus_minus(s["mean"], s["std"])
    if s["n"] < n_seeds:
        text += f" ({s['n']}/{n_seeds})"  # seeds that count, when some did not cover the map
    if ratio is not None:
        text += f" [×{ratio:.2f}]"
    return text


def paper_layout(rows: Sequence[Row], metric: str, yardsticks: dict[tuple[str, int], Yardstick]) -> list[str]:
    """The paper's table: rows map x UAVs (1 = "Baseline"), columns Local and Global per model."""
    models = list(dict.fromkeys(r.key.model for r in rows))
    modes = [m for m in ("local", "global") if any(r.key.mode == m for r in rows)]
    modes += sorted({r.key.mode for r in rows} - set(modes))
    index = {r.key: r for r in rows}
    header = ["Map", "UAVs"] + [f"{model} {mode.capitalize()}" for model in models for mode in modes]
    body = []
    for m, uavs in dict.fromkeys((r.key.map, r.key.uavs) for r in rows):
        cells = [m, "Baseline" if uavs == 1 else str(uavs)]
        y = yardsticks.get((m, uavs), Yardstick())
        for model in models:
            for mode in modes:
                row = index.get(JobKey(m, uavs, mode, model))
                if row is None:
                    # one UAV: local and global are the same system, run once as local
                    same = uavs == 1 and JobKey(m, uavs, "local", model) in index and mode != "local"
                    cells.append("= Local" if same else "")
                    continue
                values = metric_values(row, metric)
                cells.append(_cell(values, len(row.seeds), y.ratio(mean_std(values)["mean"])))
        body.append(cells)
    return md_table(header, body)


def planners_section(rows: Sequence[Row], yardsticks: dict[tuple[str, int], Yardstick]) -> list[str]:
    """One line per learned configuration with a planner yardstick: optimum, best planner, ratios."""
    header = [
        "Map",
        "UAVs",
        "Optimum",
        "Best planner",
        "Configuration",
        "Best (mean ± std)",
        "× optimum",
        "Greedy (mean ± std)",
        "× optimum",
    ]
    body = []
    for row in rows:
        y = yardsticks.get((row.key.map, row.key.uavs))
        if y is None:
            continue
        if y.optimum is not None:
            optimum = f"{y.optimum} ({y.optimum_plan.planner})"
        else:
            optimum = f"≥ {fixed(y.lower_bound)}" if y.lower_bound is not None else "unknown"
        planner = "–"
        if y.best is not None:
            ratio = y.ratio(y.best.total_actions)
            planner = f"{y.best.total_actions} ({y.best.planner}{f', ×{ratio:.2f}' if ratio else ''})"
        cells = [row.key.map, str(row.key.uavs), optimum, planner, config_label(row.key)]
        for values in (row.best_values, row.eval_values):
            mean = mean_std(values)["mean"]
            cells.append(_cell(values, len(row.seeds)))
            if mean is not None and y.optimum:
                cells.append(f"{y.ratio(mean):.2f}")
            elif mean is not None and y.lower_bound:
                cells.append(f"≤ {mean / y.lower_bound:.2f}")  # the bound caps the ratio from above
            else:
                cells.append("–")
        body.append(cells)
    return md_table(header, body)


SIGNIFICANT = {True: "yes", False: "no", "": "n/a"}


def _stat_row(r: dict, group: str, n: str, digits: int) -> list[str]:
    """One test's table row: map, UAVs, what was tested, sizes, statistic, p, verdict, note."""
    return [
        r["map"],
        str(r["uavs"]),
        group,
        n,
        fixed(_val(r["statistic"]), digits),
        _p(r["p_value"]),
        SIGNIFICANT[r["significant"]],
        r["note"].removeprefix("n/a: "),
    ]


def statistics_section(records: list[dict], metric: str) -> list[str]:
    """Shapiro-Wilk, Kruskal-Wallis and Tukey tables of one metric from the ``stats.csv`` records."""
    lines = []

    def of(test: str) -> list[dict]:
        return [r for r in records if r["metric"] == metric and r["test"] == test]

    lines += ["", f"**Shapiro-Wilk** (normality of each distribution; significant = not normal at alpha {ALPHA})", ""]
    lines += md_table(
        ["Map", "UAVs", "Configuration", "n", "W", "p", "significant", "note"],
        [_stat_row(r, r["group"], str(r["n"]), 3) for r in of("shapiro")],
    )
    if of("kruskal"):
        lines += ["", "**Kruskal-Wallis** (configurations of one map and swarm size)", ""]
        lines += md_table(
            ["Map", "UAVs", "Configurations", "n", "H", "p", "significant", "note"],
            [_stat_row(r, r["group"], str(r["n"]), 3) for r in of("kruskal")],
        )
    if of("tukey"):
        lines += ["", "**Tukey HSD** (pairs; difference = mean of the first − mean of the second)", ""]
        lines += md_table(
            ["Map", "UAVs", "Pair", "n", "difference", "p", "significant", "note"],
            [_stat_row(r, f"{r['group']} vs {r['other']}", f"{r['n']}+{r['n_other']}", 1) for r in of("tukey")],
        )
    return lines


def settings_lines(rows: Sequence[Row]) -> list[str]:
    """The budget and fidelity of the runs, once when shared, per configuration otherwise."""
    lines = []
    for name in ("episodes", "max_cycles", "fidelity"):
        values = {repr(r.settings.get(name)): r.settings.get(name) for r in rows}
        if len(values) == 1:
            value = next(iter(values.values()))
            if name == "fidelity" and isinstance(value, dict):
                value = ", ".join(f"{k}={v}" for k, v in value.items())
            lines.append(f"- {name}: {value}")
        else:
            lines.append(f"- {name}: differs between configurations (see table.csv)")
    seeds = sorted({len(r.seeds) for r in rows})
    lines.append(f"- seeds per configuration: {', '.join(map(str, seeds))}")
    return lines


# the animations a training run writes beside its results.json (uavswarm.train)
ANIMATIONS = (("best.gif", "best training episode"), ("greedy.gif", "greedy policy"))


def animation_lines(directory: Path, found: Scan) -> list[str]:
    """One line per run with animations: links to its ``best.gif`` and ``greedy.gif``."""
    lines = []
    for run in sorted(found.runs, key=lambda r: r.path):
        links = [
            f"[{label}]({(run.path / name).relative_to(directory).as_posix()})"
            for name, label in ANIMATIONS
            if (run.path / name).is_file()
        ]
        if links:
            lines.append(f"- {run.key.label}: " + ", ".join(links))
    return lines


def markdown(
    directory: Path,
    rows: Sequence[Row],
    found: Scan,
    yardsticks: dict[tuple[str, int], Yardstick],
    stats: list[dict],
    figures: dict[str, Path],
    missing: Sequence[JobKey],
    notes: Sequence[str],
    protocol: str = "",
    paper: Sequence[str] = (),
) -> str:
    """The whole ``report.md`` of a sweep directory; ``figures`` maps captions to PNG paths;
    ``protocol`` says what the runs are (:func:`uavswarm.analysis.paper.protocol_label`) and
    ``paper`` holds the sections on the paper's Table and claims."""
    out = [f"# Results: {directory}", ""]
    out += [f"{len(rows)} configuration(s) from {len(found.runs)} run(s)."]
    if protocol:
        out.append(f"- what this is: {protocol}")
    out += settings_lines(rows)
    out += [
        "",
        "Each seed's figure is its best episode: the lowest total actions (all UAVs' actions until the map is "
        "covered) among its training episodes that covered the map, as in the paper. Cells: mean ± sample "
        "standard deviation over seeds; (k/n) when only k of n seeds covered the map; "
        "[×r] the ratio to the optimum where a planner proved it; an empty cell was not run.",
        "",
        "## Best total actions (the paper's table)",
        "",
    ]
    out += paper_layout(rows, "best", yardsticks)
    out += [
        "",
        "## Greedy policies",
        "",
        "Total actions of the trained networks run greedily (epsilon 0) "
        "under the training flight budget; (k/n): k of n seeds covered the map.",
        "",
    ]
    out += paper_layout(rows, "eval", yardsticks)
    if yardsticks:
        out += [
            "",
            "## Against classical planners",
            "",
            "Optimum: the fewest total actions a planner proved (≥ b: only a lower bound is known). "
            "Best planner: the best covering plan of a heuristic (every planner but the exact `optimal`).",
            "",
        ]
        out += planners_section(rows, yardsticks)
    out += list(paper)
    out += [
        "",
        f"## Statistics (alpha = {ALPHA})",
        "",
        "Best total actions per seed. Distributions with fewer than 3 values, or constant ones, "
        "cannot be tested and say n/a; `stats.csv` has every number, for the greedy totals too.",
    ]
    out += statistics_section(stats, "best")
    out += ["", "## Figures", ""]
    for caption, path in figures.items():
        out += [f"![{caption}]({path.relative_to(directory).as_posix()})", ""]
    animations = animation_lines(directory, found)
    if animations:
        out += ["## Animations", "", "Each run's first covering flights, one frame per cycle.", ""]
        out += [*animations, ""]
    out += ["## Coverage of the paper's grid", ""]
    present = {r.key for r in rows}
    grid = paper_grid()
    out.append(f"{sum(k in present for k in grid)} of {len(grid)} jobs of the paper's grid are present.")
    if missing:
        out += ["", "Missing: " + ", ".join(k.label for k in missing) + "."]
    if found.incomplete:
        out += ["", "Job directories without results.json (running, failed or interrupted):", ""]
        out += [f"- {p}" + (f" ({k.label})" if k else "") for p, k in found.incomplete]
    if notes:
        out += ["", "Notes:", ""] + [f"- {n}" for n in notes]
    out += skipped_section(found.skipped)
    return "\n".join(out) + "\n"


def skipped_section(skipped: Sequence[tuple[Path, str]]) -> list[str]:
    """The files read but not trusted, each with the first problem found (none: no section)."""
    if not skipped:
        return []
    lines = ["", "## Skipped files", ""]
    lines.append(
        "Neither counted nor used as a yardstick: each file below failed its check "
        "(unreadable or truncated, outside its schema, or a plan whose actions do not replay to its figures)."
    )
    return lines + [""] + [f"- {path}: {why}" for path, why in skipped]
