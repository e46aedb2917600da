"""An error bar that was sought and not found — a mesh-family member that
failed, or one without a value (a NaN) — cannot support "differs" (a
larger error bar could reproduce the claim), nor a qualitative verdict:
counting it as 0 (the policy's rule for a number that has no error bar at
all) turned claims the data cannot judge into "differs" or "reproduced".
A numeric "reproduced" holds for any error bar and stays."""

import math

from fibrousx import claims
from fibrousx import gridconvergence as gc
from fibrousx.claims import DIFFERS, NOT_COMPARABLE, REPRODUCED
from fibrousx.results import Failed

NEO_5G = next(e for e in claims.table() if e["figure"] == "5g" and "neo-Hookean" in e["ours"])
ALIGNMENT_6 = next(e for e in claims.table() if e["figure"] == "6c, e")
MEMBER = Failed("neo-Hookean_H=3.33333 (mesh family, size × 2)", "load stepping stopped at 0.41")


def fig5(error):
    return {"fig5": {"X_c_largest": {"neo-Hookean": 1.96}, "X_c_largest_error": {"neo-Hookean": error}}}


def test_a_numeric_claim_whose_family_failed_is_not_comparable():
    """Fig. 5g neo-Hookean: ours 1.96 against the paper's 1.8 ± 0.05.  With
    the family's error bar 0.2 it is reproduced, with none estimated (None)
    it differs, as the policy says; with a member failed it is not
    comparable (it was "differs": the failed bar counted as 0).  At 1.82
    it is reproduced with or without the failed member's error bar."""
    assert claims.evaluate(NEO_5G, fig5(0.2)).verdict == REPRODUCED
    assert claims.evaluate(NEO_5G, fig5(None)).verdict == DIFFERS
    failed = claims.evaluate(NEO_5G, fig5(MEMBER))
    assert failed.verdict == NOT_COMPARABLE and MEMBER.failed in failed.failed
    close = fig5(MEMBER)
    close["fig5"]["X_c_largest"]["neo-Hookean"] = 1.82
    assert claims.evaluate(NEO_5G, close).verdict == REPRODUCED


def line(aligned, cos, errors):
    pair = {"line": {"aligned_fraction": aligned, "mean_abs_cos_fibre_line": cos},
            "line_error": {"aligned_fraction": errors[0], "mean_abs_cos_fibre_line": errors[1]}}
    return {"fig6": {"pairs": {"matrix_fibrous": pair, "substrate_fibrous": pair}}}


def test_a_qualitative_claim_with_a_member_without_a_value_is_not_comparable():
    """Fig. 6c, e: the mean |cos| is NaN on a member where no point of the
    line is aligned; its record has no error bar.  It had one of 0: Roache's
    3 max(|ε21|, |ε32|) took max(0, nan) = 0, and the claim was reproduced
    (0.99 > 0.95 at the value alone)."""
    exact = gc.estimate((1.0, 1.0, 1.0), (math.sqrt(2), math.sqrt(2)))
    assert claims.evaluate(ALIGNMENT_6, line(1.0, 0.99, (exact, 0.01))).verdict == REPRODUCED
    gap = gc.estimate((0.99, 0.99, math.nan), (math.sqrt(2), math.sqrt(2)))
    assert math.isnan(gap.error)
    assert claims.evaluate(ALIGNMENT_6, line(1.0, 0.99, (exact, gap))).verdict == NOT_COMPARABLE


def test_a_family_with_a_member_without_a_value_says_so():
    """The record names the mesh without a value (it said "the fixed-point
    iteration did not converge" after 200 steps on NaN)."""
    rec = gc.estimate((0.99, 0.98, math.nan), (math.sqrt(2), math.sqrt(2)))
    assert math.isnan(rec.error) and not rec.asymptotic and rec.bound is None
    assert "no value on mesh 3 (1 = finest)" in rec.reason
    # a measure undefined on a member (None in results.json, e.g. X_c where u0 = 0): the same, not a TypeError
    undefined = gc.records([{"X": 0.99}, {"X": 0.98}, {"X": None}], gc.FACTORS)["X"]
    assert math.isnan(undefined.error) and "no value on mesh 3 (1 = finest)" in undefined.reason
