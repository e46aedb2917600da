"""Results files: JSON that carries its parameters and versions, written
atomically (a killed run never leaves a half-written file)."""

from __future__ import annotations

import datetime
import json
import os
import platform
import tempfile
from pathlib import Path

import numpy as np

from fibrousx.errors import UserError


def provenance() -> dict:
    """Package, DOLFINx and Python versions, host and time; inside a Debian
    root of stack/run also its suite and versions key (the hash of its
    /etc/fibrousx-stack-versions)."""
    import fibrousx

    info = {"fibrousx": fibrousx.__version__, "python": platform.python_version(), "host": platform.node(),
            "time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    try:
        import dolfinx

        info["dolfinx"] = dolfinx.__version__
    except ImportError:
        pass
    if os.environ.get("FIBROUSX_STACK_KEY"):
        info["stack"] = {"suite": os.environ.get("FIBROUSX_IN_STACK", ""), "key": os.environ["FIBROUSX_STACK_KEY"]}
    return info


def _default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"cannot store {type(o).__name__} in JSON")


def atomic_write_text(path, text: str):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def write_json(path, data: dict):
    """Write ``data`` plus provenance to ``path`` atomically."""
    atomic_write_text(path, json.dumps({**data, "provenance": provenance()}, indent=2, default=_default) + "\n")


def read_document(path, parse, error):
    """``parse`` of the text of ``path`` (json.loads, tomllib.loads); a
    missing, unreadable (a directory, a symlink loop), non-UTF-8 or
    unparsable file raises ``error`` with one sentence."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, not a file") from None
    except OSError as exc:  # a symlink loop, no permission
        raise error(f"{path}: cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise error(f"{path}: is not UTF-8 text (byte {exc.start})") from None
    try:
        return parse(text)
    except ValueError as exc:  # JSONDecodeError, TOMLDecodeError
        raise error(f"{path}: cannot be read ({' '.join(str(exc).split())})") from None


class UnreadableResults(UserError):
    """A results file that is truncated, corrupt or not a JSON object."""


def read_results(path, error=UnreadableResults) -> dict:
    """The JSON object in ``path``; a missing, unreadable or truncated file,
    or one that holds no object, raises ``error`` naming the file."""
    try:
        data = read_document(path, json.loads, error)
    except OSError as exc:  # a folder, no permission
        raise error(f"{path}: cannot be read ({exc.strerror})") from None
    if not isinstance(data, dict):
        raise error(f"{path}: holds no results (not a JSON object)")
    return data


def read_status(folder) -> dict | None:
    """The results.json of a run folder; None if there is none yet."""
    path = Path(folder) / "results.json"
    return read_results(path) if path.exists() else None


def censored(value: float, bound: str = ">") -> dict:
    """A measure known only to lie beyond ``value`` (e.g. a profile that stays
    above its level out to the boundary): ``{"bound": ">", "value": value}``."""
    return {"bound": bound, "value": float(value)}


def is_censored(value) -> bool:
    return isinstance(value, dict) and set(value) == {"bound", "value"}


def failure(case: str, error: str) -> dict:
    """What a study records in place of the measures of a case that failed:
    ``{"failed": case, "error": error}``."""
    return {"failed": case, "error": error}


def is_failure(value) -> bool:
    return isinstance(value, dict) and set(value) == {"failed", "error"}
