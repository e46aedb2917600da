"""The checkpoint of a field inversion (``fibrousx invert --control field``):
the optimiser's state after every iteration, so that ``--resume`` continues
an interrupted run.

It lives beside the output folder, ``.<out>.checkpoint.npz`` (never inside
it: an interrupted run leaves the checkpoint and no half-written results),
written whole to a temporary file and renamed.  It holds: a fingerprint of
what the inversion depends on (the case, the beads, the options), the
continuation in α (its first weight, every finished weight's entry with its
interface data m and drift), the weight in progress with its iteration
count, m and drift at its last iteration, and the misfit history.  m is
stored as one global vector with the coordinates and component of each
control DOF, so that a run resumes on any number of ranks; a checkpoint of
another case, bead file or mesh is refused in one sentence.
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


def path_for(out) -> Path:
    out = Path(out)
    return out.parent / f".{out.name}.checkpoint.npz"


def fingerprint(case, beads, options) -> str:
    """A hash of the case, the beads and the inversion's ``options`` (a dict)."""
    h = hashlib.sha256(json.dumps([case.parameters(), options], sort_keys=True, default=str).encode())
    for a in (beads.x, beads.u, beads.sigma if beads.sigma is not None else np.zeros(0)):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


def write(path, state, coordinates, comm):
    """Store ``state`` (dict: "fingerprint", "alpha0", "path", "history",
    "current", and the arrays "ms", "drifts", "m", "drift") on rank 0."""
    if comm.rank != 0:
        return
    path = Path(path)
    arrays = {k: np.asarray(state[k], dtype=float) for k in ("ms", "drifts", "m", "drift")}
    meta = {k: state[k] for k in ("fingerprint", "alpha0", "path", "history", "current")}
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, meta=np.array(json.dumps(meta)), coordinates=coordinates, **arrays)
    os.replace(tmp, path)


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
    except FileNotFoundError:
        raise UserError(f"--resume: no checkpoint {path} (an interrupted field inversion into this --out "
                        "leaves one)") from None
    except (OSError, ValueError, KeyError) as exc:
        raise UserError(f"--resume: {path} is not a fibrousx checkpoint ({exc})") from None
    if state["fingerprint"] != key:
        raise UserError(f"--resume: {path} belongs to another inversion (case, beads or options differ); "
                        "run without --resume to start afresh")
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
