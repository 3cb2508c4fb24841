"""Every error rtaa raises for a caller to handle, in one flat module.

One class per failure a caller can do something about, each under `RtaaError`
(Gymnasium's ``error.py`` is the model). A class that replaces a ``ValueError``,
``KeyError`` or ``OSError`` a caller used to catch also derives from it, and says
so. The command line maps each class to its exit code in one table,
`rtaa.cli.EXIT_CODES`.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rtaa.spec.diagnostics import Diagnostic

__all__ = [  # noqa: RUF022 (grouped by what failed, as STYLE.md asks)
    "RtaaError",
    # names and settings
    "UnknownName",
    "RegistrationError",
    "ConfigError",
    # .mission files
    "SpecError",
    "SourceUnreadable",
    # the machine
    "CompilerUnavailable",
    "CompilerFailed",
    "ExecutorUnavailable",
    # files and records rtaa reads
    "PolicyError",
    "ReplayError",
    "TraceUnreadable",
    "CampaignError",
    "ReportError",
    # contracts
    "MonitorCheckError",
    # messages
    "did_you_mean",
]


class RtaaError(Exception):
    """Raised when rtaa cannot do what it was asked; the root of every rtaa error."""


def did_you_mean(word: str, candidates: Iterable[str]) -> str | None:
    """``did you mean 'x'?`` for the candidate nearest to `word`, or None."""
    close = difflib.get_close_matches(word, sorted(set(candidates)), n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else None


# --- names and settings -------------------------------------------------------------


class UnknownName(RtaaError, KeyError):
    """Raised when a name is not registered or not known (a monitor, fallback, planner,
    fault model, traffic model, method, executor, fault schedule, ...); also a
    ``KeyError``, which lookups raised before."""

    def __init__(
        self, kind: str, name: str, known: Sequence[str], where: str = "registered"
    ) -> None:
        super().__init__(kind, name)
        self.kind = kind
        """What was looked up: ``"monitor"``, ``"fault schedule"``, ..."""
        self.name = name
        """The name asked for."""
        self.known = tuple(known)
        """The names there are."""
        self.where = where
        """Where it was looked up, as the message says it (``"registered"``, ``"in x.mission"``)."""

    def __str__(self) -> str:
        hint = did_you_mean(self.name, self.known)
        listed = ", ".join(self.known) or "none"
        return f"no {self.kind} named {self.name!r} {self.where}" + (
            f"; {hint}" if hint else "") + f" ({listed})"  # fmt: skip


class RegistrationError(RtaaError, ValueError):
    """Raised when a name is registered twice in one registry; also a ``ValueError``."""


class ConfigError(RtaaError, ValueError):
    """Raised when a setting, option or argument has a value it does not allow (a
    negative gain, a horizon < 1, a seed out of range); the message states the value
    found. Also a ``ValueError``, which settings raised before."""


# --- .mission files -----------------------------------------------------------------


class SpecError(RtaaError):
    """Raised when a `.mission` file has errors; carries every diagnostic found."""

    def __init__(self, diagnostics: Sequence[Diagnostic], source: str | None = None) -> None:
        self.diagnostics = tuple(diagnostics)
        self.source = source
        first = self.diagnostics[0] if self.diagnostics else None
        super().__init__(f"{first.span}: {first.message}" if first else "invalid specification")

    def __str__(self) -> str:
        # Imported here: `rtaa.spec.diagnostics` imports this module.
        from rtaa.spec.diagnostics import render

        return render(self.diagnostics, self.source)


class SourceUnreadable(SpecError):
    """Raised when a `.mission` file cannot be read as one (missing, a directory,
    binary, not UTF-8, too large); its one diagnostic is ``E-IO``."""


# --- the machine --------------------------------------------------------------------


class CompilerUnavailable(RtaaError, FileNotFoundError):
    """Raised when the C compiler (``$CC``, else ``cc``) cannot be run at all; also a
    ``FileNotFoundError``, which it was before."""

    def __str__(self) -> str:
        return self.strerror or super().__str__()  # the message alone, without errno


class CompilerFailed(RtaaError):
    """Raised when the C compiler runs but cannot build a compiled kernel."""


class ExecutorUnavailable(RtaaError, RuntimeError):
    """Raised when the asked executor cannot start (Ray not installed, no cluster there);
    also a ``RuntimeError``, which it was before."""


# --- files and records rtaa reads ---------------------------------------------------


class PolicyError(RtaaError):
    """Raised when a policy file cannot be loaded or does not fit the pilot's spaces."""


class ReplayError(RtaaError):
    """Raised when a trace or its spec cannot be replayed; the message names the file
    and line, `hint` how to fix it."""

    def __init__(self, message: str, hint: str | None = None) -> None:
        super().__init__(message)
        self.hint = hint
        """How to fix it, or None."""


class TraceUnreadable(ReplayError):
    """Raised when a trace file cannot be read at all (missing, unreadable, not UTF-8)."""


class CampaignError(RtaaError, ValueError):
    """Raised when a campaign's grid or file is invalid (the message says how); also a
    ``ValueError``, which it was before."""


class ReportError(RtaaError, ValueError):
    """Raised when records cannot make a report: none, a corrupt ``rollouts.jsonl``, a
    record without a field the report reads, a table that does not fit; also a
    ``ValueError``, which it was before."""


# --- contracts ----------------------------------------------------------------------


class MonitorCheckError(RtaaError):
    """Raised when a monitor breaks the monitor contract; the message states what was found."""
