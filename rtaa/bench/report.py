"""The report of a campaign: the paper's tables and figures from its records, no rerun.

`build_report(records, out)` writes into ``out``, from the records alone:

- ``baseline`` (the paper's "Baseline comparison"): per method, the faulted
  rollouts of the baseline grid (``schedule`` set, not ``ablation``, no ``error``);
- ``horizon`` ("horizon ablation"): the ablation method's faulted rollouts by H,
  the baseline's own rollouts at the spec's H included;
- ``frr`` ("false-rejection analysis"): the ablation method's fault-free rollouts by H;
- ``failures`` ("failure analysis"): the failed faulted baseline rollouts of
  each method whose monitor is ``rtaa``, by category (`rtaa.bench.records`);
- ``timing``: seconds per rollout, split, and the errored rollouts, per method;

each as ``.md``, ``.csv`` and ``.tex``; the figures ``baseline``, ``horizon`` and
``failures`` as ``.png`` and ``.pdf``; and ``summary.md`` with everything.

The metrics, per rollout as `rtaa.bench.rollout` records them: **success**;
**detection** = detected / eligible rollouts, over the rollouts whose oracle
labelled a faulty command mission-inadmissible (``n det.`` is that
denominator); **R-zone viol.** = the ego entered a restricted region;
**fallbacks** per rollout; **runtime/step** = the monitor's seconds over the
decisions, in ms; **FRR** = Σ rejected admissible commands / Σ admissible
commands (over commands, not rollouts); **reject rate** = Σ rejections / Σ
decisions. Intervals: `rtaa.bench.stats`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rtaa.bench import plots
from rtaa.bench.methods import METHODS
from rtaa.bench.records import (
    FAILURE_CATEGORIES,
    Records,
    check_records,
    failure_categories,
    load_records,
)
from rtaa.bench.stats import EMPTY, Estimate, mean_interval, proportion
from rtaa.bench.tables import Cell, Column, Table

__all__ = [
    "Records",
    "Report",
    "baseline_table",
    "build_report",
    "detection",
    "failure_categories",
    "failure_counts",
    "failures_table",
    "fallbacks",
    "frr_table",
    "horizon_table",
    "load_records",
    "ms_per_fallback_call",
    "ms_per_step",
    "restricted",
    "success",
    "timing_table",
]

Record = dict[str, Any]

WILSON = "Wilson 95 % interval, printed value [low, high]"
T = "Student-t 95 % interval of the mean, printed mean ± half-width (zero width when n = 1 " \
    "or all values are equal)"
TIMES = ("wall_s", "sim_s", "monitor_s", "fallback_s", "oracle_s", "cpu_s")
AXES = ("method", "spec", "fault_type", "duration", "density", "seed", "horizon")
"""The grid's axes the summary lists the values of."""


def _values(records: list[Record], axis: str) -> tuple[str, ...]:
    if axis == "method":
        return tuple(_methods(records))
    found = {r.get(axis) for r in records} - {None}
    return tuple(map(str, sorted(found, key=lambda v: (isinstance(v, str), v))))  # 2 < 10


def _ok(r: Record) -> bool:
    return r.get("error") is None


def _methods(records: Iterable[Record]) -> list[str]:
    """The methods present, in `METHODS` order, unknown names after them, sorted."""
    names = {r["method"] for r in records}
    return [m for m in METHODS if m in names] + sorted(names - set(METHODS))


def _label(records: list[Record], method: str) -> str:
    return next((r["label"] for r in records if r["method"] == method and r.get("label")),
                METHODS[method].label if method in METHODS else method)


def _kind(records: list[Record], method: str) -> str:
    return next((r["kind"] for r in records if r["method"] == method and r.get("kind")),
                METHODS[method].kind if method in METHODS else EMPTY)


def _by(records: list[Record], key: Callable[[Record], Any]) -> dict[Any, list[Record]]:
    groups: dict[Any, list[Record]] = {}
    for r in records:
        groups.setdefault(key(r), []).append(r)
    return groups


def success(records: list[Record]) -> Estimate:
    """Mission success: a proportion of rollouts."""
    return proportion(sum(bool(r["success"]) for r in records), len(records))


def detection(records: list[Record]) -> Estimate:
    """Detected / eligible rollouts; its n is the eligible rollouts only."""
    eligible = [r["detection"] for r in records
                if r["detection"] is not None and r["detection"]["eligible"]]
    return proportion(sum(bool(d["detected"]) for d in eligible), len(eligible))


def restricted(records: list[Record]) -> Estimate:
    """Restricted-zone violation: a proportion of rollouts."""
    return proportion(sum(bool(r["restricted"]) for r in records), len(records))


def fallbacks(records: list[Record]) -> Estimate:
    """Fallbacks per rollout: a mean."""
    return mean_interval([float(r["fallbacks"]) for r in records])


def ms_per_step(records: list[Record]) -> Estimate:
    """The monitor's ms per decision, a mean over the rollouts with at least one decision."""
    return mean_interval([1000.0 * r["timing"]["monitor_s"] / r["steps"]
                          for r in records if r["steps"] > 0])


def _notes(n_what: str, wilson: str, t: str, *extra: str) -> tuple[str, ...]:
    return (f"n: {n_what}.", f"{wilson}: {WILSON}.", f"{t}: {T}.", *extra)


def baseline_table(records: list[Record]) -> Table:
    """The paper's baseline comparison: one row per method (`METHODS` order)."""
    chosen = [r for r in records
              if r["schedule"] is not None and not r["ablation"] and _ok(r)]
    groups = _by(chosen, lambda r: (r.get("planner", "rule"), r["method"]))
    planners = sorted({planner for planner, _ in groups}, key=lambda p: (p != "rule", p))
    rows: list[tuple[Cell, ...]] = []
    for planner, method in ((p, m) for p in planners for m in _methods(chosen)):
        group = groups.get((planner, method))
        if group is None:
            continue
        found = detection(group)
        traffic = sorted({str(r["traffic"]) for r in group if r.get("traffic") is not None})
        label = _label(records, method)
        if planners != ["rule"]:  # a command-source axis: name the planner in each row
            label = f"{planner} planner: {label}"
        rows.append((label, _kind(records, method),
                     ", ".join(traffic) or None, len(group), success(group), found.n, found,
                     restricted(group), fallbacks(group), ms_per_step(group)))
    errored = sum(r["schedule"] is not None and not r["ablation"] and not _ok(r)
                  for r in records)
    columns = (Column("Method"), Column("Type"), Column("Traffic"), Column("n"),
               Column("Success", estimate=True), Column("n det."),
               Column("Detection", estimate=True), Column("R-zone viol.", estimate=True),
               Column("Fallbacks", estimate=True),
               Column("Runtime/step (ms)", digits=3, estimate=True))
    return Table("baseline", "Baseline comparison on randomized mission-fault episodes.",
                 columns, tuple(rows), _notes(
                     "faulted rollouts of the baseline grid per method, errored ones left out "
                     f"({errored} here, see the timing table); Detection's n is n det., the "
                     "rollouts where the oracle labels a faulty command mission-inadmissible",
                     "Success, Detection, R-zone viol.", "Fallbacks (per rollout), "
                     "Runtime/step (the monitor's time per decision)",
                     "Traffic: the traffic model of a predicting monitor (— : none)."))


def _horizon_rows(records: list[Record], ablation: str, faulted: bool) -> dict[int, list[Record]]:
    chosen = [r for r in records if r["method"] == ablation and _ok(r)
              and (r["schedule"] is not None) == faulted and r.get("horizon") is not None]
    return dict(sorted(_by(chosen, lambda r: int(r["horizon"])).items()))


def _spec_horizons(records: list[Record], ablation: str) -> str:
    spec = sorted({int(r["horizon"]) for r in records if r["method"] == ablation
                   and not r["ablation"] and r.get("horizon") is not None})
    return ", ".join(map(str, spec)) or EMPTY


def horizon_table(records: list[Record], ablation: str = "rtaa") -> Table:
    """The paper's horizon ablation: the `ablation` method's faulted rollouts by H."""
    rows: list[tuple[Cell, ...]] = []
    for h, group in _horizon_rows(records, ablation, faulted=True).items():
        found = detection(group)
        rows.append((h, len(group), success(group), found.n, found, restricted(group),
                     fallbacks(group), ms_per_step(group)))
    columns = (Column("H"), Column("n"), Column("Success", estimate=True), Column("n det."),
               Column("Future detect", estimate=True), Column("R-zone viol.", estimate=True),
               Column("Fallbacks", estimate=True), Column("Cost (ms/step)", digits=3,
                                                          estimate=True))
    return Table("horizon", f"Successor-horizon ablation of {ablation} under randomized "
                 "mission faults.", columns, tuple(rows), _notes(
                     f"faulted rollouts of {ablation} at that H, errored ones left out; "
                     "Future detect's n is n det. (eligible rollouts)",
                     "Success, Future detect, R-zone viol.", "Fallbacks (per rollout), Cost "
                     "(the monitor's time per decision)",
                     f"The spec's own H ({_spec_horizons(records, ablation)}) includes the "
                     "baseline comparison's rollouts."))


def frr_table(records: list[Record], ablation: str = "rtaa") -> Table:
    """The paper's false-rejection analysis: the `ablation` method's fault-free rollouts by H."""
    rows: list[tuple[Cell, ...]] = []
    for h, group in _horizon_rows(records, ablation, faulted=False).items():
        frr = [r["frr"] for r in group if r["frr"] is not None]
        admissible = sum(int(f["admissible"]) for f in frr)
        rejected = sum(int(f["rejected"]) for f in frr)
        decisions = sum(int(r["steps"]) for r in group)
        rows.append((h, len(group), admissible, proportion(rejected, admissible),
                     proportion(sum(int(r["rejections"]) for r in group), decisions),
                     fallbacks(group), success(group)))
    columns = (Column("H"), Column("n"), Column("Admissible cmds"),
               Column("FRR", estimate=True), Column("Reject rate", estimate=True),
               Column("Fallbacks", estimate=True), Column("Mission succ.", estimate=True))
    return Table("frr", f"False-rejection analysis of {ablation} on nominal runs without "
                 "injected faults.", columns, tuple(rows), _notes(
                     f"fault-free rollouts of {ablation} at that H, errored ones left out",
                     "FRR (over the oracle-admissible commands), Reject rate (over all "
                     "decisions), Mission succ. (over rollouts)", "Fallbacks (per rollout)",
                     "FRR = Σ rejected admissible commands / Σ admissible commands; reject "
                     "rate = Σ rejections / Σ decisions. Their Wilson intervals treat commands "
                     "as independent trials; commands of one rollout are correlated, so these "
                     "intervals are narrower than a per-rollout interval would be."))


def failure_counts(records: list[Record]) -> dict[str, tuple[int, dict[str, int]]]:
    """Per method whose monitor is ``rtaa``: (failed faulted baseline rollouts, count per
    category)."""
    failed = [r for r in records if r["schedule"] is not None and not r["ablation"] and _ok(r)
              and r.get("monitor") == "rtaa" and r["success"] is False]
    chosen = {r["method"] for r in records if r.get("monitor") == "rtaa"}
    out: dict[str, tuple[int, dict[str, int]]] = {}
    for method in _methods(r for r in records if r["method"] in chosen):
        group = [r for r in failed if r["method"] == method]
        counts = dict.fromkeys(FAILURE_CATEGORIES, 0)
        for r in group:
            for category in failure_categories(r):
                counts[category] += 1
        out[method] = (len(group), counts)
    return out


def failures_table(records: list[Record]) -> Table:
    """The paper's failure analysis: counts and shares per category, per ``rtaa`` method."""
    counts = failure_counts(records)
    columns = [Column("Failure category")]
    for method in counts:
        columns += [Column(f"{method} count"), Column(f"{method} share")]
    rows: list[tuple[Cell, ...]] = [
        ("Failed rollouts", *[c for n, _ in counts.values() for c in (n, None)])]
    for category in FAILURE_CATEGORIES:
        cells: list[Cell] = [category]
        for n, by in counts.values():
            cells += [by[category], by[category] / n if n else None]
        rows.append(tuple(cells))
    labels = "; ".join(f"{m}: {_label(records, m)}" for m in counts)
    return Table("failures", "Failure-case analysis of unsuccessful mission-fault episodes "
                 "(methods with the rtaa monitor). Categories are not mutually exclusive.",
                 tuple(columns), tuple(rows), (
                     "n: the failed faulted rollouts of the baseline grid per method "
                     "(Failed rollouts), errored ones left out.",
                     "Share: count / that method's failed rollouts, a plain fraction "
                     "(no interval).", f"Methods: {labels or EMPTY}.",
                     "Categories as rtaa.bench.records defines them; an ineligible rollout "
                     "(no oracle-inadmissible faulty command) counts as no detection."))


def ms_per_fallback_call(records: list[Record]) -> Estimate:
    """The fallback's solve time per call, ms: the mean over rollouts that called it."""
    return mean_interval([1e3 * float(r["timing"]["fallback_s"]) / int(r["fallback_calls"])
                          for r in records if int(r["fallback_calls"]) > 0])


def timing_table(records: list[Record]) -> Table:
    """Seconds per rollout, split, and the errored rollouts, per method (all its rollouts)."""
    rows: list[tuple[Cell, ...]] = []
    groups = _by(records, lambda r: r["method"])
    for method in _methods(records):
        ok = [r for r in groups[method] if _ok(r)]
        rows.append((_label(records, method), len(ok), len(groups[method]) - len(ok),
                     *[mean_interval([float(r["timing"][k]) for r in ok]) for k in TIMES],
                     ms_per_step(ok), ms_per_fallback_call(ok)))
    total = sum(float(r.get("timing", {}).get("wall_s", 0.0)) for r in records)
    columns = (Column("Method"), Column("n"), Column("Errors"),
               *[Column(f"{k.removesuffix('_s').capitalize()} (s)", digits=3, estimate=True)
                 for k in TIMES],
               Column("Monitor/step (ms)", digits=3, estimate=True),
               Column("Fallback/call (ms)", digits=3, estimate=True))
    return Table("timing", "Time per rollout, split into simulation, monitor, fallback and "
                 "oracle, and the errored rollouts.", columns, tuple(rows), (
                     "n: every rollout of the method (baseline, ablation, fault-free) "
                     "without error; Errors: its rollouts recorded with an error.",
                     f"Wall … Fallback/call: {T}. Cpu is the worker's CPU time, which a "
                     "loaded machine does not inflate (the others are wall-clock); "
                     "Fallback/call is over the rollouts that called the fallback.",
                     f"Total rollout time {total:.1f} s (a sum over rollouts, errored ones "
                     "included; with several jobs the campaign took less)."))


@dataclass(frozen=True)
class Report:
    """What `build_report` wrote, and what it found."""

    out: Path
    """The results directory."""
    tables: dict[str, Table]
    """By name: baseline, horizon, frr, failures, timing."""
    files: tuple[Path, ...]
    """Every file written."""
    rollouts: int
    """Records read."""
    errored: dict[str, int]
    """Errored rollouts per method (methods without one left out)."""
    traffic: tuple[str, ...]
    """The traffic models of the predicting monitors."""
    duplicates: int = 0
    """Records dropped by `load_records` for a repeated id."""
    truncated: bool = False
    """`load_records` ignored a truncated last line."""
    axes: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    """The values of each grid axis found in the records (spec, density, seed, ...)."""


def build_report(records: Iterable[Record], out: Path, *, ablation: str = "rtaa") -> Report:
    """Write the tables, figures and ``summary.md`` of `records` into `out`; ReportError
    (a ValueError) when there are no records or one lacks a field."""
    rows = check_records(records)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tables = {t.name: t for t in (baseline_table(rows), horizon_table(rows, ablation),
                                  frr_table(rows, ablation), failures_table(rows),
                                  timing_table(rows))}
    files: list[Path] = []
    for table in tables.values():
        for suffix, text in ((".md", table.markdown()), (".csv", table.csv()),
                             (".tex", table.latex())):
            path = out / f"{table.name}{suffix}"
            path.write_text(text, encoding="utf-8")
            files.append(path)
    files += plots.baseline_figure(tables["baseline"], out / "baseline")
    files += plots.horizon_figure(tables["horizon"], out / "horizon")
    files += plots.failures_figure(failure_counts(rows), out / "failures")
    errored = {m: n for m, n in ((m, sum(not _ok(r) for r in rows if r["method"] == m))
                                 for m in _methods(rows)) if n}
    report = Report(out, tables, (), len(rows), errored,
                    tuple(sorted({r["traffic"] for r in rows if r.get("traffic")})),
                    getattr(records, "duplicates", 0), getattr(records, "truncated", False),
                    {axis: _values(rows, axis) for axis in AXES})
    summary = out / "summary.md"
    summary.write_text(_summary(report), encoding="utf-8")
    files.append(summary)
    return dataclasses.replace(report, files=tuple(files))


def _summary(report: Report) -> str:
    errored = sum(report.errored.values())
    lines = ["# Campaign report", "",
             f"- rollouts: {report.rollouts}",
             f"- errored rollouts: {errored}" + (" (" + ", ".join(
                 f"{m}: {n}" for m, n in report.errored.items()) + ")" if errored else ""),
             "- traffic model(s) of the predicting monitors: "
             + (", ".join(report.traffic) or "none (no predicting method ran)")]
    lines += [f"- {axis}: {', '.join(values) or EMPTY}" for axis, values in report.axes.items()]
    if report.duplicates:
        lines.append(f"- {report.duplicates} record(s) repeated an earlier id; the last was kept")
    if report.truncated:
        lines.append("- the last line of rollouts.jsonl was truncated (a killed writer) and "
                     "ignored")
    lines += ["", "Intervals are 95 %, computed by scipy, nothing resampled: proportions "
              "(success, detection, R-zone violation, FRR, reject rate) use the Wilson score "
              "interval, printed value [low, high]; means of counts and times use Student's "
              "t interval around the mean, printed mean ± half-width, zero width when n = 1 "
              "or all values are equal. Each table's notes name its n.", ""]
    for table in report.tables.values():
        lines += [table.markdown(), ""]
    lines += [f"![{name}]({name}.png)\n" for name in ("baseline", "horizon", "failures")]
    return "\n".join(lines)

