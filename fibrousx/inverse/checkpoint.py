"""The checkpoint of a field inversion (``fibrousx invert --control field``):
the optimiser's state after every iteration, so that ``--resume`` continues
an interrupted run.

It lives beside the output folder (never inside it: an interrupted run
leaves the checkpoint and no half-written results) in two files:

- ``.<out>.checkpoint.npz``, replaced whole after every iteration (written
  to a temporary file and renamed): a fingerprint of what the inversion
  depends on (the case, the beads, the options), the continuation in α (its
  first weight, every finished weight's entry with its interface data m and
  drift: at most a dozen), the weight in progress with its iteration count,
  m and drift at its last iteration, and the length of the misfit history;
- ``.<out>.checkpoint.history``, the misfit history, one JSON line per
  iteration, appended: a write costs the same at the first iteration and at
  the thousandth (the history is read up to the length the state records,
  so a run stopped between the two writes resumes consistently).

m is stored as one global vector with the coordinates and component of
each control DOF, so that a run resumes on any number of ranks; a
checkpoint of another case, bead file or mesh is refused in one sentence.
Rank 0 writes; whether it could is agreed across ranks, so that a full disk
or an unwritable folder ends the run on every rank with one sentence
(exit 2), not with a bug's exit on one rank and a hang on the others.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from fibrousx.errors import UserError

#: Largest distance (units of R) between a stored control DOF and the mesh's.
MATCH = 1e-9
#: What a refused ``--resume`` says for each part of :func:`fingerprint`.
DIFFERS = {"case": "the case differs", "beads": "the bead file differs",
           "options": "the options differ: α, --rotation or the surface basis"}


def path_for(out) -> Path:
    out = Path(out)
    return out.parent / f".{out.name}.checkpoint.npz"


def fingerprint(case, beads, options) -> dict:
    """Hashes of the case, the beads and the inversion's ``options`` (a dict),
    each apart so that a refused ``--resume`` can say which differs."""
    def digest(value):
        return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()

    h = hashlib.sha256()
    for a in (beads.x, beads.u, beads.sigma if beads.sigma is not None else np.zeros(0)):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return {"case": digest(case.parameters()), "beads": h.hexdigest(), "options": digest(options)}


def history_path(path) -> Path:
    """The misfit history's file beside the checkpoint ``path``."""
    path = Path(path)
    return path.with_name(path.name.removesuffix(".npz") + ".history")


def remove(path):
    """Remove the checkpoint ``path`` and its history (a finished run)."""
    for p in (Path(path), history_path(path)):
        p.unlink(missing_ok=True)


class Writer:
    """Writes the checkpoint ``path`` (module docstring) for the control DOFs
    at ``coordinates``; ``history`` is a resumed run's misfit history (its
    file rewritten once, to exactly that), None a fresh run's (an old
    history removed)."""

    def __init__(self, path, coordinates, comm, history=None):
        self.path, self.coordinates, self.comm = Path(path), coordinates, comm
        self.written = len(history or ())
        self._agreed(lambda: self._start(history or ()))

    def _agreed(self, action):
        """``action()`` on rank 0, its outcome agreed across ranks; an
        OSError becomes one sentence naming the file."""
        from fibrousx.run import agree

        def guarded():
            try:
                action()
            except OSError as exc:
                raise UserError(f"cannot write the checkpoint {self.path}: {exc.strerror or exc} (free space "
                                "or choose another --out)") from None

        agree(self.comm, guarded, root_only=True)

    def _start(self, history):
        with open(history_path(self.path), "w", encoding="utf-8") as fh:
            fh.writelines(json.dumps(entry) + "\n" for entry in history)

    def write(self, state):
        """Store ``state`` (dict: "fingerprint", "alpha0", "path", "history",
        "current", and the arrays "ms", "drifts", "m", "drift"): the
        history's new entries appended, the rest replaced."""
        history = state["history"]
        self._agreed(lambda: self._write(state, history))
        self.written = len(history)

    def _write(self, state, history):
        with open(history_path(self.path), "a", encoding="utf-8") as fh:
            fh.writelines(json.dumps(entry) + "\n" for entry in history[self.written:])
        arrays = {k: np.asarray(state[k], dtype=float) for k in ("ms", "drifts", "m", "drift")}
        meta = {k: state[k] for k in ("fingerprint", "alpha0", "path", "current")} | {"history_length": len(history)}
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            with open(tmp, "wb") as fh:
                np.savez(fh, meta=np.array(json.dumps(meta)), coordinates=self.coordinates, **arrays)
            os.replace(tmp, self.path)
        finally:
            if tmp.is_file():
                tmp.unlink()


def _history(path, length):
    """The first ``length`` entries of the history file ``path``."""
    if not path.is_file():
        raise ValueError(f"its history {path.name} is missing")
    with open(path, encoding="utf-8") as fh:
        return [json.loads(fh.readline()) for _ in range(length)]


def check(path, key):
    """One sentence unless ``path`` is a readable checkpoint of the inversion ``key``."""
    read(path, key, None)


def read(path, key, coordinates) -> dict:
    """The state of :func:`write`, its m reordered to the mesh's control DOFs
    (``coordinates`` of :meth:`fibrousx.inverse.field.Controls.coordinates`;
    None: not reordered); one sentence if it is missing, unreadable or
    another inversion's."""
    path = Path(path)
    try:
        with np.load(path) as data:
            state = json.loads(str(data["meta"]))
            stored = data["coordinates"]
            state.update({k: data[k] for k in ("ms", "drifts", "m", "drift")})
        state["history"] = _history(history_path(path), state["history_length"])
    except FileNotFoundError:
        raise UserError(f"--resume: no checkpoint {path} (an interrupted field inversion into this --out "
                        "leaves one)") from None
    except (OSError, ValueError, KeyError) as exc:
        raise UserError(f"--resume: {path} is not a fibrousx checkpoint ({exc})") from None
    if not isinstance(state["fingerprint"], dict):
        raise UserError(f"--resume: {path} was written by an older version of fibrousx, which this "
                        "one cannot resume; run without --resume to start afresh")
    differ = [DIFFERS[part] for part in key if state["fingerprint"].get(part) != key[part]]
    if differ:
        raise UserError(f"--resume: {path} belongs to another inversion ({', '.join(differ)}); run without "
                        "--resume to start afresh")
    if coordinates is None:
        return state
    if len(stored) != len(coordinates):
        raise UserError(f"--resume: {path} was written on another mesh; run without --resume to start afresh")
    distance, index = cKDTree(stored).query(coordinates)
    if distance.max(initial=0.0) > MATCH or len(set(index)) != len(index):
        raise UserError(f"--resume: {path} was written on another mesh; run without --resume to start afresh")
    state["ms"] = state["ms"].reshape(-1, len(stored))[:, index]
    state["m"] = state["m"][index] if len(state["m"]) else state["m"]
    return state
