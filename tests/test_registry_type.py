"""`rtaa.registry.Registry`: what monitors, fallbacks, planners and fault models are
registered in."""

from __future__ import annotations

import pytest

from rtaa.errors import RegistrationError, UnknownName
from rtaa.fallback import FALLBACKS
from rtaa.fallback.conservative import ConservativeFallback
from rtaa.monitor.base import MONITORS, registered
from rtaa.monitor.successor import SuccessorSafeMonitor
from rtaa.registry import Registry
from rtaa.sim.dqn import DqnPlanner
from rtaa.sim.fault_models import FAULT_MODELS, Traversal
from rtaa.sim.planner import PLANNERS, RulePlanner


def test_register_names_the_class_and_refuses_a_second_class_under_one_name():
    things: Registry[type] = Registry("thing")

    @things.register("a")
    class A:
        name = ""

    assert things.lookup("a") is A and A.name == "a"
    with pytest.raises(RegistrationError, match="a thing named 'a' is already registered"):
        things.register("a")(type("B", (), {}))
    with pytest.raises(ValueError, match="already registered"):  # what it raised before
        things.add("a", type("C", (), {}))


def test_lookup_of_an_unknown_name_lists_what_is_registered():
    things: Registry[type] = Registry("thing")
    things.register("b")(type("B", (), {"name": ""}))
    with pytest.raises(UnknownName, match=r"no thing named 'c' registered \(b\)") as error:
        things.lookup("c")
    assert isinstance(error.value, KeyError)  # what lookups raised before
    assert (error.value.kind, error.value.name, error.value.known) == ("thing", "c", ("b",))
    things.add("bee", type("Bee", (), {}))
    with pytest.raises(UnknownName, match=r"'bea' registered; did you mean 'bee'\? \(b, bee\)"):
        things.lookup("bea")


def test_monitors_fallbacks_planners_and_fault_models_live_in_registries():
    registered()
    assert MONITORS.lookup("rtaa").name == "rtaa"
    assert FALLBACKS.lookup("conservative").name == "conservative"
    assert PLANNERS.lookup("rule") is RulePlanner and PLANNERS.lookup("dqn") is DqnPlanner
    assert isinstance(FAULT_MODELS.lookup("restricted/severe"), Traversal)
    for registry in (MONITORS, FALLBACKS, PLANNERS, FAULT_MODELS):
        with pytest.raises(UnknownName, match=f"no {registry.kind} named 'nope'"):
            registry.lookup("nope")


def test_the_shipped_monitor_and_fallback_names_look_up_their_classes():
    registered()
    assert MONITORS.lookup("rtaa") is SuccessorSafeMonitor and SuccessorSafeMonitor.name == "rtaa"
    assert FALLBACKS.lookup("conservative") is ConservativeFallback
    assert ConservativeFallback.name == "conservative"
