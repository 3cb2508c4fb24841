"""Property tests that prove their interesting branch ran.

A property test whose examples never reach the case it is about passes without
testing anything (a monotone-in-H test that sees no rejection). Decorate the
`@given` test with ``@requires("branch", ...)`` and call ``ran("branch")`` where
that case is exercised; the test fails when a required branch never ran in all
its examples. Each call is also a `hypothesis.event`, so ``--hypothesis-show-statistics``
shows how often each branch ran. The count lives in the test's own call, so it
holds under pytest-xdist too.
"""

from __future__ import annotations

import contextvars
import functools
from collections import Counter
from collections.abc import Callable
from typing import Any, TypeVar

from hypothesis import event
from hypothesis.control import currently_in_test_context

__all__ = ["ran", "requires"]

_F = TypeVar("_F", bound=Callable[..., Any])
_SEEN: contextvars.ContextVar[Counter[str] | None] = contextvars.ContextVar("seen", default=None)


def ran(branch: str) -> None:
    """Record that `branch` was exercised by the current example (also outside a
    property test, where it only counts)."""
    if currently_in_test_context():
        event(branch)
    seen = _SEEN.get()
    if seen is not None:
        seen[branch] += 1


def requires(*branches: str) -> Callable[[_F], _F]:
    """Fail the decorated test when one of `branches` never ran (see `ran`)."""

    def decorate(test: _F) -> _F:
        @functools.wraps(test)
        def run(*args: Any, **kwargs: Any) -> Any:
            seen: Counter[str] = Counter()
            token = _SEEN.set(seen)
            try:
                result = test(*args, **kwargs)
            finally:
                _SEEN.reset(token)
            missing = [b for b in branches if not seen[b]]
            assert not missing, f"{test.__name__}: no example ran {missing} (ran: {dict(seen)})"
            return result

        return run  # type: ignore[return-value]

    return decorate
