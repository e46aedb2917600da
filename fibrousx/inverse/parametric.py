"""The parametric inversion: the contraction (ε_a, ε_b), optional material
parameters and the stage drift that best explain measured bead
displacements, by Gauss–Newton / trust-region least squares
(``scipy.optimize.least_squares``, method "trf") with the Jacobian of
:meth:`fibrousx.inverse.model.BeadModel.jacobian` (one tangent-linear solve
per PDE parameter).

The misfit is Σ_k |(u_model(x_k) + t + ω × x_k − d_k) / σ_k|² with the beads'
standard deviations σ_k if the file gives them, else σ = 1 (the case's
length unit).  Standard errors are the square roots of the diagonal of the
Gauss–Newton covariance s² (JᵀJ)⁻¹ (:func:`fibrousx.fit.covariance`), with
s² = 1 when σ is given (then χ²/dof tells whether the σ are right) and
s² = SSR/(N − p) otherwise.  A parameter is reported as not identified,
with no value's error, if it lies in a direction of JᵀJ whose singular
value (of J with unit columns) is below :data:`RCOND` of the largest, or if
its standard error exceeds :data:`MAX_RELATIVE_ERROR` of its scale: its
magnitude for the contraction strains and material parameters, the largest
measured bead displacement for the drift t, that over the largest bead
distance for the rotation ω.  The cell's contractility at the estimate
comes with its standard error (:func:`contractility_estimate`), in the
force unit of the case's modulus and length (the modulus is the user's:
the beads do not tell it).
"""

from __future__ import annotations

import numpy as np

from fibrousx.fit import BOUNDS, covariance
from fibrousx.inverse.model import DRIFT, ROTATION, STRAINS
from fibrousx.loading import Contraction

#: Singular values below this fraction of the largest are directions the data do not see.
RCOND = 1e-8
#: A standard error above this fraction of the parameter's scale means "not identified".
MAX_RELATIVE_ERROR = 1.0
#: Relative step of the contractility's derivative along the sensitivities.
TANGENT_STEP = 1e-6


def bounds(names):
    """Lower and upper bounds: contraction strains in (−1, 1), material
    parameters as :data:`fibrousx.fit.BOUNDS`, drift free."""
    box = {**{k: (-0.95, 0.95) for k in STRAINS}, **BOUNDS}
    lo, hi = zip(*(box.get(k, (-np.inf, np.inf)) for k in names))
    return np.array(lo), np.array(hi)


def scales(names, values, beads):
    """The scale each parameter's standard error is compared with (module docstring)."""
    top = float(np.abs(beads.u).max()) or 1.0
    reach = float(np.linalg.norm(beads.x, axis=1).max()) or 1.0
    return np.array([top if k in DRIFT else top / reach if k in ROTATION else abs(v) for k, v in zip(names, values)])


def identifiability(J, s2, names, values, scale):
    """(standard errors, correlation, identified flags, singular values of J
    with unit columns) at the estimate."""
    D = np.linalg.norm(J, axis=0)
    singular = np.linalg.svd(J / np.where(D > 0, D, 1.0), compute_uv=False)
    cov = covariance(J, s2, rcond=RCOND)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    identified = np.isfinite(se) & (se <= MAX_RELATIVE_ERROR * scale)
    d = np.where(np.isfinite(se) & (se > 0), se, np.nan)
    with np.errstate(invalid="ignore"):
        corr = cov / np.outer(d, d)
    return se, corr, identified, singular


def contraction_errors(eps_a, eps_b, cov2):
    """Volume contraction c and polarisation β of (ε_a, ε_b) (Sec. 3.2) and
    their standard errors by the linearised propagation of the 2×2
    covariance ``cov2``."""
    def derived(a, b):
        c = Contraction(a, b)
        return np.array([c.volume_contraction, c.beta])

    h = 1e-7
    grad = np.column_stack([(derived(eps_a + h, eps_b) - derived(eps_a - h, eps_b)) / (2 * h),
                            (derived(eps_a, eps_b + h) - derived(eps_a, eps_b - h)) / (2 * h)])
    value = derived(eps_a, eps_b)
    err = np.sqrt(np.maximum(np.diag(grad @ cov2 @ grad.T), 0.0))
    return {"volume_contraction": float(value[0]), "volume_contraction_std_error": float(err[0]),
            "beta": float(value[1]), "beta_std_error": float(err[1])}


def contractility_estimate(model, values, cov, identified) -> dict:
    """The contractility C (:func:`fibrousx.tractions.contractility`, in the
    case's force unit: its modulus × length²) at the estimate ``values`` and
    its standard error √(gᵀ Σ g), the parameters' covariance Σ propagated
    through g = dC/dp.  g from the sensitivities w = ∂u/∂p at the estimate:
    C at the tangent states u ± h w (a material parameter moved by ± h too),
    central differences, error O(h²), residual assemblies only (no solve
    beyond the sensitivities); the drift moves no force (g = 0).  The error
    is not given if a parameter that moves C is not identified."""
    from fibrousx.stress import update_constants
    from fibrousx.tractions import contractility, nodal_forces

    problem = model.problem
    model.solve(values)
    w = model.sensitivities()
    p = model.split(values)
    u = problem.u.x.array.copy()
    value = contractility(*nodal_forces(problem))
    g = np.zeros(len(values))
    try:
        for j, name in enumerate(model.names):
            if name not in w:
                continue
            h = TANGENT_STEP * max(abs(p[name]), 1.0)
            side = []
            for step in (h, -h):
                problem.u.x.array[:] = u + step * w[name]
                if name in model.material_names:
                    update_constants(problem.constants, model.material({**p, name: p[name] + step}))
                side.append(contractility(*nodal_forces(problem)))
            g[j] = (side[0] - side[1]) / (2 * h)
    finally:
        problem.u.x.array[:] = u
        if model.material_names:
            update_constants(problem.constants, model.material(p))
    out = {"value": value, "gradient": dict(zip(model.names, g.tolist()))}
    moves = g != 0.0
    if np.all(np.asarray(identified)[moves]):
        out["std_error"] = float(np.sqrt(max(g[moves] @ cov[np.ix_(moves, moves)] @ g[moves], 0.0)))
    else:
        out["std_error"] = None
        out["note"] = "no standard error: a parameter that moves the contractility is not identified"
    return out


def fit(model, beads, x0=None, max_nfev=40, log=None) -> dict:
    """Fit ``model``'s parameters to ``beads`` (in the case's unit); returns
    the estimates, uncertainties, identifiability, misfit history and the
    per-bead residuals."""
    from scipy.optimize import least_squares

    weight = 1.0 / beads.sigma if beads.sigma is not None else np.ones_like(beads.u)
    names = model.names
    history = []

    def residual(x):
        r = ((model.displacements(x) - beads.u) * weight).ravel()
        history.append({"misfit": float(r @ r), "parameters": dict(zip(names, map(float, x)))})
        if log:
            log(f"misfit {r @ r:.6g} at " + ", ".join(f"{k} = {v:.6g}" for k, v in zip(names, x)))
        return r

    def jacobian(x):
        return (model.jacobian(x) * weight[:, :, None]).reshape(-1, len(names))

    lo, hi = bounds(names)
    start = np.clip(model.initial() if x0 is None else np.asarray(x0, dtype=float), lo + 1e-9, hi - 1e-9)
    sol = least_squares(residual, start, jac=jacobian, bounds=(lo, hi), method="trf", x_scale="jac",
                        ftol=1e-10, xtol=1e-10, gtol=1e-10, max_nfev=max_nfev)
    n_data, n_par = sol.fun.size, len(names)
    chi2 = float(sol.fun @ sol.fun)
    s2 = 1.0 if beads.sigma is not None else chi2 / max(n_data - n_par, 1)
    se, corr, identified, singular = identifiability(sol.jac, s2, names, sol.x, scales(names, sol.x, beads))
    estimates: dict[str, dict] = {}
    for k, v, e, ok in zip(names, sol.x, se, identified):
        estimates[k] = {"value": float(v), "std_error": float(e), "identified": bool(ok)} if ok else \
            {"value": None, "std_error": None, "identified": False,
             "note": f"not identified (best-fit value {v:.6g}, standard error {e:.3g}): the data do not determine it"}
    out = {"parameters": list(names), "estimates": estimates,
           "correlation": {a: {b: (None if not np.isfinite(corr[i, j]) else float(corr[i, j]))
                               for j, b in enumerate(names)} for i, a in enumerate(names)},
           "singular_values": singular.tolist(), "rcond": RCOND, "max_relative_error": MAX_RELATIVE_ERROR,
           "chi2": chi2, "dof": n_data - n_par, "residual_variance": s2,
           "sigma_given": beads.sigma is not None,
           "rms_residual": float(np.sqrt(np.mean(((model.displacements(sol.x) - beads.u) ** 2).sum(axis=1)))),
           "success": bool(sol.success), "message": str(sol.message), "evaluations": int(sol.nfev),
           "jacobian_evaluations": int(sol.njev), "misfit_history": history}
    cov = covariance(sol.jac, s2, rcond=RCOND)
    if all(estimates[k]["identified"] for k in STRAINS):
        i, j = names.index("epsilon_a"), names.index("epsilon_b")
        out["derived"] = contraction_errors(sol.x[i], sol.x[j], cov[np.ix_([i, j], [i, j])])
    out["contractility"] = contractility_estimate(model, sol.x, cov, identified)
    fitted = model.displacements(sol.x)
    out["beads"] = {"line": beads.lines.tolist(), "x": beads.x.tolist(), "measured": beads.u.tolist(),
                    "fitted": fitted.tolist(), "residual": (fitted - beads.u).tolist()}
    out["x"] = sol.x
    return out
