"""The paper's published Table beside a sweep, and the paper's claims checked one by one.

``docs/paper_table.csv`` holds the Table of Puente-Castro et al. as data (columns
:data:`PAPER_TABLE_COLUMNS`): per map, number of UAVs, mode (``baseline`` for one UAV, which
the report runs and names ``local``) and model, the mean and standard deviation of the best
total actions over :data:`PAPER_N` seeds. Those two numbers are all the paper publishes, so
every test against it works from summary statistics: Welch's t-test from means, sample standard
deviations and sizes, an F-test of two variances, and sign tests over many comparisons.

- :func:`read_paper_table` reads and validates the file (one-line :class:`PaperTableError`);
- :func:`paper_comparison` gives, per cell of the paper's Table, the reproduction's mean ± std
  and n, the ratio reproduction / paper and Welch's test (``paper_comparison.csv``), with
  :func:`agreement` (Spearman's rank correlation over the cells present, the cells within 20%);
- :func:`claims` checks the paper's four claims in the paper's own numbers and in the sweep's
  (``claims.csv``, :func:`claims_summary`);
- :func:`protocol_label` says what the sweep's runs are: the paper's protocol (5 seeds, 30
  episodes, ``max_cycles`` 1000) or not, read from their config records.
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from uavswarm.analysis.stats import ALPHA, TestResult, sign_test, spearman, variance_ratio_from_stats, welch_from_stats
from uavswarm.analysis.sweep import MODES, PAPER_MODELS, JobKey, sort_key
from uavswarm.analysis.table import Row
from uavswarm.analysis.writers import csv_cell, fixed, from_csv_cell, md_table, plus_minus
from uavswarm.errors import UavswarmError
from uavswarm.results import mean_std

PAPER_TABLE = Path(__file__).resolve().parents[2] / "docs" / "paper_table.csv"
PAPER_TABLE_COLUMNS = ["map", "uavs", "mode", "model", "mean", "std"]
PAPER_N = 5  # seeds behind each of the paper's cells
# the paper's protocol as this project runs it (conf/sweep/paper.yaml); the paper itself cut its
# runs by a wall-clock limit, not by max_cycles
PAPER_PROTOCOL = {"seeds": 5, "episodes": 30, "max_cycles": 1000}
AGREE = 0.2  # "agrees": the reproduction's mean within 20% of the paper's
BASELINE = "baseline"  # the paper's name of the one-UAV system; the report runs it as mode=local


class PaperTableError(UavswarmError):
    """``docs/paper_table.csv`` cannot be read or breaks its format; the message is one line."""


@dataclass(frozen=True)
class Summary:
    """Mean, sample standard deviation (None below 2 values) and size of one distribution."""

    mean: float | None
    std: float | None
    n: int

    @classmethod
    def of(cls, values: Sequence[float]) -> Summary:
        s = mean_std(list(values))
        return cls(s["mean"], s["std"], s["n"])


# ---------------------------------------------------------------------------- the paper's Table
def _number(text: str, what: str, low: float) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ValueError(f"{what} {text!r} is not a number") from None
    if not math.isfinite(value) or value < low:
        raise ValueError(f"{what} {text!r} must be a finite number >= {low:g}")
    return value


def _paper_key(record: dict) -> JobKey:
    name, model, mode = (record[k].strip() if isinstance(record[k], str) else "" for k in ("map", "model", "mode"))
    if not name or not model:
        raise ValueError("empty map or model")
    try:
        uavs = int(record["uavs"])
    except (TypeError, ValueError):
        raise ValueError(f"uavs {record['uavs']!r} is not an integer") from None
    if uavs < 1:
        raise ValueError(f"uavs {uavs} must be at least 1")
    if uavs == 1 and mode != BASELINE:
        raise ValueError(f"mode {mode!r} with 1 UAV: the paper's one-UAV rows are {BASELINE!r}")
    if uavs > 1 and mode not in MODES:
        raise ValueError(f"mode {mode!r} with {uavs} UAVs: expected one of {', '.join(MODES)}")
    return JobKey(name, uavs, MODES[0] if uavs == 1 else mode, model)


def read_paper_table(path: str | Path = PAPER_TABLE) -> dict[JobKey, Summary]:
    """The paper's cells by the report's key (one UAV: mode ``local``), in the file's order.

    Raises:
        PaperTableError: the file is missing, unreadable, has other columns, a bad or duplicate
            row, or no row; one line naming the file and the first problem.
    """
    path = Path(path)
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames != PAPER_TABLE_COLUMNS:
                got = ",".join(reader.fieldnames or [])
                raise PaperTableError(f"{path}: expected the columns {','.join(PAPER_TABLE_COLUMNS)}, got {got}")
            cells: dict[JobKey, Summary] = {}
            for line, record in enumerate(reader, start=2):
                try:
                    if None in record or any(v is None for v in record.values()):
                        raise ValueError(f"expected {len(PAPER_TABLE_COLUMNS)} fields")
                    key = _paper_key(record)
                    if key in cells:
                        raise ValueError(f"{key.label} appears twice")
                    cells[key] = Summary(_number(record["mean"], "mean", 0), _number(record["std"], "std", 0), PAPER_N)
                except ValueError as error:
                    raise PaperTableError(f"{path}: line {line}: {error}") from None
    except OSError as error:
        raise PaperTableError(f"cannot read the paper's table {path}: {error.strerror or error}") from None
    except (UnicodeDecodeError, csv.Error) as error:
        raise PaperTableError(f"{path}: not a CSV file ({error})") from None
    if not cells:
        raise PaperTableError(f"{path}: no rows")
    return cells


# ---------------------------------------------------------------------------- the protocol
def _span(values: set[int]) -> str:
    return str(min(values)) if len(values) == 1 else f"{min(values)}-{max(values)}"


def follows_protocol(rows: Sequence[Row]) -> bool:
    """Whether every row ran the paper's protocol: its seeds, episodes and ``max_cycles``."""
    paper = (PAPER_PROTOCOL["seeds"], PAPER_PROTOCOL["episodes"], PAPER_PROTOCOL["max_cycles"])
    return bool(rows) and all((len(r.seeds), r.episodes, r.max_cycles) == paper for r in rows)


def protocol_label(rows: Sequence[Row], name: str) -> str:
    """What the reproduction column holds, e.g. ``reproduction (paper-quick: 3 seeds, 4 episodes,
    200 cycles — a smoke test, not the paper's protocol)``; ``name`` names the sweep."""
    if not rows:
        return f"reproduction ({name}: no runs)"
    seeds = {len(r.seeds) for r in rows}
    episodes = {r.episodes for r in rows}
    cycles = {r.max_cycles for r in rows}
    budget = f"{_span(seeds)} seeds, {_span(episodes)} episodes, {_span(cycles)} cycles"
    if follows_protocol(rows):
        return f"reproduction ({name}: {budget}, the paper's protocol)"
    smaller = (
        min(seeds) < PAPER_PROTOCOL["seeds"]
        or min(episodes) < PAPER_PROTOCOL["episodes"]
        or min(cycles) < PAPER_PROTOCOL["max_cycles"]
    )
    return f"reproduction ({name}: {budget} — {'a smoke test, ' if smaller else ''}not the paper's protocol)"


# ---------------------------------------------------------------------------- cell by cell
COMPARISON_COLUMNS = ["map", "uavs", "mode", "model", "paper_mean", "paper_std", "paper_n", "present", "repro_mean",
                      "repro_std", "repro_n", "n_seeds", "ratio", "within_20", "welch_t", "welch_p", "significant",
                      "note", "protocol"]  # fmt: skip


def paper_comparison(rows: Sequence[Row], paper: Mapping[JobKey, Summary], label: str) -> list[dict]:
    """One record per cell of the paper's Table (columns :data:`COMPARISON_COLUMNS`, "" where unknown).

    ``repro_*`` summarise the best total actions of the sweep's seeds that covered the map;
    ``ratio`` is reproduction / paper; Welch's t is reproduction minus paper, from summary
    statistics with n = :data:`PAPER_N` for the paper; ``present`` is False for a cell the sweep lacks.
    """
    index = {r.key: r for r in rows}
    records = []
    for key in sorted(paper, key=sort_key):
        p, row = paper[key], index.get(key)
        repro = Summary.of(row.best_values) if row else Summary(None, None, 0)
        test = (
            welch_from_stats(repro.mean, repro.std, repro.n, p.mean, p.std, p.n)
            if repro.mean is not None
            else TestResult(None, None, "n/a: no seed covered the map" if row else "n/a: not in the sweep")
        )
        ratio = repro.mean / p.mean if repro.mean is not None and p.mean else None
        significant = test.significant(ALPHA)
        records.append(
            {
                "map": key.map,
                "uavs": key.uavs,
                "mode": key.mode,
                "model": key.model,
                "paper_mean": p.mean,
                "paper_std": p.std,
                "paper_n": p.n,
                "present": row is not None,
                "repro_mean": csv_cell(repro.mean),
                "repro_std": csv_cell(repro.std),
                "repro_n": repro.n,
                "n_seeds": len(row.seeds) if row else 0,
                "ratio": csv_cell(ratio),
                "within_20": "" if ratio is None else abs(ratio - 1) <= AGREE,
                "welch_t": csv_cell(test.statistic),
                "welch_p": csv_cell(test.p_value),
                "significant": csv_cell(significant),
                "note": test.note,
                "protocol": label,
            }
        )
    return records


@dataclass(frozen=True)
class Agreement:
    """How the reproduction's means follow the paper's over the cells where both exist."""

    cells: int  # cells with a mean on both sides
    within: int  # of those, within AGREE of the paper's mean
    rank: TestResult  # Spearman's rho and its p-value


def agreement(records: Sequence[dict]) -> Agreement:
    both = [r for r in records if r["repro_mean"] != ""]
    rank = spearman([r["paper_mean"] for r in both], [r["repro_mean"] for r in both])
    return Agreement(len(both), sum(bool(r["within_20"]) for r in both), rank)


def within_maps(records: Sequence[dict]) -> list[tuple[str, TestResult]]:
    """Per map with cells on both sides, Spearman's rank correlation of the paper's and the
    reproduction's means over that map's configurations."""
    maps = dict.fromkeys(r["map"] for r in records if r["repro_mean"] != "")
    return [(name, agreement([r for r in records if r["map"] == name]).rank) for name in maps]


def _rank_text(rank: TestResult, p_format: str) -> str:
    return rank.note if rank.p_value is None else f"rho = {rank.statistic:.2f} (p = {rank.p_value:{p_format}})"


def _mode_name(key: JobKey) -> str:
    return BASELINE if key.uavs == 1 else key.mode


def comparison_section(records: Sequence[dict], label: str) -> list[str]:
    """The Markdown section "Beside the paper's Table"."""
    out = [
        "",
        "## Beside the paper's Table",
        "",
        f"Paper: the published Table (`docs/paper_table.csv`), mean ± std of the best total actions over "
        f"{PAPER_N} seeds. Its runs were cut by a wall-clock limit rather than a fixed number of cycles, and its "
        "mean and standard deviation are the only data available, so the tests below are computed from summary "
        f"statistics: Welch's t-test (reproduction − paper, n = {PAPER_N} for the paper, alpha {ALPHA}). "
        f"× paper: the reproduction's mean over the paper's. Reproduction: {label}.",
        "",
    ]
    present = [r for r in records if r["present"]]
    header = ["Map", "UAVs", "Mode", "Model", "Paper (published)", label, "n", "× paper", "Welch t", "p", "significant"]
    body = []
    for r in present:
        key = JobKey(r["map"], r["uavs"], r["mode"], r["model"])
        repro = "none covered" if r["repro_mean"] == "" else plus_minus(r["repro_mean"], from_csv_cell(r["repro_std"]))
        body.append(
            [
                r["map"],
                str(r["uavs"]),
                _mode_name(key),
                r["model"],
                plus_minus(r["paper_mean"], r["paper_std"]),
                repro,
                f"{r['repro_n']}/{r['n_seeds']}",
                fixed(from_csv_cell(r["ratio"]), 2),
                fixed(from_csv_cell(r["welch_t"]), 2),
                "–" if r["welch_p"] == "" else f"{r['welch_p']:.3g}",
                {True: "yes", False: "no", "": "n/a"}[r["significant"]],
            ]
        )
    out += md_table(header, body) if body else ["No cell of the paper's Table is in this sweep."]
    a = agreement(records)
    out.append("")
    if a.cells:
        rank = _rank_text(a.rank, ".3g")
        rho = f"Spearman's rank correlation of the means over the {a.cells} cells with both: {rank}."
        out += [rho, f"{a.within} of {a.cells} cells within {AGREE:.0%} of the paper's mean."]
        per_map = [f"{name} {_rank_text(rank, '.2g')}" for name, rank in within_maps(records)]
        if per_map:
            # over many maps both sides grow with the map: the ranking within a map is the finer test
            lead = "Spearman's rank correlation within each map (its configurations with both): "
            out.append(lead + "; ".join(per_map) + ".")
    missing = [r for r in records if not r["present"]]
    if missing:
        names = ", ".join(JobKey(r["map"], r["uavs"], r["mode"], r["model"]).label for r in missing)
        out += ["", f"Missing from the sweep ({len(missing)} of {len(records)} cells): {names}."]
    return out


# ---------------------------------------------------------------------------- the claims
CLAIMS = {
    "a": "More UAVs need fewer total actions",
    "b": "The proposed system needs fewer total actions than puente2022",
    "c": "Local and global networks do not differ significantly",
    "d": "Local networks give lower standard deviations than global ones",
}
# what each claim compares: the claim holds when side ``a`` of a comparison is the larger
# (means for a and b, standard deviations for d) or, for c, when Welch's test is not significant
PROPOSED, CONTRAST = PAPER_MODELS


@dataclass(frozen=True)
class Pair:
    """One comparison of a claim: the claim expects ``a`` to be the worse (larger) side."""

    claim: str
    a: JobKey
    b: JobKey

    @property
    def where(self) -> str:
        return f"{self.a.label} vs {self.b.label}"


def claim_pairs(keys: Sequence[JobKey]) -> list[Pair]:
    """Every comparison of the four claims among ``keys`` (the paper's cells, in table order)."""
    have = set(keys)
    pairs = []
    maps = list(dict.fromkeys(k.map for k in keys))
    models = list(dict.fromkeys(k.model for k in keys))
    for m in maps:  # (a) per map, model and mode: 1 vs 2, 2 vs 3 UAVs ... (1 UAV: the baseline)
        for model in models:
            for mode in MODES:
                chain = sorted(
                    (k for k in have if (k.map, k.model) == (m, model) and (k.mode == mode or k.uavs == 1)),
                    key=lambda k: k.uavs,
                )
                pairs += [Pair("a", x, y) for x, y in itertools.pairwise(chain)]
    for k in keys:  # (b) puente2022 vs proposed per map, UAVs and mode
        other = k._replace(model=PROPOSED)
        if k.model == CONTRAST and other in have:
            pairs.append(Pair("b", k, other))
    for k in keys:  # (c), (d) global vs local per map, UAVs (> 1) and model
        local = k._replace(mode=MODES[0])
        if k.uavs > 1 and k.mode == MODES[1] and local in have:
            pairs += [Pair("c", k, local), Pair("d", k, local)]
    order = {c: i for i, c in enumerate(CLAIMS)}
    return sorted(pairs, key=lambda p: order[p.claim])


CLAIM_COLUMNS = ["claim", "side", "a", "b", "mean_a", "mean_b", "std_a", "std_b", "n_a", "n_b", "holds", "test",
                 "statistic", "p_value", "significant", "note"]  # fmt: skip


def judge(pair: Pair, a: Summary | None, b: Summary | None) -> dict:
    """One comparison on one side: whether the claim holds in it ("" when the data are missing)
    and the test behind it (Welch's t for a, b, c; the F-test of the variances for d).

    ``significant`` is True only when the test is significant at :data:`ALPHA` in the claimed
    direction (for c: significant either way, which contradicts the claim)."""
    a = a or Summary(None, None, 0)
    b = b or Summary(None, None, 0)
    record = {"claim": pair.claim, "a": pair.a.label, "b": pair.b.label, "mean_a": csv_cell(a.mean),
              "mean_b": csv_cell(b.mean), "std_a": csv_cell(a.std), "std_b": csv_cell(b.std),
              "n_a": a.n, "n_b": b.n}  # fmt: skip
    if pair.claim == "d":
        test = variance_ratio_from_stats(a.std, a.n, b.std, b.n)
        holds = "" if a.std is None or b.std is None else a.std > b.std
        name = "F"
    else:
        both = a.mean is not None and b.mean is not None
        test = TestResult(None, None, "n/a: no data")
        if both:
            test = welch_from_stats(a.mean, a.std, a.n, b.mean, b.std, b.n)
        name = "Welch"
        if pair.claim == "c":
            holds = "" if test.p_value is None else not test.significant(ALPHA)
        else:
            holds = a.mean > b.mean if both else ""
    sig = test.significant(ALPHA)
    if sig is not None and pair.claim != "c":
        sig = sig and holds is True
    record.update(holds=holds, test=name, statistic=csv_cell(test.statistic), p_value=csv_cell(test.p_value),
                  significant=csv_cell(sig), note=test.note)  # fmt: skip
    return record


def claims(paper: Mapping[JobKey, Summary], rows: Sequence[Row]) -> list[dict]:
    """Every comparison of every claim, once on the paper's numbers and once on the sweep's
    (columns :data:`CLAIM_COLUMNS`)."""
    repro = {r.key: Summary.of(r.best_values) for r in rows}
    records = []
    for pair in claim_pairs(list(paper)):
        records.append({"side": "paper", **judge(pair, paper.get(pair.a), paper.get(pair.b))})
        records.append({"side": "reproduction", **judge(pair, repro.get(pair.a), repro.get(pair.b))})
    return [{c: r[c] for c in CLAIM_COLUMNS} for r in records]


@dataclass(frozen=True)
class Verdict:
    """One claim on one side: how many comparisons had data, in how many it holds, how many are
    significant in the claimed direction, and the sign test of the count."""

    claim: str
    side: str
    compared: int
    holds: int
    significant: int
    without_data: int
    sign: TestResult | None  # None for claim c (it claims no difference)

    @property
    def verdict(self) -> str:
        if not self.compared:
            return "no data"
        if self.holds == self.compared:
            return "holds"
        if not self.holds:
            return "does not hold"
        return f"partly: {self.holds} of {self.compared}"

    @property
    def evidence(self) -> str:
        if not self.compared:
            return f"no comparison has data ({self.without_data} without)"
        if self.claim == "c":
            text = f"no significant difference (Welch) in {self.holds} of {self.compared}"
        else:
            what = "standard deviation" if self.claim == "d" else "mean"
            test = "F-test" if self.claim == "d" else "Welch"
            text = f"lower {what} on the claimed side in {self.holds} of {self.compared}"
            text += f"; significant ({test}) in {self.significant}"
            if self.sign is not None and self.sign.p_value is not None:
                text += f"; sign test p = {self.sign.p_value:.3g}"
        if self.without_data:
            text += f"; {self.without_data} without data"
        return text


def claims_summary(records: Sequence[dict]) -> list[Verdict]:
    """Per claim and side (paper first) the counts behind its verdict."""
    out = []
    for claim in CLAIMS:
        for side in ("paper", "reproduction"):
            group = [r for r in records if (r["claim"], r["side"]) == (claim, side)]
            judged = [r for r in group if r["holds"] != ""]
            k = sum(r["holds"] is True for r in judged)
            out.append(
                Verdict(
                    claim,
                    side,
                    len(judged),
                    k,
                    sum(r["significant"] is True for r in judged),
                    len(group) - len(judged),
                    None if claim == "c" else sign_test(k, len(judged)),
                )
            )
    return out


def claims_section(records: Sequence[dict], label: str) -> list[str]:
    """The Markdown section "The paper's claims"."""
    verdicts = {(v.claim, v.side): v for v in claims_summary(records)}
    out = [
        "",
        "## The paper's claims",
        "",
        "Each claim is checked comparison by comparison, in the paper's own numbers (Table, mean ± std, "
        f"n = {PAPER_N}) and in this sweep's best total actions. (a) per map, model and mode: "
        "1 vs 2 and 2 vs 3 UAVs; (b) puente2022 vs proposed per map, UAVs and mode; (c) and (d) global vs local "
        "per map, UAVs (2, 3) and model. The verdict counts the comparisons in which the claim holds: a lower "
        "mean (a, b), a lower standard deviation (d), no significant Welch test (c). Significant: Welch's t-test "
        f"(F-test of the variances for d) at alpha {ALPHA} in the claimed direction, from summary statistics on "
        "both sides; sign test: one-sided binomial test of the count against 1/2. Every comparison is in "
        "`claims.csv`.",
        "",
    ]
    body = []
    for claim, text in CLAIMS.items():
        p, r = verdicts[(claim, "paper")], verdicts[(claim, "reproduction")]
        body.append([f"({claim}) {text}", p.evidence, p.verdict, r.evidence, r.verdict])
    return out + md_table(["Claim", "Paper's Table (published)", "Verdict", label, "Verdict"], body)
