"""AST → `Mission`: semantic checks, conversion to SI, static analysis.

`check_text` runs the whole front end on a file's text and never raises: it
returns every diagnostic (syntax, semantic, infeasibility, warnings) and the
compiled `Mission` when there were no errors. `load_mission` is the strict
form for programs: it returns a `Mission` or raises `SpecError`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path

from rtaa.errors import SpecError, did_you_mean
from rtaa.spec import ast
from rtaa.spec import mission as m
from rtaa.spec.diagnostics import Diagnostic
from rtaa.spec.feasibility import analyse
from rtaa.spec.formula_compiler import FormulaCompiler
from rtaa.spec.frames import schedules_on_frames
from rtaa.spec.limits import count_findings
from rtaa.spec.parser import MAX_FILE_BYTES, parse_text, read_source
from rtaa.spec.runnable import fault_spans
from rtaa.spec.schedules import ScheduleCompiler
from rtaa.spec.schema import CHECKPOINT, FALLBACK, FALLBACK_KINDS, RESTRICTED, SECTIONS
from rtaa.spec.semantics import STRETCH, Checker, define_once, read_block

__all__ = ["CheckResult", "check_file", "check_text", "compile_ast", "load_mission"]


@dataclass(frozen=True)
class CheckResult:
    """Everything `rtaa check` learns about one file."""

    file: str
    source: str | None
    diagnostics: tuple[Diagnostic, ...]
    mission: m.Mission | None = None
    spans: dict[str, ast.Span] = field(default_factory=dict)
    """Where each mission element was written, by subject ("checkpoint A", "goal", ...)."""

    @property
    def ok(self) -> bool:
        """No errors (warnings allowed)."""
        return not any(d.code.startswith("E-") for d in self.diagnostics)


def check_text(
    text: str,
    file: str = "<string>",
    fallback_kinds: Collection[str] | None = FALLBACK_KINDS,
) -> CheckResult:
    """Parse, check, compile and analyse `text`; never raises for bad input.

    `fallback_kinds` are the fallbacks the ``fallback`` block may name (another is
    an ``E-UNKNOWN``); the default is the shipped ones, a caller that sees the
    registry passes its names, and None accepts any name (a caller that chooses
    the fallback itself, as ``rtaa run --fallback`` does).
    """
    if len(text) * 4 > MAX_FILE_BYTES and len(text.encode("utf-8", "replace")) > MAX_FILE_BYTES:
        too_big = Diagnostic("E-IO", ast.Span(file, 1, 1, 1, 1),
                             f"text is larger than the limit of {MAX_FILE_BYTES} bytes")
        return CheckResult(file, text, (too_big,))
    try:
        tree = parse_text(text, file)
    except SpecError as err:
        return CheckResult(file, text, err.diagnostics)
    if too_many := count_findings(tree):  # before any analysis: bounded work
        return CheckResult(file, text, tuple(too_many))
    mission, diagnostics, spans = compile_ast(tree, file, fallback_kinds)
    return CheckResult(file, text, tuple(diagnostics), mission, spans)


def check_file(
    path: str | Path, fallback_kinds: Collection[str] | None = FALLBACK_KINDS
) -> CheckResult:
    """`check_text` on a file; unreadable files give an ``E-IO`` diagnostic."""
    try:
        text = read_source(path)
    except SpecError as err:
        return CheckResult(str(path), None, err.diagnostics)
    return check_text(text, str(path), fallback_kinds)


def load_mission(path: str | Path) -> m.Mission:
    """The compiled `Mission` of a file; raises `SpecError` if it has errors."""
    result = check_file(path)
    if not result.ok or result.mission is None:
        errors = [d for d in result.diagnostics if d.code.startswith("E-")]
        raise SpecError(errors, result.source)
    return result.mission


def compile_ast(
    tree: ast.SpecFile, file: str, fallback_kinds: Collection[str] | None = FALLBACK_KINDS
) -> tuple[m.Mission | None, list[Diagnostic], dict[str, ast.Span]]:
    """Check and compile a parsed file: (mission or None, diagnostics, spans);
    `fallback_kinds` as in `check_text`."""
    compiler = _MissionCompiler(Checker(file), fallback_kinds)
    mission = compiler.compile(tree)
    diagnostics = list(compiler.checker.diagnostics)
    if mission is not None:
        diagnostics.extend(compiler.static_findings(mission))
    diagnostics.sort(key=lambda d: (d.span.line, d.span.column, d.code))
    return mission, diagnostics, compiler.spans


class _MissionCompiler:
    """One file's elaboration: collects diagnostics, builds the `Mission`."""

    def __init__(
        self, checker: Checker, fallback_kinds: Collection[str] | None = FALLBACK_KINDS
    ) -> None:
        self.checker = checker
        self.fallback_kinds = None if fallback_kinds is None else sorted(fallback_kinds)
        self.spans: dict[str, ast.Span] = {}
        self._fallback_step_written = False

    def compile(self, tree: ast.SpecFile) -> m.Mission | None:
        missions = [d for d in tree.declarations if isinstance(d, ast.MissionDecl)]
        if not missions:
            self.checker.error(
                "E-MISSING", tree, "the file has no 'mission' block", "add 'mission NAME { ... }'"
            )
            return None
        for extra in missions[1:]:
            self.checker.error(
                "E-DUPLICATE",
                extra.name,
                "a file holds one mission",
                f"'{missions[0].name.name}' is already defined at line {missions[0].span.line}",
            )
        decl = missions[0]
        self.spans.update(fault_spans(tree))
        mission = self._mission(decl)
        schedules = ScheduleCompiler(self.checker, self.formulas, self.declared).schedules(
            tree, decl
        )
        if self.checker.failed or mission is None:
            return None
        frequency = mission["simulation"].frequency  # type: ignore[attr-defined]
        schedules = schedules_on_frames(schedules, frequency)  # faults fire on frames too
        fallback = mission["fallback"]
        if not self._fallback_step_written:  # the default step, in whole frames here
            frames = max(1, round(m.FallbackSettings.step * frequency))
            fallback = dataclasses.replace(fallback, step=frames / frequency)  # type: ignore[type-var]
        return m.Mission(**{**mission, "schedules": schedules, "fallback": fallback})  # type: ignore[arg-type]

    # --- mission ------------------------------------------------------------------

    def _mission(self, decl: ast.MissionDecl) -> dict[str, object] | None:
        sections: dict[str, ast.Section] = {}
        regions: dict[str, ast.Region] = {}
        description, order, fallback, rules = "", None, None, []
        for item in decl.items:
            if isinstance(item, ast.Section):
                define_once(self.checker, sections, item.kind, item, f"a '{item.kind}' block")
            elif isinstance(item, ast.Region):
                define_once(
                    self.checker,
                    regions,
                    item.name.name,
                    item,
                    f"region '{item.name.name}'",
                    item.name,
                )
            elif isinstance(item, ast.Description):
                description = item.text.value
            elif isinstance(item, ast.Order):
                order = self._first(order, item, "'order'")
            elif isinstance(item, ast.Fallback):
                fallback = self._first(fallback, item, "a 'fallback' block")
            else:
                rules.append(item)
        if "goal" in regions:
            self.checker.error("E-DUPLICATE", regions["goal"].name, "'goal' names the goal region")

        values = {k: self._section(sections, k, decl) for k in SECTIONS}
        road = self._road(values["road"])
        start = self._start(values["start"], sections.get("start"), road)
        checkpoints = self._checkpoints(regions, road)
        restricted = self._restricted(regions, road)
        goal = self._goal(values["goal"], sections.get("goal"), road)
        self._conflicts(checkpoints, restricted, regions)
        self.declared = {name: region.kind for name, region in regions.items()}
        order_names = self._order(order)
        self.formulas = FormulaCompiler(
            self.checker, road, checkpoints, restricted, goal, declared=set(regions)
        )
        parts = {
            "name": decl.name.name,
            "description": description,
            "road": road,
            "traffic": self._build(m.Traffic, values["traffic"]),
            "start": start,
            "checkpoints": tuple(checkpoints),
            "restricted": tuple(restricted),
            "goal": goal,
            "order": order_names,
            "budget": self._build(m.Budget, values["budget"]),
            "platform": self._build(m.PlatformLimits, values["platform"]),
            "monitor": self._build(m.MonitorSettings, values["monitor"]),
            "fallback": self._fallback(fallback),
            "simulation": self._build(m.SimulationSettings, values["simulation"]),
            "rules": self._rules(rules),
        }
        return None if road is None or start is None or goal is None else parts

    def _first(self, current, item, what: str):
        if current is not None:
            self.checker.error(
                "E-DUPLICATE", item, f"{what} is given twice", f"first at line {current.span.line}"
            )
            return current
        return item

    def _section(
        self, sections, kind: str, decl: ast.MissionDecl
    ) -> dict[str, tuple[object, ast.Node]]:
        section = sections.get(kind)
        if section is None:
            if kind in ("road", "start", "goal"):
                self.checker.error(
                    "E-MISSING",
                    decl.name,
                    f"mission needs a '{kind}' block",
                    f"add '{kind} {{ ... }}'",
                )
            return {}
        self.spans.setdefault(kind, section.span)
        values = read_block(self.checker, section.body, f"'{kind}'", SECTIONS[kind], section)
        for key, (_, node) in values.items():
            self.spans[f"{kind}.{key}"] = node.span
        return values

    @staticmethod
    def _build(cls, values):
        """`cls` from a block's checked values (invalid ones were reported and dropped)."""
        kwargs = {}
        for key, (value, _) in values.items():
            if value is not None:
                kwargs[key] = int(value) if key in ("vehicles", "horizon") else value
        return cls(**kwargs)

    def _road(self, values) -> m.Road | None:
        required = ("lanes", "length", "speed_limit")
        if not values or any(values.get(k, (None,))[0] is None for k in required):
            return None
        kwargs = {k: v for k, (v, _) in values.items() if v is not None}
        kwargs["lanes"] = int(kwargs["lanes"])
        return m.Road(**kwargs)

    def _lane(self, lane: float | None, node: ast.Node, road: m.Road | None) -> bool:
        if lane is None:
            return False
        if road is not None and not 0 <= lane < road.lanes:
            self.checker.error(
                "E-RANGE",
                node,
                f"lane {lane:g} is outside the road",
                f"the road has lanes 0 .. {road.lanes - 1}",
            )
            return False
        return True

    def _lanes(self, lanes, node: ast.Node, road: m.Road | None) -> bool:
        return lanes is not None and all(self._lane(x, node, road) for x in lanes)

    def _stretch(self, stretch, node: ast.Node, road: m.Road | None) -> bool:
        if stretch is None:
            return False
        if road is None:
            return True
        for x in stretch:
            if x is not None and not 0 <= x <= road.length:
                self.checker.error(
                    "E-RANGE",
                    node,
                    f"{x:g} m lies beyond the road",
                    f"the road spans 0 .. {road.length:g} m",
                )
                return False
        return True

    def _start(self, values, section, road: m.Road | None) -> m.StartState | None:
        if section is None or not values:
            return None
        lane, lane_node = values.get("lane", (None, section))
        position, pos_node = values.get("position", (0.0, section))
        speed, speed_node = values.get("speed", (None, section))
        ok = self._lane(lane, lane_node, road)
        if position is not None and road is not None and not 0 <= position <= road.length:
            self.checker.error(
                "E-RANGE", pos_node, f"start position {position:g} m lies beyond the road"
            )
            ok = False
        if speed is not None and speed < 0:
            self.checker.error("E-RANGE", speed_node, "start speed must be ≥ 0")
            ok = False
        if not ok or position is None or speed is None:
            return None
        return m.StartState(int(lane), position, speed)

    def _checkpoints(self, regions, road: m.Road | None) -> list[m.Checkpoint]:
        out = []
        for name, region in regions.items():
            if region.kind != "checkpoint":
                continue
            self.spans[f"checkpoint {name}"] = region.name.span
            v = read_block(
                self.checker, region.body, f"checkpoint '{name}'", CHECKPOINT, region.name
            )
            if "by" in v:
                self.spans[f"checkpoint {name}.by"] = v["by"][1].span
            lane, lane_node = v.get("lane", (None, region))
            stretch, s_node = v.get(STRETCH, (None, region))
            by, by_node = v.get("by", (None, region))
            ok = self._lane(lane, lane_node, road) & self._stretch(stretch, s_node, road)
            if stretch is not None and stretch[1] is None:
                self.checker.error(
                    "E-MISSING", s_node, "a checkpoint needs 'to'", "write 'from a to b'"
                )
                ok = False
            if by is not None and by <= 0:
                self.checker.error("E-RANGE", by_node, "a deadline must be positive")
                ok = False
            if ok:
                out.append(m.Checkpoint(name, int(lane), stretch[0], stretch[1], by))
        return out

    def _restricted(self, regions, road: m.Road | None) -> list[m.RestrictedRegion]:
        out = []
        for name, region in regions.items():
            if region.kind != "restricted":
                continue
            self.spans[f"restricted {name}"] = region.name.span
            v = read_block(
                self.checker, region.body, f"restricted '{name}'", RESTRICTED, region.name
            )
            lanes, lanes_node = self._one_of(v, region.name, "a restricted region")
            stretch, s_node = v.get(STRETCH, (None, region))
            ok = self._lanes(lanes, lanes_node, road) & self._stretch(stretch, s_node, road)
            if stretch is not None and stretch[1] is None:
                self.checker.error("E-MISSING", s_node, "a restricted region needs 'to'")
                ok = False
            if ok:
                out.append(m.RestrictedRegion(name, lanes, stretch[0], stretch[1]))
        return out

    def _one_of(self, v, owner: ast.Node, what: str, required: bool = True):
        if "lane" in v and "lanes" in v:
            self.checker.error(
                "E-DUPLICATE", v["lanes"][1], f"{what} takes 'lane' or 'lanes', not both"
            )
            return None, owner
        got = v.get("lanes") or v.get("lane")
        if got is None:
            if required:
                self.checker.error(
                    "E-MISSING", owner, f"{what} needs 'lanes'", "add 'lanes 2 .. 3'"
                )
            return None, owner
        return got

    def _goal(self, values, section, road: m.Road | None) -> m.Goal | None:
        if section is None or STRETCH not in values:
            return None
        stretch, node = values[STRETCH]
        lanes, lanes_node = self._one_of(values, section, "the goal", required=False)
        ok = self._stretch(stretch, node, road)
        if lanes is not None:
            ok &= self._lanes(lanes, lanes_node, road)
        if not ok:
            return None
        end = math.inf if stretch[1] is None else stretch[1]
        return m.Goal(stretch[0], end, lanes)

    def _conflicts(self, checkpoints, restricted, regions) -> None:
        for c in checkpoints:
            for r in restricted:
                if r.lanes[0] <= c.lane <= r.lanes[1] and r.start <= c.start and c.end <= r.end:
                    self.checker.error(
                        "E-CONFLICT",
                        regions[c.name].name,
                        f"checkpoint {c.name} lies inside restricted region {r.name} "
                        f"on lane {c.lane}",
                        f"{c.name} cannot be visited without entering {r.name}",
                    )

    def _order(self, order: ast.Order | None) -> tuple[str, ...]:
        if order is None:
            return ()
        self.spans["order"] = order.span
        names = self.declared
        seen: list[str] = []
        for ident in order.names:
            kind = names.get(ident.name)
            if kind is None:
                hint = did_you_mean(ident.name, [n for n, k in names.items() if k == "checkpoint"])
                self.checker.error(
                    "E-UNDEFINED", ident, f"no checkpoint named '{ident.name}'", hint
                )
            elif kind != "checkpoint":
                self.checker.error(
                    "E-KIND", ident, f"'{ident.name}' is a {kind} region, not a checkpoint"
                )
            elif ident.name in seen:
                self.checker.error(
                    "E-DUPLICATE", ident, f"'{ident.name}' appears twice in the order"
                )
            else:
                seen.append(ident.name)
        return tuple(seen)

    def _fallback(self, node: ast.Fallback | None) -> m.FallbackSettings:
        self._fallback_step_written = False
        if node is None:
            return m.FallbackSettings()
        self.spans["fallback"] = node.kind.span
        known = self.fallback_kinds
        if known is not None and node.kind.name not in known:
            hint = did_you_mean(node.kind.name, known) or "registered: " + (
                ", ".join(known) or "none"
            )
            self.checker.error("E-UNKNOWN", node.kind, f"unknown fallback '{node.kind.name}'", hint)
        values = read_block(self.checker, node.body, "'fallback'", FALLBACK, node)
        self._fallback_step_written = "step" in values
        deadline, where = values.get("deadline", (None, None))
        if deadline is not None and where is not None and deadline > m.MAX_FALLBACK_DEADLINE:
            self.checker.error(
                "E-RANGE", where, f"fallback deadline {deadline:g} s is too long",
                f"a runtime fallback must answer within {m.MAX_FALLBACK_DEADLINE:g} s",
            )  # fmt: skip
            values["deadline"] = (None, where)
        settings = self._build(m.FallbackSettings, values)
        return m.FallbackSettings(
            node.kind.name, settings.horizon, settings.step, settings.deadline
        )

    def _rules(self, rules: list[ast.Rule]) -> tuple[m.RuleSpec, ...]:
        out: list[m.RuleSpec] = []
        seen: dict[str, ast.Node] = {}
        for rule in rules:
            define_once(
                self.checker, seen, rule.name.name, rule, f"rule '{rule.name.name}'", rule.name
            )
            self.spans.setdefault(f"rule {rule.name.name}", rule.name.span)
            pattern = self.formulas.pattern(rule.pattern)
            if pattern is not None:
                out.append(m.RuleSpec(rule.name.name, pattern))
        return tuple(out)

    # --- static analysis ----------------------------------------------------------------

    def static_findings(self, mission: m.Mission) -> list[Diagnostic]:
        """Infeasibility and warnings of `rtaa.spec.feasibility`, placed at their source."""
        out = []
        for finding in analyse(mission):
            deadline = "deadline" in finding.message
            span = (
                (self.spans.get(finding.subject + ".by") if deadline else None)
                or self.spans.get(finding.subject)
                or self.spans.get(finding.subject.split(".")[0])
                or next(iter(self.spans.values()), ast.NO_SPAN)
            )
            out.append(Diagnostic(finding.code, span, finding.message, finding.hint))
        return out
