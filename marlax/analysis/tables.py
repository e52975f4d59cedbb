"""Markdown tables of metrics per method and task, the best of each task in bold.

Each row is one method in one group (a task, or the aggregate over tasks); each
metric has two columns, ``mean ± std`` across seeds and the interquartile mean
with its 95% stratified bootstrap interval. Within a group and metric the best
mean (higher is better) is bold, and a method whose mean plus its own std reaches
the best mean is marked with a dagger (within one std of the best).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Collection, Mapping, Sequence

from marlax.analysis.stats import Summary, summarise

DAGGER = "†"
MISSING = "–"


@dataclasses.dataclass(frozen=True)
class Row:
    """One table row: a group (task) title, a method, and per metric the scores of each stratum."""

    group: str
    method: str
    strata: Mapping[str, Sequence[Sequence[float]]]


def number(x: float) -> str:
    """A short, readable number: 4 significant digits, thousands separated."""
    if not math.isfinite(x):
        return MISSING
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    if abs(x) >= 10:
        return f"{x:.2f}"
    return f"{x:.3f}"


def _marks(summaries: Sequence[Summary | None]) -> list[str]:
    """``"best"``, ``"close"`` or ``""`` for each summary of one group and metric."""
    means = [s.mean for s in summaries if s is not None and math.isfinite(s.mean)]
    if not means:
        return [""] * len(summaries)
    best = max(means)
    out = []
    for s in summaries:
        if s is None or not math.isfinite(s.mean):
            out.append("")
        elif s.mean == best:
            out.append("best")
        elif s.mean + s.std >= best:
            out.append("close")
        else:
            out.append("")
    return out


def _cells(summary: Summary | None, mark: str) -> list[str]:
    if summary is None or summary.n == 0:
        return [MISSING, MISSING]
    spread = f"{number(summary.mean)} ± {number(summary.std)}"
    if mark == "best":
        spread = f"**{spread}**"
    elif mark == "close":
        spread = f"{spread} {DAGGER}"
    interval = f"{number(summary.iqm)} [{number(summary.low)}, {number(summary.high)}]"
    return [spread, interval]


def markdown(
    rows: Sequence[Row],
    metrics: Sequence[str],
    titles: Mapping[str, str],
    ranked: Collection[str] | None = None,
) -> str:
    """The table of ``rows`` with two columns per metric (titles: ``{metric: column title}``);
    only ``ranked`` metrics (default: all) mark their best and close values."""
    summaries = {
        (i, m): summarise(row.strata[m]) if m in row.strata else None
        for i, row in enumerate(rows)
        for m in metrics
    }
    marks: dict[tuple[int, str], str] = {}
    groups = list(dict.fromkeys(row.group for row in rows))
    for group in groups:
        members = [i for i, row in enumerate(rows) if row.group == group]
        for m in metrics:
            found = _marks([summaries[i, m] for i in members])
            for i, mark in zip(members, found, strict=True):
                marks[i, m] = mark if ranked is None or m in ranked else ""
    header = ["task", "method", "seeds"]
    for m in metrics:
        header += [f"{titles[m]}: mean ± std", f"{titles[m]}: IQM [95% CI]"]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join(["---"] * 2 + ["---:"] * (len(header) - 2)) + "|",
    ]
    for i, row in enumerate(rows):
        counts = {s.n for m in metrics if (s := summaries[i, m]) is not None and s.n}
        cells = [row.group, row.method, "/".join(str(c) for c in sorted(counts)) or "0"]
        for m in metrics:
            cells += _cells(summaries[i, m], marks[i, m])
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


LEGEND = (
    f"Mean ± std across seeds (population std) and interquartile mean with its 95% stratified bootstrap "
    f"interval. **Bold**: the best mean of the task; {DAGGER}: within one std of it (mean + std reaches "
    f"the best mean); {MISSING}: no data."
)
