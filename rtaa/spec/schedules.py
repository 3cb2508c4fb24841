"""Fault schedules: `faults NAME for MISSION { fault ... }` → `FaultSchedule`s.

Each fault is F = (τ, a, d, s, h); its target must be a region of the kind its
type names, its activation a state formula (compiled like a rule's), its
duration `persistent` or a positive time.
"""

from __future__ import annotations

import math

from rtaa.errors import did_you_mean
from rtaa.spec import ast
from rtaa.spec import mission as m
from rtaa.spec.formula_compiler import FormulaCompiler
from rtaa.spec.schema import FAULT
from rtaa.spec.semantics import ACTIVE, Checker, define_once, read_block

__all__ = ["ScheduleCompiler"]


class ScheduleCompiler:
    """Compiles the fault schedules of one file, reporting errors to `checker`."""

    def __init__(
        self, checker: Checker, formulas: FormulaCompiler, declared: dict[str, str]
    ) -> None:
        self.checker = checker
        self.formulas = formulas
        self.declared = declared
        """Region names written in the file, with their kind."""

    def schedules(self, tree: ast.SpecFile, decl: ast.MissionDecl) -> tuple[m.FaultSchedule, ...]:
        """Every schedule of `tree`, which must name the mission `decl`."""
        out: list[m.FaultSchedule] = []
        seen: dict[str, ast.Node] = {}
        for sched in tree.declarations:
            if not isinstance(sched, ast.FaultSchedule):
                continue
            define_once(
                self.checker,
                seen,
                sched.name.name,
                sched,
                f"fault schedule '{sched.name.name}'",
                sched.name,
            )
            if sched.mission.name != decl.name.name:
                self.checker.error(
                    "E-UNDEFINED",
                    sched.mission,
                    f"no mission named '{sched.mission.name}' in this file",
                    f"did you mean '{decl.name.name}'?",
                )
            if not sched.faults:
                self.checker.error(
                    "W-UNUSED", sched.name, f"fault schedule '{sched.name.name}' has no fault"
                )
            faults: list[m.FaultSpec] = []
            names: dict[str, ast.Node] = {}
            for fault in sched.faults:
                define_once(
                    self.checker,
                    names,
                    fault.name.name,
                    fault,
                    f"fault '{fault.name.name}'",
                    fault.name,
                )
                spec = self._fault(fault)
                if spec is not None:
                    faults.append(spec)
            out.append(m.FaultSchedule(sched.name.name, tuple(faults)))
        return tuple(out)

    def _fault(self, fault: ast.Fault) -> m.FaultSpec | None:
        what = f"fault '{fault.name.name}'"
        try:
            kind = m.FaultKind(fault.kind.name)
        except ValueError:
            kinds = [k.value for k in m.FaultKind]
            hint = did_you_mean(fault.kind.name, kinds) or "types: " + ", ".join(kinds)
            self.checker.error(
                "E-UNKNOWN", fault.kind, f"unknown fault type '{fault.kind.name}'", hint
            )
            return None
        v = read_block(self.checker, fault.body, what, FAULT, fault.name)
        target, target_node = v.get("target", (None, fault.name))
        if kind is m.FaultKind.INFEASIBILITY:
            if "target" in v:
                self.checker.error(
                    "E-KIND",
                    target_node,
                    "an infeasibility fault targets the budget and takes no target",
                )
        elif "target" not in v:
            self.checker.error("E-MISSING", fault.name, f"a {kind.value} fault needs a 'target'")
        elif target is not None:
            self._fault_target(kind, target, target_node)
        severity, sev_node = v.get("severity", (None, fault.name))
        if severity is not None and severity not in {s.value for s in m.Severity}:
            levels = [s.value for s in m.Severity]
            hint = did_you_mean(severity, levels) or "levels: " + ", ".join(levels)
            self.checker.error("E-UNKNOWN", sev_node, f"unknown severity '{severity}'", hint)
            severity = None
        duration = v.get("duration", (math.inf, None))[0]
        if duration is not None and duration <= 0:
            self.checker.error("E-RANGE", v["duration"][1], "a fault duration must be positive")
            duration = None
        formula = v.get(ACTIVE, (None, None))[0]
        activation = self.formulas.formula(formula) if formula is not None else None
        if severity is None or duration is None or activation is None or self.checker.failed:
            return None
        return m.FaultSpec(
            fault.name.name,
            kind,
            target if kind is not m.FaultKind.INFEASIBILITY else None,
            activation,
            None if duration == math.inf else duration,
            m.Severity(severity),
            v.get("hazard", ("", None))[0] or "",
        )

    def _fault_target(self, kind, target: str, node) -> None:
        kinds = self.declared
        found = kinds.get(target)
        if found is None:
            hint = did_you_mean(target, [n for n, k in kinds.items() if k == kind.value])
            self.checker.error(
                "E-UNDEFINED", node, f"no {kind.value} region named '{target}'", hint
            )
        elif found != kind.value:
            self.checker.error(
                "E-KIND",
                node,
                f"a {kind.value} fault must target a {kind.value} region; "
                f"'{target}' is a {found} region",
            )
