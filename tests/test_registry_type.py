"""`rtaa.registry.Registry`: what monitors and fallbacks are registered in."""

from __future__ import annotations

import pytest

from rtaa.fallback import FALLBACKS
from rtaa.monitor.base import MONITORS, registered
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


def test_monitors_and_fallbacks_live_in_registries():
    registered()
    assert isinstance(MONITORS, Registry) and "rtaa" in MONITORS
    assert isinstance(FALLBACKS, Registry) and "conservative" in FALLBACKS
