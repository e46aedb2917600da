"""The regularisation weight α of the field control (:mod:`.field`), by a
warm-started continuation from large α to small.

- Per-bead uncertainties given: the discrepancy principle, the α at which
  χ² = Σ_k |r_k/σ_k|² = τ N (N the number of displacement components,
  τ = :func:`discrepancy_factor`): α falls by :data:`STEP` until χ² ≤ τ N, then secant
  steps in (log α, log χ²) between the bracketing weights until χ² is within
  :data:`DISCREPANCY_TOLERANCE` of τ N (at most :data:`REFINEMENTS`).  If
  χ² stops falling above τ N (the model cannot fit to the noise level:
  misspecification, discretisation error among it), the continuation stops
  rather than run all :data:`MAX_WEIGHTS`, as soon as (after at least
  :data:`MIN_LCURVE_POINTS` weights, the L-curve's need) the decrease of χ²
  from one weight to the next has slowed so that it will not reach τ N:
  the limit of χ² as α → 0 extrapolated from the last three weights
  (Aitken's Δ², exact for χ² − χ²₀ ∝ α^p along the geometric weights) lies
  above τ N, or χ² did not fall at the last weight; the choice is then the
  L-curve's, reported so.
- Otherwise the L-curve: α falls by :data:`STEP` until χ² changes by less
  than :data:`PLATEAU` per step (at least :data:`MIN_LCURVE_POINTS`
  weights), and the choice is the point of largest curvature of
  (log χ², log ∫_Γ|∇_Γ m|²) as a curve in log α (Hansen's corner).
- A weight the user fixes: that one alone.

The path is a list of entries {"alpha", "chi2", "regularisation"
(∫_Γ |∇_Γ m|² dΓ, units of R²), ...}; :func:`next_weight` is a function of
the path alone, so that a continuation resumes where it stopped.
"""

from __future__ import annotations

import numpy as np


def discrepancy_factor(n) -> float:
    """The discrepancy principle's factor τ for ``n`` data, χ² = τ N at the
    chosen α: τ = 1 + 2√(2/N), the upper 2σ point of χ²_N / N (mean 1,
    variance 2/N).  The principle needs τ > 1 (Morozov 1966; Engl, Hanke
    and Neubauer, Regularization of Inverse Problems, 1996, Sec. 4.3, where
    the choice ‖r‖ ≤ τδ with τ > 1 is what makes the regularised solution
    converge as the noise vanishes; their τ bounds the norm, ours the
    squared norm χ², so theirs is √τ here): at τ = 1 a draw whose χ²/N lies above 1
    (one in two) cannot be fitted to its own level, and every noisy row of
    the README's table fell back to the L-curve at χ²/N 1.006–1.036 of the
    draw; a factor within the draw's 2σ band reaches the target for about
    97.7 % of draws (Vogel, Computational Methods for Inverse Problems,
    2002, Sec. 7.3, on the discrepancy principle's slight over-smoothing
    for τ > 1)."""
    return 1.0 + 2.0 * np.sqrt(2.0 / n)

#: Relative distance of χ² from τ N at which the discrepancy search stops.
DISCREPANCY_TOLERANCE = 0.02
#: Secant steps of the discrepancy search after the bracket.
REFINEMENTS = 3
#: The continuation's factor from one weight to the next.
STEP = 10**-0.5
#: Most weights of one continuation.
MAX_WEIGHTS = 12
#: The L-curve's continuation stops when χ² falls by less than this per step …
PLATEAU = 0.02
#: … after at least this many weights.
MIN_LCURVE_POINTS = 5


def first_weight(data, unit_regularisation):
    """α₀: the weight at which the regularisation of a unit affine strain
    (``unit_regularisation``, ½∫_Γ|∇_Γ G|²) equals the data term ``data``
    (½χ² at the start): large enough that α₀ over-smooths."""
    return float(data / unit_regularisation) if unit_regularisation > 0 else 1.0


def curvature(path):
    """(α ascending, signed curvature of (log χ², log reg) in log α; positive
    at the L's corner) of the path's entries."""
    e = sorted(path, key=lambda entry: entry["alpha"])
    t = np.log([entry["alpha"] for entry in e])
    x = np.log([max(entry["chi2"], 1e-300) for entry in e])
    y = np.log([max(entry["regularisation"], 1e-300) for entry in e])
    if len(e) < 3:
        return t, np.zeros(len(e))
    dx, dy = np.gradient(x, t), np.gradient(y, t)
    ddx, ddy = np.gradient(dx, t), np.gradient(dy, t)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = (dx * ddy - ddx * dy) / (dx**2 + dy**2) ** 1.5
    return t, np.nan_to_num(k, nan=-np.inf)


def _bracket(path, target):
    above = [e for e in path if e["chi2"] > target]
    below = [e for e in path if e["chi2"] <= target]
    return (min(above, key=lambda e: e["alpha"]) if above else None,
            max(below, key=lambda e: e["alpha"]) if below else None)


def _closest(path, target):
    return min(path, key=lambda e: abs(np.log(e["chi2"] / target)))


def _smallest_chi2(path, k):
    """χ² at the ``k`` smallest weights of the path, smallest α last."""
    return [e["chi2"] for e in sorted(path, key=lambda e: e["alpha"])[:k]][::-1]


def stalled(path):
    """Whether χ² has levelled off (the L-curve's end): at least
    :data:`MIN_LCURVE_POINTS` weights, and χ² at the smallest α within
    :data:`PLATEAU` of χ² at the next smallest."""
    if len(path) < MIN_LCURVE_POINTS:
        return False
    before, last = _smallest_chi2(path, 2)
    return abs(before - last) < PLATEAU * before


def limit_chi2(path):
    """χ² as α → 0 extrapolated from the three smallest weights of the path
    (Aitken's Δ²), or None while χ² falls no slower from one weight to the
    next (no limit in sight); χ² itself if it did not fall at the last weight."""
    c1, c2, c3 = _smallest_chi2(path, 3)
    d1, d2 = c1 - c2, c2 - c3
    if d2 <= 0:
        return c3
    if d2 >= d1:
        return None
    rho = d2 / d1
    return c3 - d2 * rho / (1 - rho)


def unreachable(path, target):
    """Whether the continuation should give up on χ² = ``target``: at least
    :data:`MIN_LCURVE_POINTS` weights, none at or below it, and
    :func:`limit_chi2` above it."""
    if len(path) < MIN_LCURVE_POINTS or any(e["chi2"] <= target for e in path):
        return False
    limit = limit_chi2(path)
    return limit is not None and limit > target


def next_weight(path, alpha0, target=None, fixed=None):
    """The next α of the continuation, or None when it is done (module docstring)."""
    if fixed is not None:
        return None if path else float(fixed)
    if not path:
        return float(alpha0)
    if len(path) >= MAX_WEIGHTS:
        return None
    smallest = min(path, key=lambda e: e["alpha"])
    if target is None:
        return None if stalled(path) else smallest["alpha"] * STEP
    above, below = _bracket(path, target)
    if below is None:
        return None if unreachable(path, target) else smallest["alpha"] * STEP
    if above is None:
        return max(e["alpha"] for e in path) / STEP
    if abs(_closest(path, target)["chi2"] / target - 1) <= DISCREPANCY_TOLERANCE:
        return None
    if sum(1 for e in path if e.get("refinement")) >= REFINEMENTS:
        return None
    a = (np.log(above["alpha"]), np.log(above["chi2"]))
    b = (np.log(below["alpha"]), np.log(below["chi2"]))
    s = (np.log(target) - b[1]) / (a[1] - b[1]) if a[1] != b[1] else 0.5
    return float(np.exp(b[0] + min(max(s, 0.1), 0.9) * (a[0] - b[0])))


def is_refinement(path, target):
    """Whether the next weight of the discrepancy search is a secant step (bracketed)."""
    return target is not None and all(_bracket(path, target))


def choose(path, target=None, fixed=None, tau=1.0):
    """(index into ``path`` of the chosen α, the criterion in words; ``tau``
    the discrepancy factor of ``target`` = τ N)."""
    if fixed is not None:
        return 0, f"given (--alpha {fixed:g})"
    if target is not None:
        above, below = _bracket(path, target)
        if below is not None:
            best = _closest(path, target)
            return path.index(best), (f"discrepancy principle: χ² = τ N with τ = {tau:.4g}, N = "
                                      f"{target / tau:.0f} (χ² = {best['chi2']:.4g} at the chosen α)")
    t, k = curvature(path)
    order = sorted(range(len(path)), key=lambda i: path[i]["alpha"])
    inner = range(1, len(order) - 1) if len(order) >= 3 else range(len(order))
    best = order[max(inner, key=lambda i: k[i])]
    why = "L-curve: largest curvature of (log χ², log ∫|∇_Γ m|²)"
    if target is not None:
        stop = (f"the limit of χ² as α → 0 extrapolated from the last three weights, "
                f"{limit_chi2(path):.4g}, lies above τ N" if unreachable(path, target)
                else f"the continuation's {MAX_WEIGHTS} weights were used")
        why += (f" (the discrepancy principle's χ² = τ N = {target:.4g} was not reached: smallest χ² "
                f"{min(e['chi2'] for e in path):.4g}; the model does not fit to the noise level; the "
                f"continuation stopped after {len(path)} weights: {stop})")
    return best, why
