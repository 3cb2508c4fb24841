"""`Registry`: what a campaign picks by name (monitors, fallbacks, planners, fault models).

A registry is a plain ``dict`` from name to entry, with a decorator that
registers a class under a name (and records it as the class's ``name``), `add`
for an entry that is not a class (a configured fault model), and a lookup whose
error lists what is registered. A campaign asks a registry, never an if/elif
chain.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from rtaa.errors import RegistrationError, UnknownName

__all__ = ["Registry"]

T = TypeVar("T")


class Registry(dict[str, T]):
    """Entries of one kind (`kind` names it in messages), by name."""

    def __init__(self, kind: str) -> None:
        super().__init__()
        self.kind = kind

    def add(self, name: str, entry: T) -> T:
        """Register `entry` under `name`; `RegistrationError` if the name is taken."""
        if name in self:
            raise RegistrationError(f"a {self.kind} named {name!r} is already registered")
        self[name] = entry
        return entry

    def register(self, name: str) -> Callable[[T], T]:
        """Class decorator: register a class under `name` and set its ``name``."""

        def register(cls: T) -> T:
            self.add(name, cls)
            cls.name = name  # type: ignore[attr-defined]  # a registry of classes
            return cls

        return register

    def lookup(self, name: str) -> T:
        """The entry registered as `name`; `UnknownName` (a KeyError) naming what is
        registered."""
        try:
            return self[name]
        except KeyError:
            raise UnknownName(self.kind, name, sorted(self)) from None
