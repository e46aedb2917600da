"""The boundary conditions of a model (NOTES 9), from its geometry's
:class:`~fibrousx.geometry.base.Boundary` records: ``fixed`` (u = 0),
``roller`` (zero normal displacement, zero tangential traction: the paper's
"symmetry (or periodic)"), ``free`` (traction-free)."""

from __future__ import annotations

from fibrousx import validation
from fibrousx.errors import UserError
from fibrousx.geometry.base import BOUNDARY_KINDS


class BoundaryError(UserError):
    """A boundary condition that does not apply to the geometry."""


def boundary_conditions(geometry, boundaries: dict) -> dict:
    """All boundary kinds of a model (NOTES 9): the geometry's defaults, then
    ``boundaries`` (name → "fixed" | "roller" | "free"), checked; the axis and
    symmetry planes are rollers whatever is asked."""
    records = {b.name: b for b in geometry.boundaries if b.default is not None}
    for name, kind in (boundaries or {}).items():
        if name not in records:
            raise BoundaryError(f"unknown boundary {name!r} for {type(geometry).__name__}; "
                                f"its boundaries are {', '.join(sorted(records))}")
        if records[name].imposed:
            raise BoundaryError(f"boundary {name!r} is a symmetry axis/plane; its condition is fixed")
        validation.check("boundary", name, kind, str, choices=BOUNDARY_KINDS, error=BoundaryError)
        if kind == "roller" and records[name].normal is None:
            raise BoundaryError(f"boundary {name!r} is curved: a roller is supported on plane boundaries only")
    return {name: b.default for name, b in records.items()} | (boundaries or {})
