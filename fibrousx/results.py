"""Results files: JSON that carries its parameters and versions, written
atomically (a killed run never leaves a half-written file); and the typed,
versioned results of studies (:class:`StudyResult`), which save to a folder
(``results.json`` plus the arrays in ``results.npz``) and load back into the
same objects."""

from __future__ import annotations

import dataclasses
import datetime
import functools
import hashlib
import io
import json
import os
import platform
import tempfile
import types
import typing
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from fibrousx.errors import UserError


@functools.cache
def source_digest() -> str:
    """The sha256 (16 hex digits) of the package's source: every ``.py``
    file under ``fibrousx/``, by relative path and content.  It names the
    code a result came from where no git is at hand (the stack's root, a
    container); the same checkout gives the same digest.  Read once per
    process: a sweep reuses a case's result, and a study a mesh-family
    member, only when they carry today's digest."""
    import fibrousx

    root = Path(fibrousx.__file__).parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def provenance() -> dict:
    """Package, DOLFINx and Python versions, the source's digest
    (:func:`source_digest`), host and time; inside a Debian root of
    stack/run also its suite and versions key (the hash of its
    /etc/fibrousx-stack-versions)."""
    import fibrousx

    now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    info: dict[str, Any] = {"fibrousx": fibrousx.__version__, "source_sha256": source_digest(),
                            "python": platform.python_version(), "host": platform.node(), "time": now}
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


@dataclasses.dataclass(frozen=True)
class Censored:
    """A measure known only to lie beyond ``value`` (``bound`` ">": the
    profile stays above its level out to the boundary)."""

    bound: str
    value: float


@dataclasses.dataclass(frozen=True)
class Failed:
    """In place of a measure: the case ``failed`` did not converge (``error``)."""

    failed: str
    error: str


#: A study's scalar measure: a number, a bound, a failed case, or nothing.
Value = float | Censored | Failed | None


def value(x) -> Value:
    """A measure of a case's results.json (a number, ``{"bound", "value"}``,
    ``{"failed", "error"}`` or None) as a :data:`Value`."""
    if is_censored(x):
        return Censored(x["bound"], float(x["value"]))
    if is_failure(x):
        return Failed(x["failed"], x["error"])
    return None if x is None else float(x)


#: The format of study results this fibrousx writes and reads; format 1 was
#: the untyped results.json of the studies before (no "format" key), format
#: 2 had no error bars from mesh families (:mod:`fibrousx.gridconvergence`),
#: format 3 did not say on which members a censored record is a bound.
FORMAT = 4


class ResultsFormatError(UserError):
    """A study's results file of another format than :data:`FORMAT`."""


def _encode(obj, arrays: dict | None, key: str):
    """JSON-able form of ``obj``; arrays go into ``arrays`` (a reference
    ``{"array": key}`` in their place), or stay arrays if it is None."""
    if isinstance(obj, np.ndarray):
        if arrays is None:
            return obj
        arrays[key] = obj
        return {"array": key}
    if dataclasses.is_dataclass(obj):
        return {f.name: _encode(getattr(obj, f.name), arrays, f"{key}/{f.name}") for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): _encode(v, arrays, f"{key}/{k}") for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_encode(v, arrays, f"{key}/{i}") for i, v in enumerate(obj)]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _fits(kind, data) -> bool:
    """Whether ``data`` is the stored form of a dataclass ``kind`` (its field names)."""
    return isinstance(data, dict) and set(data) == {f.name for f in dataclasses.fields(kind)}


def _decode(kind, data, arrays):
    """``data`` (stored form) as an object of the annotated type ``kind``."""
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if data is None and type(None) in args:
            return None
        for member in args:  # a dataclass member by its field names, then the others
            if dataclasses.is_dataclass(member) and _fits(member, data):
                return _decode(member, data, arrays)
        for member in args:
            if not dataclasses.is_dataclass(member) and member is not type(None):
                try:
                    return _decode(member, data, arrays)
                except (TypeError, ValueError):
                    continue
        raise ValueError(f"{data!r} is none of {kind}")
    if kind is np.ndarray:
        if isinstance(data, dict) and set(data) == {"array"}:
            return np.asarray(arrays[data["array"]])
        return np.asarray(data)
    if dataclasses.is_dataclass(kind):
        if not isinstance(data, dict):
            raise TypeError(f"{data!r} is not a {kind.__name__}")
        hints = typing.get_type_hints(kind)
        missing = [f.name for f in dataclasses.fields(kind) if f.name not in data and f.default is dataclasses.MISSING
                   and f.default_factory is dataclasses.MISSING]
        if missing:
            raise ValueError(f"{kind.__name__}: missing {', '.join(missing)}")
        return kind(**{f.name: _decode(hints[f.name], data[f.name], arrays)
                       for f in dataclasses.fields(kind) if f.name in data})
    if origin is dict:
        return {k: _decode(args[1], v, arrays) for k, v in data.items()}
    if origin in (list, tuple):
        if not isinstance(data, list):
            raise TypeError(f"{data!r} is not a list")
        items = [_decode(args[0], v, arrays) for v in data]
        return items if origin is list else tuple(items)
    if kind is float:
        if isinstance(data, bool) or not isinstance(data, int | float):
            raise TypeError(f"{data!r} is not a number")
        return float(data)
    if kind in (int, str, bool):
        if not isinstance(data, kind) or (kind is int and isinstance(data, bool)):
            raise TypeError(f"{data!r} is not a {kind.__name__}")
        return data
    return data  # typing.Any


class StudyResult:
    """Base of the typed results of studies (dataclasses): ``to_dict`` /
    ``from_dict`` with the format version, ``save`` / ``load`` to a folder."""

    study: ClassVar[str]

    def to_dict(self) -> dict:
        """Every field (arrays as numpy arrays), plus ``study`` and ``format``."""
        return {"study": self.study, "format": FORMAT, **_encode(self, None, "")}

    @classmethod
    def from_dict(cls, data: dict, arrays=None, where="results"):
        """The result stored in ``data`` (``to_dict``'s form, or the saved
        JSON with its arrays); another format is refused in one sentence."""
        fmt = data.get("format", 1)
        if fmt != FORMAT:
            raise ResultsFormatError(
                f"{where} holds {cls.study} results of format {fmt}"
                + (" (written by fibrousx before typed study results)" if fmt == 1 else "")
                + f"; this fibrousx reads format {FORMAT}: run `fibrousx reproduce {cls.study}` again")
        fields = {k: v for k, v in data.items() if k not in ("study", "format", "provenance")}
        try:
            return _decode(cls, fields, arrays or {})
        except (TypeError, ValueError, KeyError) as exc:
            raise ResultsFormatError(f"{where}: not {cls.study} results of format {FORMAT} ({exc})") from None

    def save(self, folder) -> Path:
        """``folder/results.json`` (with provenance) and ``folder/results.npz``."""
        folder = Path(folder)
        arrays: dict = {}
        data = {"study": self.study, "format": FORMAT, **_encode(self, arrays, "")}
        buf = io.BytesIO()
        np.savez_compressed(buf, **{k.strip("/").replace("/", "|"): v for k, v in arrays.items()})
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".results.npz.")
        with os.fdopen(fd, "wb") as fh:
            fh.write(buf.getvalue())
        os.replace(tmp, folder / "results.npz")
        write_json(folder / "results.json", data)
        return folder / "results.json"

    @classmethod
    def load(cls, folder):
        """The result saved in ``folder`` (see :meth:`save`)."""
        folder = Path(folder)
        data = read_results(folder / "results.json")
        if data.get("format", 1) != FORMAT:
            return cls.from_dict(data, where=str(folder / "results.json"))
        try:
            with np.load(folder / "results.npz") as npz:
                arrays = {"/" + k.replace("|", "/"): npz[k] for k in npz.files}
        except (OSError, ValueError, EOFError) as exc:
            raise ResultsFormatError(f"{folder / 'results.npz'}: cannot be read "
                                     f"({exc or type(exc).__name__})") from None
        return cls.from_dict(data, arrays, where=str(folder / "results.json"))


def equal(a, b) -> bool:
    """Whether two results (or their parts) are equal, arrays elementwise
    (NaN equal to NaN)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b)) if a.dtype.kind == "f"
                                                 else a == b))
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(equal(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return isinstance(b, list | tuple) and len(a) == len(b) and all(map(equal, a, b))
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return a == b
