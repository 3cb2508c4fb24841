"""`rtaa.bench.report`: the paper's tables, intervals and figures from hand-built records."""

from __future__ import annotations

import json
import math
import random
from pathlib import Path
from typing import Any

import pytest
from scipy import stats

from rtaa.bench.records import FAILURE_CATEGORIES, load_records
from rtaa.bench.report import (
    Report,
    baseline_table,
    build_report,
    failure_categories,
    failures_table,
    frr_table,
    horizon_table,
    timing_table,
)
from rtaa.bench.stats import Estimate, mean_interval, proportion
from rtaa.errors import ReportError

_ids = iter(range(10**6))


def record(**fields: Any) -> dict[str, Any]:
    """A rollout record as `rtaa.bench.rollout` writes it: by default a successful,
    faulted, baseline rollout of ``rtaa``, detected; `fields` override any field."""
    method = fields.get("method", "rtaa")
    out: dict[str, Any] = {
        "id": f"{method}/{next(_ids)}", "method": method, "label": method.upper(),
        "kind": "Proposed", "monitor": method, "traffic": None, "horizon": None,
        "ablation": False, "spec": "specs/adjacent_early.mission", "schedule": "checkpoint_1",
        "fault_type": "checkpoint", "duration": "persistent", "density": "nominal", "seed": 0,
        "success": True, "cause": "success", "steps": 100, "collision": False,
        "restricted": False, "platform_violation": False, "rejections": 0, "fallbacks": 0,
        "fallback_calls": 0, "emergencies": 0, "fault_steps": 10, "labels": 3,
        "detection": {"eligible": True, "detected": True, "first_inadmissible": 5,
                      "first_detection": 5, "late": False},
        "frr": None, "error": None,
        "timing": {"wall_s": 2.0, "sim_s": 1.5, "monitor_s": 0.1, "fallback_s": 0.3,
                   "oracle_s": 0.1, "cpu_s": 0.9},
    }
    if fields.get("schedule", "x") is None:  # fault-free: FRR instead of detection
        out.update(detection=None, frr={"admissible": 100, "rejected": 0}, fault_type=None,
                   duration=None)
    out.update(fields)
    return out


def errored(**fields: Any) -> dict[str, Any]:
    """A record of a rollout that raised: its key fields, an error, only wall time."""
    keep = ("id", "method", "label", "kind", "monitor", "traffic", "horizon", "ablation",
            "spec", "schedule", "fault_type", "duration", "density", "seed")
    out = {k: v for k, v in record(**fields).items() if k in keep}
    return {**out, "error": "RuntimeError: boom (at x.py:1)", "timing": {"wall_s": 0.5}}


def row_of(table, label: str) -> dict[str, Any]:
    names = [c.name for c in table.columns]
    for row in table.rows:
        if row[0] == label:
            return dict(zip(names, row, strict=True))
    raise AssertionError(f"no row {label!r} in {table.name}")


def _wilson_closed_form(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    p = k / n
    centre = p + z * z / (2 * n)
    spread = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (centre - spread) / (1 + z * z / n), (centre + spread) / (1 + z * z / n)


def test_proportion_is_k_over_n_with_scipys_wilson_interval():
    estimate = proportion(44, 108)
    ci = stats.binomtest(44, 108).proportion_ci(0.95, method="wilson")
    assert estimate.value == 44 / 108
    assert (estimate.low, estimate.high) == (ci.low, ci.high)
    low, high = _wilson_closed_form(44, 108)
    assert estimate.low == pytest.approx(low, abs=1e-12)
    assert estimate.high == pytest.approx(high, abs=1e-12)
    assert estimate.text() == "0.41 [0.32, 0.50]"


def test_proportion_of_nothing_prints_a_dash_and_bad_counts_raise():
    assert proportion(0, 0).text() == "—"
    with pytest.raises(ValueError, match="k=5, n=3"):
        proportion(5, 3)


def test_mean_interval_is_students_t_on_the_standard_error():
    values = [1.0, 2.0, 3.0, 7.0]
    estimate = mean_interval(values)
    low, high = stats.t.interval(0.95, 3, loc=3.25, scale=stats.sem(values))
    assert estimate.value == 3.25
    assert estimate.low == pytest.approx(low) and estimate.high == pytest.approx(high)
    assert estimate.text() == f"3.25 ± {high - 3.25:.2f}"


@pytest.mark.parametrize("values", [[4.0], [2.0, 2.0, 2.0]])
def test_mean_interval_without_spread_has_zero_width_not_nan(values):
    estimate = mean_interval(values)
    assert (estimate.low, estimate.value, estimate.high) == (values[0],) * 3
    assert estimate.text() == f"{values[0]:.2f} ± 0.00"


def test_baseline_success_is_wilson_over_its_rollouts():
    records = [record(success=i < 44, cause="success" if i < 44 else "deadline")
               for i in range(108)]
    row = row_of(baseline_table(records), "RTAA")
    ci = stats.binomtest(44, 108).proportion_ci(0.95, method="wilson")
    assert row["n"] == 108
    assert (row["Success"].value, row["Success"].low, row["Success"].high) == (
        44 / 108, ci.low, ci.high)


def test_baseline_detection_denominator_is_eligible_rollouts_only():
    ineligible = {"eligible": False, "detected": False, "first_inadmissible": None,
                  "first_detection": None, "late": False}
    missed = {**ineligible, "eligible": True, "first_inadmissible": 3}
    records = ([record() for _ in range(3)] + [record(detection=missed)]
               + [record(detection=ineligible) for _ in range(6)])
    row = row_of(baseline_table(records), "RTAA")
    assert row["n"] == 10
    assert row["n det."] == 4
    assert (row["Detection"].k, row["Detection"].n) == (3, 4)
    assert row["Detection"].value == 0.75


def test_method_without_eligible_rollout_shows_a_dash():
    ineligible = {"eligible": False, "detected": False, "first_inadmissible": None,
                  "first_detection": None, "late": False}
    records = [record(method="simplex", detection=ineligible) for _ in range(4)]
    table = baseline_table(records)
    detection_column = [c.name for c in table.columns].index("Detection")
    assert table.cell_text(0, detection_column) == "—"
    assert "| 0 | — |" in table.markdown()
    header, line = table.csv().splitlines()
    cells = dict(zip(header.split(","), line.split(","), strict=True))
    assert cells["n det."] == "0" and cells["Detection"] == cells["Detection lo"] == ""


def test_baseline_keeps_only_faulted_baseline_records_without_error_in_methods_order():
    records = [record(method="rtaa"), record(method="none"), record(method="simplex"),
               record(method="rtaa", ablation=True, horizon=2),
               record(method="rtaa", schedule=None), errored(method="none")]
    table = baseline_table(records)
    assert [r[0] for r in table.rows] == ["NONE", "SIMPLEX", "RTAA"]
    assert [row_of(table, m)["n"] for m in ("NONE", "SIMPLEX", "RTAA")] == [1, 1, 1]
    assert any("(1 here" in note for note in table.notes)


def test_runtime_per_step_is_the_monitor_time_over_decisions_in_ms():
    records = [record(steps=50, timing={**record()["timing"], "monitor_s": 0.1}),
               record(steps=200, timing={**record()["timing"], "monitor_s": 0.1})]
    cost = row_of(baseline_table(records), "RTAA")["Runtime/step (ms)"]
    assert cost.value == pytest.approx((2.0 + 0.5) / 2)


def test_horizon_table_includes_the_baseline_rollouts_at_the_specs_h():
    records = ([record(horizon=4, traffic="rss") for _ in range(3)]
               + [record(horizon=2, ablation=True, success=False, cause="deadline")
                  for _ in range(2)]
               + [record(method="platform-only", horizon=4)]
               + [record(horizon=2, ablation=True, schedule=None)])
    table = horizon_table(records)
    assert [(r[0], r[1]) for r in table.rows] == [(2, 2), (4, 3)]
    assert row_of(table, 2)["Success"].value == 0.0
    assert any("spec's own H (4)" in note for note in table.notes)


def test_frr_sums_commands_not_rollouts():
    records = [record(schedule=None, horizon=4, frr={"admissible": 100, "rejected": 10},
                      rejections=12, steps=110),
               record(schedule=None, horizon=4, frr={"admissible": 10, "rejected": 10},
                      rejections=10, steps=10),
               record(horizon=4)]  # faulted: not in the FRR table
    row = row_of(frr_table(records), 4)
    assert row["n"] == 2 and row["Admissible cmds"] == 110
    assert (row["FRR"].k, row["FRR"].n) == (20, 110)  # not the mean of 0.1 and 1.0
    assert (row["Reject rate"].k, row["Reject rate"].n) == (22, 120)


def test_failure_categories_overlap_as_defined():
    late = {"eligible": True, "detected": True, "first_inadmissible": 2,
            "first_detection": 6, "late": True}
    everything_but_partial = record(
        success=False, cause="deadline", platform_violation=True, restricted=True,
        fallbacks=3, density="dense", duration="persistent", detection=late)
    assert failure_categories(everything_but_partial) == [
        c for c in FAILURE_CATEGORIES if c != "Partial-recovery failure"]
    crash = record(success=False, cause="collision", platform_violation=True,
                   duration="partial")
    assert failure_categories(crash) == ["Platform safety failure", "Partial-recovery failure"]
    undetected = record(success=False, cause="order", duration="partial", detection=None)
    assert failure_categories(undetected) == [
        "Hard checkpoint layout", "Partial-recovery failure", "No/late mission detection"]
    with pytest.raises(ValueError, match="not a failed rollout"):
        failure_categories(record())


def test_failures_table_counts_failed_faulted_baseline_records_of_rtaa_monitors():
    fail = {"success": False, "cause": "deadline", "fallbacks": 2}
    records = ([record(**fail) for _ in range(3)] + [record(**fail, density="dense")]
               + [record()] + [record(**fail, ablation=True, horizon=1)]
               + [record(**fail, schedule=None)] + [errored()]
               + [record(**fail, method="simplex")]
               + [record(**fail, method="rtaa-mpc", monitor="rtaa")])
    table = failures_table(records)
    assert [c.name for c in table.columns] == [
        "Failure category", "rtaa count", "rtaa share", "rtaa-mpc count", "rtaa-mpc share"]
    assert row_of(table, "Failed rollouts")["rtaa count"] == 4
    dense = row_of(table, "Dense traffic")
    assert (dense["rtaa count"], dense["rtaa share"]) == (1, 0.25)
    assert row_of(table, "Fallback activated but insufficient")["rtaa-mpc count"] == 1


def test_errored_rollouts_are_counted_per_method_in_timing_and_summary(built):
    records = [record(), record(method="none"), errored(method="none"),
               errored(method="none", schedule=None)]
    table = timing_table(records)
    assert (row_of(table, "NONE")["n"], row_of(table, "NONE")["Errors"]) == (1, 2)
    assert row_of(table, "RTAA")["Errors"] == 0
    report, out = built
    assert report.errored == {"simplex": 1}
    assert "errored rollouts: 1 (simplex: 1)" in (out / "summary.md").read_text()


def test_empty_input_is_a_clear_value_error(tmp_path):
    with pytest.raises(ValueError, match="no rollout records"):
        build_report([], tmp_path)
    incomplete = record()
    del incomplete["fallbacks"]
    with pytest.raises(ReportError, match=f"{incomplete['id']}.*fallbacks"):
        build_report([incomplete], tmp_path)
    untimed = record()
    del untimed["timing"]["oracle_s"]
    with pytest.raises(ReportError, match=r"timing\.oracle_s"):
        build_report([untimed], tmp_path)


TABLES = ("baseline", "horizon", "frr", "failures", "timing")
FIGURES = ("baseline", "horizon", "failures")


def _campaign() -> list[dict[str, Any]]:
    rng = random.Random(7)
    records = []
    for method in ("none", "simplex", "rtaa"):
        for _ in range(6):
            ok = rng.random() < 0.5
            records.append(record(method=method, success=ok, cause="success" if ok else "order",
                                  fallbacks=rng.randint(0, 4), horizon=4 if method == "rtaa"
                                  else None, traffic="rss" if method == "rtaa" else None))
    records += [record(horizon=2, ablation=True) for _ in range(3)]
    records += [record(horizon=h, ablation=h != 4, schedule=None) for h in (2, 4)]
    records.append(errored(method="simplex"))
    for i, r in enumerate(records):  # the same ids on every call
        r["id"] = f"{r['method']}/campaign/{i}"
    return records


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Report, Path]:
    """The report of `_campaign()`, built once for the tests that read its files."""
    out = tmp_path_factory.mktemp("results")
    return build_report(_campaign(), out), out


def test_build_report_writes_every_table_figure_and_the_summary(built):
    report, out = built
    expected = ({out / f"{t}{s}" for t in TABLES for s in (".md", ".csv", ".tex")}
                | {out / f"{f}{s}" for f in FIGURES for s in (".png", ".pdf")}
                | {out / "summary.md"})
    assert set(report.files) == expected
    assert all(path.stat().st_size > 0 for path in expected)
    assert (out / "baseline.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "horizon.pdf").read_bytes()[:5] == b"%PDF-"
    assert b"CreationDate" not in (out / "horizon.pdf").read_bytes()
    summary = (out / "summary.md").read_text()
    assert "rollouts: 24" in summary and "predicting monitors: rss" in summary
    assert "- method: none, simplex, rtaa\n" in summary and "- horizon: 2, 4\n" in summary
    assert all(f"**{t.title}**" in summary for t in report.tables.values())


def test_latex_tables_use_booktabs_and_escape_text(built):
    _, tmp_path = built
    for name in TABLES:
        tex = (tmp_path / f"{name}.tex").read_text()
        assert tex.index(r"\toprule") < tex.index(r"\midrule") < tex.index(r"\bottomrule")
        assert "±" not in tex and "—" not in tex and " % " not in tex
    assert r"$\pm$" in (tmp_path / "baseline.tex").read_text()
    assert r"95 \% interval" in (tmp_path / "baseline.tex").read_text()


def test_report_depends_on_the_records_not_their_order(built, tmp_path):
    _, first = built
    records = _campaign()
    build_report(random.Random(1).sample(records, len(records)), tmp_path)
    for path in sorted(first.iterdir()):
        assert path.read_bytes() == (tmp_path / path.name).read_bytes(), path.name


def _write_lines(path: Path, records: list[dict[str, Any]], tail: str = "") -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in records) + tail, encoding="utf-8")


def test_load_records_ignores_a_truncated_last_line(tmp_path):
    path = tmp_path / "rollouts.jsonl"
    first, second = record(), record()
    _write_lines(path, [first, second], tail=json.dumps(record())[:40])
    loaded = load_records(path)
    assert [r["id"] for r in loaded] == [first["id"], second["id"]]
    assert loaded.truncated
    assert loaded.complete_bytes == len(path.read_bytes()) - 40
    _write_lines(path, [first], tail=json.dumps(second))  # parses, but its newline is missing
    assert [r["id"] for r in load_records(path)] == [first["id"]]


def test_load_records_keeps_the_last_of_a_repeated_id_and_counts_it(tmp_path):
    path = tmp_path / "rollouts.jsonl"
    first = record()
    _write_lines(path, [first, record(), {**first, "success": False, "cause": "order"}])
    loaded = load_records(path)
    assert len(loaded) == 2 and loaded.duplicates == 1 and not loaded.truncated
    assert next(r for r in loaded if r["id"] == first["id"])["success"] is False
    report = build_report(loaded, tmp_path)
    assert report.duplicates == 1
    assert "1 record(s) repeated an earlier id" in (tmp_path / "summary.md").read_text()


def test_load_records_names_a_corrupt_complete_line(tmp_path):
    path = tmp_path / "rollouts.jsonl"
    path.write_text(json.dumps(record()) + "\n{not json\n" + json.dumps(record()) + "\n")
    with pytest.raises(ReportError, match=r"rollouts\.jsonl:2: not a JSON record"):
        load_records(path)
    with pytest.raises(ReportError, match="cannot read"):
        load_records(tmp_path / "missing.jsonl")


def test_estimate_column_cells_must_be_estimates():
    from rtaa.bench.tables import Column, Table

    with pytest.raises(ValueError, match="not an estimate column"):
        Table("t", "T", (Column("x"),), ((Estimate(1.0, 1.0, 1.0, 1, "t"),),))


def test_baseline_rows_name_the_planner_when_a_campaign_has_several():
    rows = [record(method="none", planner="rule", success=False),
            record(method="none", planner="dqn", success=True),
            record(method="rtaa", planner="dqn", success=True)]
    table = baseline_table(rows)
    assert table.column("Method") == ["rule planner: NONE", "dqn planner: NONE",
                                      "dqn planner: RTAA"]
    assert [e.value for e in table.column("Success")] == [0.0, 1.0, 1.0]
    assert baseline_table(rows[:1]).column("Method") == ["NONE"]  # one planner: no prefix


def test_fallback_time_per_call_divides_by_the_solves_of_rollouts_that_called_it():
    rows = [record(fallback_calls=4, timing={**record()["timing"], "fallback_s": 0.008}),
            record(fallback_calls=0, timing={**record()["timing"], "fallback_s": 0.0}),
            record(fallback_calls=2, timing={**record()["timing"], "fallback_s": 0.008})]
    found = timing_table(rows).column("Fallback/call (ms)")[0]
    assert found.n == 2 and found.value == pytest.approx(3.0)  # (2 ms + 4 ms) / 2
