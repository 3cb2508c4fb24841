"""The files rtaa writes, and what the command line says when it cannot.

`write_text` replaces a file's text the way an editor does: atomically (a crash
never leaves half a file), keeping the file's mode, writing through a symlink
to its target (the link stays a link), and refusing a read-only file instead
of silently replacing it. `output_problem` says, before an episode runs,
why an output path (``--trace``, ``--video``) cannot be written, so the run
fails at once rather than after the whole episode. `environment_message`
turns an `OSError` — a full disk, a read-only place, a missing compiler — into
the one line the command line prints: these are the environment's errors,
not bugs in rtaa.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

__all__ = [
    "SEED_RANGE",
    "environment_message",
    "interrupted_message",
    "output_problem",
    "write_text",
]

SEED_RANGE = (0, 2**32 - 1)
"""Seeds an episode accepts (numpy's and highway-env's seeding range)."""


def interrupted_message(decisions: int, traced: bool) -> str:
    """The one line Ctrl-C prints: how many decisions completed (and, with a
    trace, are written in full)."""
    if traced:
        return f"interrupted; the trace holds {decisions} complete decisions"
    return f"interrupted after {decisions} decisions"


def output_problem(path: Path, what: str) -> str | None:
    """Why `path` cannot be written as `what` (``the trace``, ``the video``), or None.

    Checked before anything runs: the directory exists and is writable, the
    path is not a directory and, if it exists, is writable.
    """
    target = Path(os.path.realpath(path))
    directory = target.parent
    if target.is_dir():
        return f"cannot write {what} {path}: it is a directory"
    if not directory.is_dir():
        return f"cannot write {what} {path}: directory {directory} does not exist"
    if target.exists():
        if not os.access(target, os.W_OK):
            return f"cannot write {what} {path}: permission denied"
    elif not os.access(directory, os.W_OK | os.X_OK):
        return f"cannot write {what} {path}: directory {directory} is not writable"
    return None


def write_text(path: Path, text: str) -> None:
    """Replace the text of `path` atomically, keeping its mode; through a symlink,
    the link's target is written. Raises `PermissionError` for a read-only file
    and `OSError` when the directory cannot be written."""
    target = Path(os.path.realpath(path))
    try:
        mode: int | None = stat.S_IMODE(target.stat().st_mode)
    except FileNotFoundError:
        mode = None
    if mode is not None and not (mode & stat.S_IWUSR and os.access(target, os.W_OK)):
        raise PermissionError(13, "the file is read-only", str(path))
    if mode is None:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def environment_message(err: OSError) -> str:
    """One line for an error of the environment: what failed, and on what."""
    reason = err.strerror or str(err) or type(err).__name__
    where = err.filename
    return f"{reason}: {where}" if where and str(where) not in reason else reason
