"""The two kinds of failure, and their exit codes.

A :class:`UserError` is bad input or an impossible request: the command ends
with :data:`EXIT_USER` and one sentence naming the key, file or value.  A run
whose computation fails (load stepping stops short of the full load, a study
with failed cases) ends with :data:`EXIT_FAILED` after writing what it has.
Anything else is a bug: :data:`EXIT_INTERNAL`, a short message, and the
traceback in the run's log.
"""

from __future__ import annotations

EXIT_FAILED = 1
EXIT_USER = 2
EXIT_INTERNAL = 3


class UserError(ValueError):
    """Bad input or an impossible request; its message is one sentence that
    names the offending key, file or value."""


_received: list[int] = []


def on_signal(signum, frame):
    """Ctrl-C (SIGINT) and SIGTERM end a command the same way: a
    KeyboardInterrupt, remembered, because PETSc turns an exception raised in
    one of its callbacks (a residual assembly interrupted mid-solve) into its
    own error code."""
    _received.append(signum)
    raise KeyboardInterrupt(f"signal {signum}")


def interrupted() -> int | None:
    """The signal that interrupted this process, if any."""
    return _received[-1] if _received else None
