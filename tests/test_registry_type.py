"""`rtaa.registry.Registry`: what monitors and fallbacks are registered in."""

from __future__ import annotations

import pytest

from rtaa.fallback import FALLBACKS
from rtaa.fallback.conservative import ConservativeFallback
from rtaa.monitor.base import MONITORS, registered
from rtaa.monitor.successor import SuccessorSafeMonitor
from rtaa.registry import Registry


def test_register_names_the_class_and_refuses_a_second_class_under_one_name():
    things: Registry[type] = Registry("thing")

    @things.register("a")
    class A:
        name = ""

    assert things.lookup("a") is A and A.name == "a"
    with pytest.raises(ValueError, match="a thing named 'a' is already registered"):
        things.register("a")(type("B", (), {}))


def test_lookup_of_an_unknown_name_lists_what_is_registered():
    things: Registry[type] = Registry("thing")
    things.register("b")(type("B", (), {"name": ""}))
    with pytest.raises(KeyError, match="no thing named 'c'; registered: b"):
        things.lookup("c")


def test_the_shipped_monitor_and_fallback_names_look_up_their_classes():
    registered()
    assert MONITORS.lookup("rtaa") is SuccessorSafeMonitor and SuccessorSafeMonitor.name == "rtaa"
    assert FALLBACKS.lookup("conservative") is ConservativeFallback
    assert ConservativeFallback.name == "conservative"
