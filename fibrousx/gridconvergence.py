"""Discretisation error bars: one mesh family, three meshes, the observed
order, the Richardson extrapolate and the grid convergence index (GCI).

**The family.**  A geometry's size field is h(d) = min(h_cell + g d, h_max)
at distance d from the cell (:meth:`fibrousx.geometry.base.Geometry.size`).
A family member of factor s has the size field s·h at every point:

    s h(d) = min(s h_cell + (s g) d, s h_max),

so h_cell and h_max scale by s and so does the growth g: g = dh/dd is a
length per length (dimensionless), and keeping it while h_cell shrinks
would change the *shape* of the size field, not only its scale (the
studies' quick meshes, h_cell twice the full one with another growth, are
not in the full meshes' family; a quick run estimates its error bars on the
family of its own quick mesh, :func:`scaled_case`).  The refinement ratio
of two members is the ratio of their factors, r = s_coarse / s_fine,
exactly and everywhere (no representative size from element counts is
needed).

**Every member resolves the geometry.**  Coarsening stops at the domain's
thinnest extent (:func:`thinnest`: the smallest of the lengths that set
its size, a gel's thickness H, a matrix's L): a member whose largest
element s·h_max exceeds it has fewer than one element across the domain
there (Fig. 6's quick substrate pair had h_max 4 in a gel 2 thick) and is
refused (:func:`scaled_case`), so a study's mesh keeps h_max ≤ thinnest/2
for the factors 1, √2, 2.  Near the cell h_cell is bounded by the
geometry's own check (h_cell ≤ half the cell's or patch's smallest length).

**The estimate** (Roache's GCI as Celik et al., J. Fluids Eng. 130, 078001,
2008, set it out): values φ1, φ2, φ3 on the fine, medium and coarse mesh,
ratios r21 = s2/s1, r32 = s3/s2 (not necessarily equal), ε21 = φ2 − φ1,
ε32 = φ3 − φ2.  The observed order p solves (their Eq. 3, by fixed-point
iteration)

    p = |ln|ε32/ε21| + q(p)| / ln r21,   q(p) = ln((r21^p − s)/(r32^p − s)),
    s = sign(ε32/ε21);

the extrapolate is φ_ext = (r21^p φ1 − φ2)/(r21^p − 1) and the error of φ1
GCI21 = 1.25 |ε21| / (r21^p − 1) (safety factor 1.25 for three meshes; here
absolute, in φ's unit, Celik's relative one times |φ1|).

The sequence is *not in the asymptotic range*, and said so in the record,
when the convergence is oscillatory (ε32/ε21 < 0), divergent (no p > 0
fits: ε32/ε21 ≤ ln r32/ln r21, the limit of the right-hand side as p → 0),
or p lies outside the stated band.  Then there is no extrapolate and the
error is Roache's rule for an order the meshes do not verify: the formal
(theoretical) order p_f with safety factor 3, here on the larger of the two
differences, 3 max(|ε21|, |ε32|) / (r21^p_f − 1); p_f defaults to the
band's lower end.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from fibrousx.results import is_censored

#: Safety factors: three meshes with an order in the band (Roache, Celik et al.);
#: an order the meshes do not verify.
SAFETY = 1.25
SAFETY_UNVERIFIED = 3.0
#: The observed orders accepted as asymptotic unless a caller states its own.
BAND = (0.5, 3.0)
#: The mesh family's factors unless a caller gives its own: h, √2 h, 2 h.
#: r = √2 is the smallest ratio above the 1.3 Celik et al. ask for that keeps
#: the coarsest member of the studies' quick family (h_cell = 0.2R at the
#: cell) resolving the cell; in 2D (r, z) the coarser members cost about 1/2
#: and 1/4 of the finest, so a family costs about 1.75 runs of the finest.
FACTORS = (1.0, math.sqrt(2.0), 2.0)
#: Level-set measures (README "Why these orders"): formal order 1 for all.
#: X_t, a level set of the largest stretch (a gradient that jumps between
#: elements): observed orders in [0.5, 2] called asymptotic.  X_c and the
#: decay ranges, level sets of the (P2) displacement, read between profile
#: samples and with the patch edge's singularity: orders in [0.5, 3].
LEVEL_SET_FORMAL = 1.0
STRETCH_LEVEL_SET_BAND = (0.5, 2.0)
DISPLACEMENT_LEVEL_SET_BAND = (0.5, 3.0)


@dataclass(frozen=True)
class GridConvergence:
    """The grid-convergence record of one headline number: ``value`` on the
    finest mesh, ``order`` p observed (nan where undefined), ``error`` the
    estimate of |value − exact| (GCI, absolute), ``extrapolated`` the
    Richardson value (nan unless ``asymptotic``), ``reason`` why not
    (empty if asymptotic); the ``values`` fine to coarse, the ``ratios``
    (r21, r32), the ``band`` of orders accepted and the ``formal`` order
    Roache's error of a sequence not in the asymptotic range uses.  ``bound``
    is ">" when the measure is censored (known only to exceed ``value``) on
    some mesh, ``censored_on`` which (1 = finest)."""

    value: float
    order: float
    error: float
    asymptotic: bool
    reason: str
    extrapolated: float = math.nan
    values: tuple[float, ...] = ()
    ratios: tuple[float, ...] = ()
    band: tuple[float, ...] = BAND
    formal: float = math.nan
    bound: str | None = None
    censored_on: tuple[int, ...] = ()

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def scaled(geometry, factor: float):
    """The member of ``geometry``'s mesh family of size field factor × h(d)
    (h_cell, growth and h_max all times ``factor``; module docstring)."""
    return dataclasses.replace(geometry, h_cell=factor * geometry.h_cell, growth=factor * geometry.growth,
                               h_max=factor * geometry.h_max)


def thinnest(geometry) -> float:
    """The domain's thinnest extent: the smallest of the lengths that set its
    size (``EXTENT``; a gel's thickness H, a matrix's L)."""
    return min(getattr(geometry, k) for k in geometry.EXTENT)


def scaled_case(case: dict, factor: float) -> dict:
    """A case dict's member of its mesh family of size field factor × h(d)
    (its geometry's h_cell, growth and h_max, the geometry's default h_max
    where the dict leaves it out, all times ``factor``); a CaseError if the
    member's h_max exceeds the domain's :func:`thinnest` extent (module
    docstring)."""
    from fibrousx.case import Case, CaseError

    geometry = scaled(Case.from_dict(case).geometry, factor)
    if geometry.h_max > thinnest(geometry):
        extent = min(geometry.EXTENT, key=lambda k: getattr(geometry, k))
        raise CaseError(f"{case.get('name', 'case')}: its mesh family's member of size × {factor:.3g} has "
                         f"h_max = {geometry.h_max:.3g} > {extent} = {thinnest(geometry):.3g}, coarser than the "
                         f"domain is thick; give the study's mesh h_max <= {thinnest(geometry) / factor:.3g}")
    return {**case, "geometry": {**case["geometry"], "h_cell": geometry.h_cell, "growth": geometry.growth,
                                 "h_max": geometry.h_max}}


def observed_order(values, ratios, tol=1e-12, max_iterations=200):
    """(p, reason): the observed order of φ1, φ2, φ3 (fine to coarse) at
    ratios (r21, r32) by Celik et al.'s fixed-point iteration, and why the
    sequence has none ("" if it has one; then p > 0)."""
    phi1, phi2, phi3 = values
    r21, r32 = ratios
    e21, e32 = phi2 - phi1, phi3 - phi2
    if e21 == 0 or e32 == 0:
        return math.nan, f"no order: equal values on two meshes (ε21 = {e21:g}, ε32 = {e32:g})"
    ratio = e32 / e21
    s = math.copysign(1.0, ratio)
    if s > 0 and ratio <= math.log(r32) / math.log(r21):
        return math.nan, (f"divergent: the differences do not shrink under refinement (ε32/ε21 = {ratio:.3g}: "
                          "no positive order fits)")
    p = max(abs(math.log(abs(ratio))) / math.log(r21), 0.1)  # Celik's start, kept off p = 0 (r^0 − 1 = 0)
    for _ in range(max_iterations):
        q = math.log((r21**p - s) / (r32**p - s))
        new = abs(math.log(abs(ratio)) + q) / math.log(r21)
        if abs(new - p) <= tol * max(1.0, p):
            p = new
            break
        p = new
    else:
        return math.nan, f"no order: the fixed-point iteration did not converge in {max_iterations} steps"
    if s < 0:
        return p, f"oscillatory convergence: ε32/ε21 = {ratio:.3g} < 0"
    return p, ""


def _number(value) -> float:
    """A member's value as a float, NaN where it has none (None)."""
    return math.nan if value is None else float(value)


def estimate(values, ratios, band=BAND, formal=None) -> GridConvergence:
    """The grid-convergence record of φ1, φ2, φ3 (fine to coarse) on meshes
    of ratios (r21, r32) > 1; ``formal``: the order the discretisation
    should have, for the error of a sequence not in the asymptotic range
    (default the band's lower end; module docstring).  A member without a
    value (NaN, or None: a measure undefined there) leaves the record
    without an error bar (NaN), saying which."""
    phi1, phi2, phi3 = (_number(v) for v in values)
    r21, r32 = (float(r) for r in ratios)
    if not (r21 > 1 and r32 > 1):
        raise ValueError(f"refinement ratios must exceed 1 (fine to coarse), got r21 = {r21:g}, r32 = {r32:g}")
    lo, hi = band
    formal = formal or lo
    common: dict[str, Any] = {"values": (phi1, phi2, phi3), "ratios": (r21, r32), "band": (lo, hi),
                              "formal": formal}
    missing = [i + 1 for i, v in enumerate((phi1, phi2, phi3)) if not math.isfinite(v)]
    if missing:
        return GridConvergence(phi1, math.nan, math.nan, False, f"no value on mesh{'es' if len(missing) > 1 else ''} "
                               f"{', '.join(map(str, missing))} (1 = finest): no error bar", **common)
    e21, e32 = phi2 - phi1, phi3 - phi2
    if e21 == 0 and e32 == 0:
        return GridConvergence(phi1, math.nan, 0.0, False, "not in the asymptotic range: equal values on three "
                               "meshes (no order)", **common)
    p, reason = observed_order((phi1, phi2, phi3), (r21, r32))
    if not reason and not lo <= p <= hi:
        reason = f"observed order {p:.3g} outside [{lo:g}, {hi:g}]"
    if reason:
        error = SAFETY_UNVERIFIED * max(abs(e21), abs(e32)) / (r21**formal - 1)
        return GridConvergence(phi1, p, error, False, f"not in the asymptotic range: {reason}", **common)
    rp = r21**p
    return GridConvergence(phi1, p, SAFETY * abs(e21) / (rp - 1), True, "", (rp * phi1 - phi2) / (rp - 1), **common)


def censored_record(values, ratios, band=BAND) -> GridConvergence:
    """The record of a measure censored on at least one mesh (``{"bound":
    ">", "value": X}``): the finest mesh's value or bound, no order and no
    error bar."""
    bounds = [i + 1 for i, v in enumerate(values) if is_censored(v)]
    plain = [v["value"] if is_censored(v) else _number(v) for v in values]
    meshes = f"mesh{'es' if len(bounds) > 1 else ''} {', '.join(map(str, bounds))}"
    return GridConvergence(plain[0], math.nan, math.nan, False,
                           f"censored (a bound: the level lies past the boundary) on {meshes} (1 = finest)",
                           values=tuple(plain), ratios=tuple(ratios), band=tuple(band), bound=">",
                           censored_on=tuple(bounds))


def on_mesh_family(run_case, geometry, factors=FACTORS, band=BAND, formal=None) -> dict:
    """Run ``run_case(member)`` on the three members of ``geometry``'s mesh
    family of the given size-field ``factors`` (any order; the smallest is
    the finest) and estimate each number it returns: ``run_case`` returns a
    mapping name → value (a float, or a censored ``{"bound", "value"}``);
    ``band`` (lo, hi) and ``formal`` (the formal order) are one for all
    numbers, or mappings from their names (:func:`estimate`'s defaults for
    names left out).  Returns name → :class:`GridConvergence`."""
    factors = family(factors)
    return records([run_case(scaled(geometry, f)) for f in factors], factors, band, formal)


def family(factors) -> list[float]:
    """The size-field factors of a mesh family, finest first; three distinct
    positive ones or a ValueError."""
    factors = sorted(float(f) for f in factors)
    if len(factors) != 3 or factors[0] <= 0 or len(set(factors)) != 3:
        raise ValueError(f"a mesh family needs three distinct positive factors, got {factors}")
    return factors


def records(results, factors, band=BAND, formal=None) -> dict:
    """name → :class:`GridConvergence` of the mappings ``results`` (name →
    value or censored value, one per member, in the order of ``factors``,
    finest first); ``band`` and ``formal`` as for :func:`on_mesh_family`."""
    ratios = (factors[1] / factors[0], factors[2] / factors[1])
    out = {}
    for name in results[0]:
        values = [r[name] for r in results]
        b = band.get(name, BAND) if isinstance(band, dict) else band
        if any(map(is_censored, values)):
            out[name] = censored_record(values, ratios, b)
        else:
            out[name] = estimate(values, ratios, b, formal.get(name) if isinstance(formal, dict) else formal)
    return out
