"""`Registry`: named classes a campaign picks by name (monitors, fallbacks).

A registry is a plain ``dict`` from name to class, with a decorator that
registers a class under a name (and records it as the class's ``name``) and a
lookup whose error lists what is registered. A campaign asks a registry,
never an if/elif chain.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["Registry"]

T = TypeVar("T", bound=type[Any])


class Registry(dict[str, T]):
    """Classes of one kind (`kind` names it in messages), by name."""

    def __init__(self, kind: str) -> None:
        super().__init__()
        self.kind = kind

    def register(self, name: str) -> Callable[[T], T]:
        """Class decorator: register a class under `name` and set its ``name``."""

        def register(cls: T) -> T:
            if name in self:
                raise ValueError(f"a {self.kind} named {name!r} is already registered")
            cls.name = name
            self[name] = cls
            return cls

        return register

    def lookup(self, name: str) -> T:
        """The class registered as `name`; KeyError naming what is registered."""
        try:
            return self[name]
        except KeyError:
            known = ", ".join(sorted(self)) or "none"
            raise KeyError(f"no {self.kind} named {name!r}; registered: {known}") from None
