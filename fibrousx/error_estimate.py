"""On request, the discretisation error of a user's own case from one more
solve of its mesh family (issue 11 §4): ``[measures] error_estimate =
"coarser"`` (or ``"finer"``) in the case file.

The other mesh is the member of the case's mesh family
(:func:`fibrousx.gridconvergence.scaled`: h_cell, growth and h_max times
the factor) of factor √2 (coarser) or 1/√2 (finer), so the refinement ratio
is r = √2 exactly.  Two meshes give a difference, not an observed order, so
the order is *assumed*: the formal order p_f of each measure, the one the
verification measured (:data:`FORMAL_ORDER`: P2 displacements converge at 2,
the level sets X_t and X_c at 1, README "Verification"), with Roache's
safety factor for an order the meshes do not verify (3,
:data:`fibrousx.gridconvergence.SAFETY_UNVERIFIED`).  The estimate of the
error of the case's own value φ (mesh h), the other value φ' (mesh r h or
h/r):

    coarser:  |φ − φ*| ≈ 3 |φ' − φ| / (r^p_f − 1),
    finer:    |φ − φ*| ≈ 3 |φ' − φ| r^p_f / (r^p_f − 1)

(Richardson's estimate of the coarse or fine member's error from their
difference).  The headline measures (:func:`headline`): X_t/R, the first
line's X_c/R, and on each profile line the displacement along it (in the
user's length unit, as results.json's profiles) from the cell surface X0
to 3 X0, reported at X0, 1.5 X0, 2 X0 and 3 X0 with one error for the line
(:func:`two_mesh_errors`).  A measure censored on either mesh (beyond the
domain) has no estimate.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fibrousx.errors import UserError
from fibrousx.gridconvergence import SAFETY_UNVERIFIED, scaled
from fibrousx.results import is_censored

#: The directions of the other solve, and their size-field factors.
FACTORS = {"coarser": math.sqrt(2.0), "finer": 1 / math.sqrt(2.0)}
#: The formal orders assumed (measured in tests/test_cells.py: u at 1.86–2.03, X_t at about 1).
FORMAL_ORDER = {"u": 2.0, "X_t": 1.0, "X_c": 1.0}
#: A profile line's span compared, and where its u is reported, in multiples of its start's distance X0.
SPAN = 3.0
MULTIPLES = (1.0, 1.5, 2.0, 3.0)


def other_geometry(geometry, direction: str, error=UserError):
    """The member of ``geometry``'s mesh family the estimate solves on;
    one sentence (``error``) if the geometry refuses it (a coarser h_cell
    too coarse for the cell), before any work."""
    factor = FACTORS[direction]
    try:
        return scaled(geometry, factor)
    except UserError as exc:
        raise error(f"[measures] error_estimate = {direction!r}: the {direction} mesh of the estimate (the size "
                    f"field times {factor:.4g}) is refused: {exc}") from None


def headline(measures: dict, grids=None) -> dict:
    """name → (value, kind, X) of the headline measures of a run's
    ``measures`` (:func:`fibrousx.run.measure`); kind is the key of
    :data:`FORMAL_ORDER`.  A profile line's u is sampled at ``grids[name]``
    (the other run's points, so that both are compared at the same X), else
    from its start X0 to 3 X0 (:data:`SPAN`); X is None for a scalar."""
    out = {}
    for key in ("X_t_over_R", "X_c_over_R"):
        if measures.get(key) is not None:
            out[key] = (measures[key], key[:3], None)
    for key, profile in measures.items():
        if key.startswith("profile_"):
            X, u = np.asarray(profile["X_over_R"]), np.asarray(profile["u"])
            name = f"u_{key[len('profile_'):]}"
            grid = grids[name] if grids else X[0] * np.linspace(1.0, SPAN, 81)
            grid = grid[grid <= X[-1]]
            out[name] = (np.interp(grid, X, u), "u", grid)
    return out


def two_mesh_errors(own: dict, other: dict, direction: str) -> dict:
    """The record per headline measure (:func:`headline` of the case's run
    and of the other mesh's at the same points): the ratio, the assumed
    order and safety factor, both values (a profile's at X0 ×
    :data:`MULTIPLES`) and the estimated error of the case's own value
    (module docstring).  A profile's error is one for the line, from the
    largest difference of the two profiles over X0 ≤ X ≤ 3 X0: at a single
    point the two meshes' errors can be equal by chance (measured: u at
    2R on the equator of a shell differed by 1.8e-6 while each mesh was
    3.3e-4 off)."""
    if direction not in FACTORS:
        raise ValueError(f"error_estimate must be one of {', '.join(FACTORS)}, not {direction!r}")
    r = max(FACTORS[direction], 1 / FACTORS[direction])
    gain = 1.0 if direction == "coarser" else None
    out = {}
    for name, (value, kind, X) in own.items():
        p = FORMAL_ORDER[kind]
        there = other.get(name, (None,))[0]
        record: dict[str, Any] = {"ratio": r, "order_assumed": p, "safety_factor": SAFETY_UNVERIFIED}
        if X is not None:
            at = [k * X[0] for k in MULTIPLES if k * X[0] <= X[-1]]
            record.update(X_over_R=at, value=np.interp(at, X, value).tolist(),
                          other_mesh_value=None if there is None else np.interp(at, X[:len(there)], there).tolist())
        else:
            record.update(value=value, other_mesh_value=there)
        if there is None or is_censored(value) or is_censored(there) or (X is not None and len(there) < 2):
            record.update(error=None, note="censored (beyond the domain) or missing on one mesh: no estimate")
        else:
            if X is None:
                difference = abs(there - value)
            else:  # the other mesh's line may end sooner
                difference = float(np.max(np.abs(np.asarray(there) - value[: len(there)])))
            record["error"] = SAFETY_UNVERIFIED * difference * (gain or r**p) / (r**p - 1)
            if X is not None:
                record["max_difference"] = difference
        out[name] = record
    return out


def estimate(case, problem, measures: dict, measure) -> dict:
    """Solve ``case`` once more on the other member of its mesh family
    (``case.error_estimate``), measure it with ``measure(case, problem)``
    (:func:`fibrousx.run.measure`) and return results.json's
    ``error_estimate``: the method, the other mesh's size and dofs, and
    :func:`two_mesh_errors` of the headline measures.  If the other
    solve's load stepping fails, the case's own results stand and the
    estimate says why it has no numbers."""
    from fibrousx.problem import CellProblem
    from fibrousx.solver import ConvergenceError

    factor = FACTORS[case.error_estimate]
    geometry = other_geometry(case.geometry, case.error_estimate)
    method = (f"one {case.error_estimate} solve of the case's mesh family (size field x {factor:.4g}); "
              "two meshes give no observed order, so each measure's formal order is assumed, with "
              f"safety factor {SAFETY_UNVERIFIED:g}")
    size = {"h_cell": geometry.h_cell, "growth": geometry.growth, "h_max": geometry.h_max}
    out: dict[str, Any] = {"method": method, "other_mesh": size}
    own = headline(measures)
    other = CellProblem(geometry, case.material, case.contraction, degree=case.degree, boundaries=case.boundaries,
                        comm=problem.mesh.mesh.comm, petsc_options=case.petsc_options)
    out["other_mesh"]["dofs"] = other.dofs()
    try:
        other.solve(nested=case.nested, **case.stepping)
        other_measures = measure(case, other)
    except (ConvergenceError, ValueError) as exc:  # collective (the solve; the measures' point searches)
        return {**out, "measures": None, "error": f"the {case.error_estimate} mesh's solve or measures failed: {exc}"}
    finally:
        other.solver.destroy()
    return {**out, "measures": two_mesh_errors(own, headline(other_measures, {k: v[2] for k, v in own.items()}),
                                               case.error_estimate)}
