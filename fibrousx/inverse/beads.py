"""Bead files: reference positions and measured displacements of the beads
around a cell, with their units and optional uncertainties.

    # units: um                    (or "# units: x=um, u=nm"; or --units)
    x,y,z,ux,uy,uz[,sigma | ,sx,sy,sz]

Positions are in the reference (relaxed) configuration; displacements are
measured from it.  Units are one of :data:`UNITS` (``R`` is the case's own
length unit, i.e. the unit its geometry is given in).  Every check is one
sentence (:class:`BeadError`, exit 2) before any mesh is built: a missing
column, a non-numeric or non-finite value (with its line numbers), a sigma
that is not positive, units missing, unknown or stated twice differently;
:func:`screen` drops beads inside the cell or outside the gel, with a count,
and refuses the file if more than :data:`MAX_DROPPED` of them are.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fibrousx.errors import UserError
from fibrousx.results import read_document

#: Length units, in micrometres ("R": the case's unit, no conversion).
UNITS = {"nm": 1e-3, "um": 1.0, "µm": 1.0, "mm": 1e3, "m": 1e6, "R": None}
#: Largest fraction of beads that may be dropped (inside the cell, outside the gel).
MAX_DROPPED = 0.2


class BeadError(UserError):
    """A bead file that cannot be used."""


@dataclass
class Beads:
    """n beads: reference positions ``x`` (n, 3) and displacements ``u``
    (n, 3) in the length unit ``unit``, standard deviations ``sigma`` (n, 3)
    or None, and the file's ``lines`` of each."""

    x: np.ndarray
    u: np.ndarray
    sigma: np.ndarray | None
    lines: np.ndarray
    unit: str
    source: str = ""

    def __len__(self):
        return len(self.x)

    def subset(self, keep):
        return Beads(self.x[keep], self.u[keep], None if self.sigma is None else self.sigma[keep],
                     self.lines[keep], self.unit, self.source)


def factor(unit: str, to: str) -> float:
    """One ``unit`` in ``to``, both physical units (the callers refuse R first)."""
    a, b = UNITS[unit], UNITS[to]
    if a is None or b is None:
        raise ValueError(f"no factor between the units {unit} and {to}")
    return a / b


def _units(path, comments, flag):
    """{"x": unit, "u": unit} from a "# units:" line and/or the --units flag."""
    stated = None
    for line in comments:
        m = re.match(r"#\s*units\s*[:=]\s*(.+)$", line.strip(), re.IGNORECASE)
        if m:
            text = m.group(1).strip()
            parts = dict(re.findall(r"(\w+)\s*=\s*(\S+?)(?:,|\s|$)", text)) if "=" in text else {"x": text, "u": text}
            stated = {"x": parts.get("x"), "u": parts.get("u", parts.get("x"))}
    if flag is not None and stated is not None and {stated["x"], stated["u"]} != {flag}:
        raise BeadError(f"{path}: the file states units {stated['x']} (positions) and {stated['u']} (displacements) "
                        f"but --units says {flag}; give one")
    units = stated or ({"x": flag, "u": flag} if flag is not None else None)
    if units is None or units["x"] is None:
        raise BeadError(f"{path}: no units: add a line '# units: um' (or x=um, u=nm) or give --units")
    for key, unit in units.items():
        if unit not in UNITS:
            raise BeadError(f"{path}: unknown unit {unit!r} for the {'positions' if key == 'x' else 'displacements'}; "
                            f"choose one of {', '.join(UNITS)}")
    if (units["x"] == "R") != (units["u"] == "R"):
        raise BeadError(f"{path}: positions in {units['x']} and displacements in {units['u']}: the case's unit R "
                        "cannot be converted to a physical one; give both in the same kind of unit")
    return units


def read_table(path, required, optional=(), error=BeadError):
    """(comment lines, {column: values}, line numbers) of a CSV with a header
    naming at least the ``required`` columns; every value a finite number
    (one sentence naming the lines otherwise)."""
    path = Path(path)
    text = read_document(path, str, error)
    comments, rows, lines = [], [], []
    for lineno, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=1):
        if row and row[0].lstrip().startswith("#"):
            comments.append(",".join(row))
        elif row and any(cell.strip() for cell in row):
            rows.append([cell.strip() for cell in row])
            lines.append(lineno)
    if not rows:
        raise error(f"{path}: empty file (a header {','.join(required)} and one row per point)")
    header = rows[0]
    missing = [c for c in required if c not in header]
    if missing:
        raise error(f"{path}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                    f"(header has {', '.join(header) or 'nothing'})")
    if len(set(header)) != len(header):
        raise error(f"{path}: a column is named twice in the header {', '.join(header)}")
    columns = [c for c in (*required, *optional) if c in header]
    body, numbers = rows[1:], lines[1:]
    if not body:
        raise error(f"{path}: no rows below the header")
    values = np.full((len(body), len(columns)), np.nan)
    bad = []
    for i, row in enumerate(body):
        try:
            values[i] = [float(row[header.index(c)]) for c in columns]
        except (ValueError, IndexError):
            bad.append(numbers[i])
    bad = sorted(set(bad) | {numbers[i] for i in np.flatnonzero(~np.isfinite(values).all(axis=1))})
    if bad:
        shown = ", ".join(map(str, bad[:10])) + (", …" if len(bad) > 10 else "")
        raise error(f"{path}: {len(bad)} row{'s' if len(bad) > 1 else ''} with a missing, non-numeric, NaN or "
                    f"infinite value, on line{'s' if len(bad) > 1 else ''} {shown}; remove or fix them")
    return comments, {c: values[:, j] for j, c in enumerate(columns)}, np.array(numbers[:len(body)])


def read_points(path, error=BeadError) -> tuple[np.ndarray, str | None]:
    """(points (n, 3) of a CSV with columns x, y, z; their length unit if a
    '# units:' line states one, else None)."""
    comments, cols, _ = read_table(path, ("x", "y", "z"), error=error)
    stated = any(re.match(r"#\s*units\s*[:=]", line.strip(), re.IGNORECASE) for line in comments)
    return np.column_stack([cols["x"], cols["y"], cols["z"]]), _units(path, comments, None)["x"] if stated else None


def _refuse_repeated(path, x, lines):
    """Two beads at one reference position: a row pasted twice (it would
    count twice in the misfit) or two displacements for one bead."""
    _, inverse, counts = np.unique(x, axis=0, return_inverse=True, return_counts=True)
    repeated = np.flatnonzero(counts[inverse.ravel()] > 1)
    if len(repeated):
        shown = ", ".join(map(str, lines[repeated][:10])) + (", …" if len(repeated) > 10 else "")
        raise BeadError(f"{path}: {len(repeated)} beads share a reference position with another (lines {shown}); "
                        "give each bead once")


def read_beads(path, units=None) -> Beads:
    """The beads of ``path`` (see the module docstring), positions and
    displacements in the positions' unit; ``units`` is the --units flag."""
    comments, cols, lines = read_table(path, ("x", "y", "z", "ux", "uy", "uz"), ("sigma", "sx", "sy", "sz"))
    unit = _units(path, comments, units)
    x = np.column_stack([cols[k] for k in ("x", "y", "z")])
    _refuse_repeated(path, x, lines)
    scale = 1.0 if unit["u"] == unit["x"] else factor(unit["u"], unit["x"])
    u = np.column_stack([cols[k] for k in ("ux", "uy", "uz")]) * scale
    per_axis = [k for k in ("sx", "sy", "sz") if k in cols]
    if "sigma" in cols and per_axis:
        raise BeadError(f"{path}: give the uncertainty as sigma or as sx, sy, sz, not both")
    if per_axis and len(per_axis) != 3:
        raise BeadError(f"{path}: columns {', '.join(per_axis)} without the others: give all of sx, sy, sz")
    sigma = None
    if "sigma" in cols or per_axis:
        sigma = (np.repeat(cols["sigma"][:, None], 3, axis=1) if "sigma" in cols
                 else np.column_stack([cols[k] for k in per_axis])) * scale
        bad = lines[~(sigma > 0).all(axis=1)]
        if len(bad):
            raise BeadError(f"{path}: uncertainties must be positive; not on line{'s' if len(bad) > 1 else ''} "
                            f"{', '.join(map(str, bad[:10]))}")
    return Beads(x, u, sigma, lines, unit["x"], str(path))


def to_case_unit(beads: Beads, case_unit: str) -> Beads:
    """``beads`` in the case's length unit ``case_unit`` (one of :data:`UNITS`)."""
    if case_unit not in UNITS:
        raise BeadError(f"--case-units {case_unit!r}: choose one of {', '.join(UNITS)}")
    if (beads.unit == "R") != (case_unit == "R"):
        raise BeadError(f"{beads.source}: beads in {beads.unit} and the case in {case_unit}: one is the case's own "
                        "unit R and the other physical; state both physically, or both as R")
    if beads.unit == case_unit or case_unit == "R":
        return beads
    f = factor(beads.unit, case_unit)
    return Beads(beads.x * f, beads.u * f, None if beads.sigma is None else beads.sigma * f, beads.lines,
                 case_unit, beads.source)


def inside_cell_or_outside_gel(geometry, model_points):
    """(inside the cell, outside the gel) for points in a cell model's
    coordinates (:class:`fibrousx.sampling.SymmetryMap`; its unit)."""
    p = np.asarray(model_points, dtype=float)
    c = np.asarray(geometry.cell_centre, dtype=float)
    L = geometry.L
    if not hasattr(geometry, "a"):  # an imported cell: the tests of its mesh-size field (gel box or ball)
        lo, hi = geometry.gel_box
        outside = np.linalg.norm(p - c, axis=1) > L if geometry.gel == "sphere" else np.any((p < lo) | (p > hi), axis=1)
        return ~geometry.in_gel(p) & ~outside, outside
    q = ((p[:, :-1] - c[:-1]) ** 2).sum(axis=1) / geometry.a**2 + (p[:, -1] - c[-1]) ** 2 / geometry.b**2
    if geometry.ball:
        outside = np.linalg.norm(p, axis=1) > L
    else:
        outside = np.any(np.abs(p) > L, axis=1) | (np.any(p < 0, axis=1) if not geometry.whole else False)
    return q < 1, outside


def screen(beads: Beads, inside, outside, log=None) -> tuple[Beads, dict]:
    """Drop the beads ``inside`` the cell or ``outside`` the gel (boolean
    arrays); refused above :data:`MAX_DROPPED`.  Returns the kept beads and
    the counts."""
    drop = inside | outside
    counts = {"beads": len(beads), "inside_cell": int(inside.sum()), "outside_gel": int((outside & ~inside).sum())}
    if drop.sum() > MAX_DROPPED * len(beads):
        raise BeadError(f"{beads.source}: {counts['inside_cell']} beads lie inside the cell and "
                        f"{counts['outside_gel']} outside the gel, {drop.sum()} of {len(beads)}: more than "
                        f"{MAX_DROPPED:.0%}; are the units and the cell's position right?")
    if drop.any() and log is not None:
        log(f"dropped {counts['inside_cell']} beads inside the cell and {counts['outside_gel']} outside the gel "
            f"(lines {', '.join(map(str, beads.lines[drop][:10]))}{', …' if drop.sum() > 10 else ''})")
    return beads.subset(~drop), counts
