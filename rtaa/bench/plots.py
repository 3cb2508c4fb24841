"""The paper's figures, drawn from the report's tables: PNG and PDF, byte-reproducible.

- ``baseline``: per method, success, detection and restricted-zone violation
  as points with their Wilson interval bars (the paper's point-range figure);
- ``horizon``: success (Wilson bars) and fallbacks per rollout (t bars) against H;
- ``failures``: failure-category counts, one bar per method with the rtaa monitor.

Figures are `matplotlib.figure.Figure` objects saved through their own canvas,
never through `pyplot`: no GUI backend is ever selected and matplotlib's
global state (the backend of a user's notebook) is left alone, which is what
``matplotlib.use("Agg")`` would otherwise be for. The files carry no date and
no software version (``metadata``), so the same records give the same bytes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure

from rtaa.bench.records import FAILURE_CATEGORIES
from rtaa.bench.stats import Estimate
from rtaa.bench.tables import Cell, Table

__all__ = ["baseline_figure", "failures_figure", "horizon_figure"]

# Dates and versions left out so a figure depends on its data alone.
_METADATA: dict[str, dict[str, Any]] = {
    "png": {"Software": None},
    "pdf": {"CreationDate": None, "Producer": None, "Creator": None},
}


def _save(figure: Figure, stem: Path) -> list[Path]:
    paths = []
    for fmt, metadata in _METADATA.items():
        path = stem.with_suffix(f".{fmt}")
        figure.savefig(path, format=fmt, dpi=150, metadata=metadata, bbox_inches="tight")
        paths.append(path)
    return paths


def _points(cells: list[Cell]) -> tuple[list[int], list[float], list[list[float]]]:
    """The positions, values and (below, above) error lengths of the cells with an estimate."""
    where, values, below, above = [], [], [], []
    for i, cell in enumerate(cells):
        if isinstance(cell, Estimate) and cell.value is not None:
            assert cell.low is not None and cell.high is not None  # set with value
            where.append(i)
            values.append(cell.value)
            below.append(cell.value - cell.low)
            above.append(cell.high - cell.value)
    return where, values, [below, above]


def _empty(axes: Axes) -> None:
    axes.text(0.5, 0.5, "no rollouts", ha="center", va="center", transform=axes.transAxes)


def baseline_figure(table: Table, stem: Path) -> list[Path]:
    """Success, detection and R-zone violation per method with interval bars, from the
    baseline table; writes `stem`.png and .pdf and returns their paths."""
    labels = [str(c) for c in table.column("Method")]
    metrics = ("Success", "Detection", "R-zone viol.")
    figure = Figure(figsize=(11, 1.2 + 0.45 * max(len(labels), 1)), layout="constrained")
    axes = figure.subplots(1, len(metrics), sharey=True)
    for ax, name in zip(axes, metrics, strict=True):
        where, values, err = _points(table.column(name))
        ax.errorbar(values, where, xerr=err, fmt="o", capsize=3)
        ax.set_xlim(-0.02, 1.02)
        ax.set_title(name)
        ax.grid(axis="x", alpha=0.3)
        if not labels:
            _empty(ax)
    axes[0].set_yticks(range(len(labels)), labels)
    axes[0].set_ylim(len(labels) - 0.5, -0.5)  # the table's order, top to bottom
    figure.suptitle("Baseline comparison (95 % Wilson intervals)")
    return _save(figure, stem)


def horizon_figure(table: Table, stem: Path) -> list[Path]:
    """Success (Wilson bars) and fallbacks per rollout (t bars) against H, from the
    horizon table; writes `stem`.png and .pdf and returns their paths."""
    horizons = [int(h) for h in table.column("H") if isinstance(h, int)]
    figure = Figure(figsize=(9, 3.4), layout="constrained")
    axes = figure.subplots(1, 2)
    for ax, name, ylabel in ((axes[0], "Success", "mission success"),
                             (axes[1], "Fallbacks", "fallbacks per rollout")):
        where, values, err = _points(table.column(name))
        ax.errorbar([horizons[i] for i in where], values, yerr=err, fmt="o-", capsize=3)
        ax.set_xlabel("successor horizon H")
        ax.set_ylabel(ylabel)
        ax.set_xticks(horizons)
        ax.grid(alpha=0.3)
        if not horizons:
            _empty(ax)
    axes[0].set_ylim(-0.02, 1.02)
    figure.suptitle("Horizon ablation (95 % intervals: Wilson, t)")
    return _save(figure, stem)


def failures_figure(counts: dict[str, tuple[int, dict[str, int]]], stem: Path) -> list[Path]:
    """Failure-category counts per method, from `rtaa.bench.report.failure_counts`;
    writes `stem`.png and .pdf and returns their paths."""
    figure = Figure(figsize=(9, 4.2), layout="constrained")
    ax = figure.subplots()
    width = 0.8 / max(len(counts), 1)
    for j, (method, (failed, by)) in enumerate(counts.items()):
        ax.barh([i + j * width for i in range(len(FAILURE_CATEGORIES))],
                [by[c] for c in FAILURE_CATEGORIES], height=width,
                label=f"{method} ({failed} failed)")
    ax.set_yticks([i + 0.4 - width / 2 for i in range(len(FAILURE_CATEGORIES))],
                  FAILURE_CATEGORIES)
    ax.invert_yaxis()
    ax.set_xlabel("failed rollouts in the category (categories overlap)")
    ax.grid(axis="x", alpha=0.3)
    if counts:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        _empty(ax)
    ax.set_title("Failure analysis")
    return _save(figure, stem)
