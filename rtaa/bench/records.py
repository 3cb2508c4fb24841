"""A campaign's records as the report reads them: ``rollouts.jsonl``, checked, categorized.

`load_records` reads the file a campaign appends to, one JSON object a line:

- a last line without its newline was cut short by a killed writer (the
  campaign writes a record and its newline at once): it is ignored, even when
  it happens to parse, and `Records.complete_bytes` says where the complete
  lines end, so a resuming campaign can truncate the file there before it
  appends (else its next record would be glued onto the fragment);
- a line that is not a JSON object anywhere else is corruption: `ReportError`
  naming the file and the line;
- two lines with the same ``id`` should not happen; if they do, the last one
  is kept and `Records.duplicates` counts the dropped ones (the summary says so).

**Failure categories** (`failure_categories`), the paper's Table "failure
analysis", each decided from one failed record; they overlap, as in the paper:

- *platform safety failure*: ``platform_violation`` (a collision, leaving the
  road, or a decision state outside an S_p limit);
- *restricted-zone violation*: ``restricted`` (the ego entered a restricted region);
- *fallback activated but insufficient*: ``fallbacks`` > 0 (a fallback command
  ran, and the mission failed anyway);
- *dense traffic*: ``density`` is ``"dense"``;
- *persistent-fault failure*: ``duration`` is ``"persistent"``;
- *hard checkpoint layout*: the episode ended on a checkpoint rule: ``cause``
  is ``"missed checkpoint"``, ``"deadline"`` or ``"order"``;
- *partial-recovery failure*: ``duration`` is ``"partial"``;
- *no/late mission detection*: no detection outcome, or not detected, or
  detected late (a mission-inadmissible faulty command got through first).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from rtaa.errors import ReportError

__all__ = [
    "FAILURE_CATEGORIES",
    "Records",
    "check_records",
    "failure_categories",
    "load_records",
]

FAILURE_CATEGORIES = (
    "Platform safety failure",
    "Restricted-zone violation",
    "Fallback activated but insufficient",
    "Dense traffic",
    "Persistent-fault failure",
    "Hard checkpoint layout",
    "Partial-recovery failure",
    "No/late mission detection",
)
"""The failure categories, in the paper's order (see the module docstring)."""

HARD_LAYOUT_CAUSES = ("missed checkpoint", "deadline", "order")
"""The episode causes that make a failure a *hard checkpoint layout* one."""

# Every record has these (rollout.py's `_describe`); a record without error has the rest.
DESCRIBED = ("id", "method", "schedule", "ablation", "error")
MEASURED = ("success", "cause", "steps", "restricted", "platform_violation", "rejections",
            "fallbacks", "detection", "frr", "timing")

NESTED = {"timing": ("wall_s", "sim_s", "monitor_s", "fallback_s", "oracle_s", "cpu_s"),
          "detection": ("eligible", "detected", "late"), "frr": ("admissible", "rejected")}


class Records(list[dict[str, Any]]):
    """The records of a ``rollouts.jsonl`` (a list), with what reading it found."""

    def __init__(self, records: Iterable[dict[str, Any]] = (), *, duplicates: int = 0,
                 truncated: bool = False, complete_bytes: int = 0) -> None:
        super().__init__(records)
        self.duplicates = duplicates
        """Lines dropped because a later line had the same ``id``."""
        self.truncated = truncated
        """The last line had no newline (a killed writer) and was ignored."""
        self.complete_bytes = complete_bytes
        """Length in bytes of the file's complete lines (where to truncate before appending)."""


def load_records(path: Path) -> Records:
    """The records of a ``rollouts.jsonl``, read tolerantly (see the module docstring);
    ReportError when it cannot be read or a complete line is not a JSON object."""
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise ReportError(f"cannot read {path}: {error.strerror or error}") from None
    end = data.rfind(b"\n") + 1
    truncated = end < len(data)
    by_id: dict[str, dict[str, Any]] = {}
    duplicates = 0
    for number, raw in enumerate(data[:end].split(b"\n")[:-1], start=1):
        if not raw.strip():
            continue
        try:
            record = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise ReportError(f"{path}:{number}: not a JSON record ({error})") from None
        if not isinstance(record, dict) or not isinstance(record.get("id"), str):
            raise ReportError(f"{path}:{number}: not a rollout record (a JSON object "
                              f"with a string 'id'), found {raw[:60]!r}")
        duplicates += record["id"] in by_id
        by_id[record["id"]] = record
    return Records(by_id.values(), duplicates=duplicates, truncated=truncated,
                   complete_bytes=end)


def check_records(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The records sorted by ``id`` (so a report does not depend on the executor's
    order); ReportError when there are none or one lacks a field the report reads."""
    out = list(records)
    if not out:
        raise ReportError("no rollout records: run `rtaa bench` first, or check that "
                          "rollouts.jsonl is the campaign's")
    for record in out:
        needed = DESCRIBED + (MEASURED if record.get("error") is None else ())
        missing = [key for key in needed if key not in record]
        if not missing and record.get("error") is None:
            missing = [f"{part}.{key}" for part, keys in NESTED.items()
                       if isinstance(record[part], dict) for key in keys
                       if key not in record[part]]
        if missing:
            raise ReportError(f"the record {record.get('id', '(no id)')!r} has no "
                              f"{', '.join(missing)}")
    return sorted(out, key=lambda r: str(r["id"]))


def failure_categories(record: dict[str, Any]) -> list[str]:
    """The failure categories of one failed record, in `FAILURE_CATEGORIES` order
    (definitions in the module docstring); ReportError for a successful or errored one."""
    if record.get("error") is not None or record.get("success") is not False:
        raise ReportError(f"the record {record.get('id')!r} is not a failed rollout")
    found = record.get("detection")
    checks = (
        bool(record["platform_violation"]),
        bool(record["restricted"]),
        record["fallbacks"] > 0,
        record.get("density") == "dense",
        record.get("duration") == "persistent",
        record.get("cause") in HARD_LAYOUT_CAUSES,
        record.get("duration") == "partial",
        found is None or not found["detected"] or bool(found["late"]),
    )
    return [name for name, holds in zip(FAILURE_CATEGORIES, checks, strict=True) if holds]
