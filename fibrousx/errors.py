"""The two kinds of failure, and their exit codes.

A :class:`UserError` is bad input or an impossible request: the command ends
with :data:`EXIT_USER` and one sentence naming the key, file or value.  A run
whose computation fails (load stepping stops short of the full load, a study
with failed cases) ends with :data:`EXIT_FAILED` after writing what it has.
Anything else is a bug: :data:`EXIT_INTERNAL`, a short message, and the
traceback in the run's log.
"""

from __future__ import annotations

import errno

EXIT_FAILED = 1
EXIT_USER = 2
EXIT_INTERNAL = 3


class UserError(ValueError):
    """Bad input or an impossible request; its message is one sentence that
    names the offending key, file or value."""


#: OSError numbers that say an output folder cannot take a command's files:
#: a full disk or quota, a read-only file system, no permission
UNWRITABLE = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM)


def cannot_write(exc: OSError, out) -> UserError | None:
    """The sentence for an ``exc`` of :data:`UNWRITABLE` (None for another
    OSError, a bug's): the output ``out`` cannot be written."""
    if exc.errno not in UNWRITABLE:
        return None
    return UserError(f"cannot write to {out}: {exc.strerror} (nothing written there; free some space or "
                     "give another --out)")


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
