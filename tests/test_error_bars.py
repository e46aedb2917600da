"""Error bars from mesh families in the claims and the report: the verdict
policy on grid-convergence records (synthetic, no solves), their rows, the
results format that stores them, and one small real family through the
studies' runner.  The shipped claims' error bars and verdicts on a real
(quick) reproduction: tests/test_cli.py, beside the reproduction it runs
once."""

import dataclasses
import json
import math

import numpy as np
import pytest

from fibrousx import claims, report
from fibrousx import gridconvergence as gc
from fibrousx.claims import DIFFERS, NOT_COMPARABLE, REPRODUCED
from fibrousx.results import FORMAT, Censored, Failed, ResultsFormatError, equal


def test_records_on_the_default_family_give_the_manufactured_order_and_limit():
    """φ(h) = φ0 + C h^p on the studies' factors (1, √2, 2) through
    :func:`gridconvergence.records` (the path the studies take): p and φ0 to
    round-off (measured ≤ 2e-15 relative), a censored member gives a bound."""
    factors = gc.family(gc.FACTORS)
    for p in (1.0, 1.5, 2.5):
        values = [{"phi": 3.0 - 0.4 * (0.1 * f) ** p, "X": 5.0 if f < 2 else {"bound": ">", "value": 10.0}}
                  for f in factors]
        rec = gc.records(values, factors)
        assert rec["phi"].asymptotic and rec["phi"].order == pytest.approx(p, rel=1e-12)
        assert rec["phi"].extrapolated == pytest.approx(3.0, rel=1e-13)
        assert rec["X"].bound == ">" and "mesh 3" in rec["X"].reason


def record(values, band=gc.BAND):
    return gc.estimate(values, (math.sqrt(2), math.sqrt(2)), band=band, formal=1.0)


@dataclasses.dataclass
class Toy:
    X: float
    X_error: gc.GridConvergence | Failed | None


ENTRY = {"study": "toy", "figure": "9", "statement": "X is 3.5", "paper": 3.5, "paper_text": "3.5",
         "precision": 0.05, "units": "R", "ours": "X", "error": "X_error"}


def test_a_claim_is_reproduced_within_its_error_bar_and_differs_just_outside():
    """Values 3.60, 3.64, 3.72 on h, √2 h, 2 h: order 2, GCI 1.25·0.04/(2 − 1)
    = 0.05; with the precision 0.05 the policy's tolerance is 0.10.  The
    family shifted so that the finest value lies 0.999 tol from the paper's
    3.5 (either side) is reproduced, 1.001 tol above differs; without an
    error bar (not estimated: 0) the first differs too."""
    base = np.array([3.60, 3.64, 3.72])
    rec = record(base)
    assert rec.asymptotic and rec.order == pytest.approx(2.0, rel=1e-12)
    assert rec.error == pytest.approx(0.05, rel=1e-12)
    tol = rec.error + ENTRY["precision"]

    def judged(offset, bar=True):
        r = record(base + 3.5 + offset - base[0])
        return claims.evaluate(ENTRY, {"toy": Toy(r.value, r if bar else None)})

    inside = judged(0.999 * tol)
    assert inside.verdict == REPRODUCED and inside.error == pytest.approx(0.05, rel=1e-9)
    assert inside.convergence is not None and inside.convergence.order == pytest.approx(2.0, rel=1e-9)
    assert judged(1.001 * tol).verdict == DIFFERS
    assert judged(-0.999 * tol).verdict == REPRODUCED
    assert judged(-1.001 * tol).verdict == DIFFERS
    no_bar = judged(0.999 * tol, bar=False)
    assert no_bar.verdict == DIFFERS and no_bar.error is None and no_bar.convergence is None
    assert report.cells(inside)["order"].startswith("order 2; error: GCI")
    assert report.cells(no_bar)["order"].startswith("no error bar")


def test_a_sequence_not_in_the_asymptotic_range_gets_roaches_error_and_says_so():
    """Oscillating values 3.60, 3.70, 3.65: no order; the error is
    3 max|ε| / (√2^1 − 1) = 0.724 (formal order 1), which covers the paper's
    3.5; the row names the reason and the rule."""
    rec = record([3.60, 3.70, 3.65])
    assert not rec.asymptotic and "oscillatory" in rec.reason
    assert rec.error == pytest.approx(3 * 0.1 / (math.sqrt(2) - 1), rel=1e-12)
    c = claims.evaluate(ENTRY, {"toy": Toy(3.60, rec)})
    assert c.verdict == REPRODUCED
    row = report.cells(c)
    assert row["ours ± error"] == "3.6 ± 0.72 R"
    assert "oscillatory" in row["order"] and "Roache" in row["order"]
    steep = record([3.60, 3.61, 3.65], band=(0.5, 3.0))  # ε32/ε21 = 4: order 4, outside the band
    assert "outside [0.5, 3]" in report.cells(claims.evaluate(ENTRY, {"toy": Toy(3.60, steep)}))["order"]


def test_censored_and_failed_families_are_bounds_and_failures_not_numbers():
    censored = gc.censored_record([9.0, {"bound": ">", "value": 10.0}, {"bound": ">", "value": 10.0}],
                                  (math.sqrt(2), math.sqrt(2)))
    entry = {**ENTRY, "paper": 8.0, "precision": 0.5}
    c = claims.evaluate(entry, {"toy": Toy(9.0, censored)})
    # |9 − 8| > 0.5, but the value has no error bar (its coarser members are bounds); it counted as 0 (differs)
    assert c.error is None and c.verdict == NOT_COMPARABLE
    assert claims.evaluate({**entry, "paper": 9.2}, {"toy": Toy(9.0, censored)}).verdict == REPRODUCED
    row = report.cells(c)
    assert row["ours ± error"] == "9 R"
    assert "censored (a bound: the level lies past the boundary) on meshes 2, 3" in row["order"]
    everywhere = gc.censored_record([{"bound": ">", "value": 10.0}] * 3, (math.sqrt(2), math.sqrt(2)))
    bound = claims.evaluate(entry, {"toy": Toy(Censored(">", 10.0), everywhere)})
    assert bound.verdict == DIFFERS and report.cells(bound)["ours ± error"] == "> 10 R (beyond the domain)"
    failed = claims.evaluate(ENTRY, {"toy": Toy(3.52, Failed("x (mesh family, size × 2)", "diverged"))})
    assert failed.verdict == REPRODUCED and failed.error is None  # |0.02| ≤ 0.05 without an error bar
    assert failed.failed == {"x (mesh family, size × 2)": "diverged"}
    assert "FAILED x (mesh family" in report.cells(failed)["note"]
    assert claims.evaluate(ENTRY, {"toy": Toy(float("nan"), record([3.6, 3.64, 3.68]))}).verdict == NOT_COMPARABLE


def test_a_result_with_error_bars_round_trips_and_an_older_format_is_refused(tmp_path):
    from fibrousx.studies import fig2

    x = np.linspace(1, 100, 7)
    case = fig2.Case(material="FibrousWang", m=0.0, outer="roller", X_over_R=x, u_over_u0=1 / x, force_X_over_R=x,
                     F_over_F0=np.ones(7), u_over_u0_at={"2R": 0.5}, range_10_percent=8.5, range_1_percent=60.0,
                     newton_iterations=30, dofs=1234, seconds=1.5, field=None,
                     range_1_percent_error=record([60.0, 61.0, 63.0]))
    result = fig2.Result(quick=True, L_over_R=100.0, contraction=0.2,
                         cases={"fibrous_m0": case, "other": dataclasses.replace(
                             case, range_1_percent_error=record([60.0, 61.0, 60.5])),
                             "failed": dataclasses.replace(case, range_1_percent_error=Failed("f", "diverged"))},
                         failed={})
    result.save(tmp_path)
    back = fig2.Result.load(tmp_path)
    assert equal(back, result)
    rec = back.cases["fibrous_m0"].range_1_percent_error
    assert isinstance(rec, gc.GridConvergence) and rec.values == (60.0, 61.0, 63.0) and rec.asymptotic
    assert math.isnan(back.cases["other"].range_1_percent_error.extrapolated)
    assert back.cases["failed"].range_1_percent_error == Failed("f", "diverged")
    saved = json.loads((tmp_path / "results.json").read_text())
    (tmp_path / "results.json").write_text(json.dumps({**saved, "format": 2}))
    with pytest.raises(ResultsFormatError, match=f"of format 2; this fibrousx reads format {FORMAT}: run "
                       "`fibrousx reproduce fig2` again"):
        fig2.Result.load(tmp_path)


def test_a_case_dicts_family_member_scales_the_whole_size_field():
    d = {"geometry": {"type": "Substrate", "R": 1.0, "H": 10.0, "L": 10.0, "h_cell": 0.05, "growth": 0.3},
         "material": {"type": "LinearElastic", "E_b": 1.0, "nu": 0.3}, "loading": {"epsilon_a": 0.2, "epsilon_b": 0.0}}
    member = gc.scaled_case(d, 2.0)
    assert member["geometry"] == {**d["geometry"], "h_cell": 0.1, "growth": 0.6, "h_max": 10.0}  # default h_max 5
    assert d["geometry"]["h_cell"] == 0.05 and "h_max" not in d["geometry"]  # the finest's dict is untouched


def test_a_real_family_of_a_sphere_gives_the_order_of_u_at_3R(tmp_path):
    """A sphere contracting by 10 % in a fibrous matrix (λc = 1.02, χ = 50,
    m = 30), box L = 10R with rollers, P2; the family h_cell, growth, h_max
    = (0.1, 0.2, 2) × (1, √2, 2) through the studies' runner
    (:func:`fibrousx.studies.mesh_families`); u/u0 at 3R on the profile.
    Measured: values 0.510543, 0.510721, 0.511008 (fine to coarse), observed
    order 1.38 (asserted in [1.1, 1.7]: below P2's 3 for u, the fibres'
    switch at λc = 1.02 is a kink the coarse meshes do not resolve),
    extrapolate 0.510252, GCI 3.6e-4 (asserted < 1e-3); 6 s for the three
    solves."""
    from fibrousx import studies

    d = {"name": "sphere", "geometry": {"type": "AxisymmetricCell", "a": 1.0, "b": 1.0, "L": 10.0, "h_cell": 0.1,
                                        "growth": 0.2, "h_max": 2.0},
         "material": {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0, "lambda_c": 1.02, "m": 30.0},
         "loading": {"strain": 0.1}, "boundaries": {"outer_r": "roller", "outer_z": "roller"}}
    finest = studies.solve_case("sphere", "", {}, d, tmp_path / "sphere")
    assert finest.converged

    def u_at_3R(s):
        prof = s.measures["profile_r"]
        return {"u": float(np.interp(3.0, prof["X_over_R"], prof["u_over_u0"]))}

    rec = studies.mesh_families({"sphere": finest}, tmp_path / "study", u_at_3R, band=(1.0, 4.0))["sphere"]["u"]
    print(rec)
    member = studies.member_key(gc.scaled_case(d, 2.0))
    assert (tmp_path / "mesh_family" / member / "results.json").exists()  # the store beside the study's folder
    assert rec.asymptotic and 1.1 < rec.order < 1.7  # measured 1.38
    assert rec.error < 1e-3  # measured 3.6e-4
    assert rec.values[0] < rec.values[1] < rec.values[2] and rec.extrapolated < rec.value  # monotone, from above


def test_a_qualitative_claim_is_judged_at_the_corners_of_its_error_bars(tmp_path):
    """"b > a" with a = 1.0 and b = 1.3: error bars 0.1 each keep it at every
    corner (reproduced); 0.2 each let it fail at a + 0.2, b − 0.2 (not
    comparable); with b = 0.5 it fails at every corner (differs).  A bound
    keeps its value; a failed family gives no error bar."""
    entry = {"study": "toy", "figure": "9", "statement": "b beats a", "paper_text": "qualitative",
             "values": {"a": "a/X", "b": "b/X"}, "errors": {"a": "a/X_error", "b": "b/X_error"},
             "expect": "b > a"}

    def judged(a, b, ea, eb):
        bar = lambda x, e: record([x, x + e / 1.25 * (2 - 1), x + 3 * e / 1.25]) if e else None  # noqa: E731
        return claims.evaluate(entry, {"toy": {"a": Toy(a, bar(a, ea)), "b": Toy(b, bar(b, eb))}})

    assert record([1.0, 1.08, 1.24]).error == pytest.approx(0.1, rel=1e-12)  # order 2: GCI 1.25·0.08
    ok = judged(1.0, 1.3, 0.1, 0.1)
    assert ok.verdict == REPRODUCED and set(ok.value_errors) == {"a", "b"}
    assert judged(1.0, 1.3, 0.2, 0.2).verdict == NOT_COMPARABLE
    assert judged(1.0, 0.5, 0.1, 0.1).verdict == DIFFERS
    assert judged(1.0, 1.3, None, None).verdict == REPRODUCED
    row = report.cells(ok)
    assert row["ours ± error"] == "a 1 ± 0.1; b 1.3 ± 0.1" and row["order"] == "a: order 2 (GCI); b: order 2 (GCI)"
    bad = tmp_path / "claims.toml"
    bad.write_text('[[claim]]\nstudy = "fig2"\nfigure = "2a"\nstatement = "s"\npaper_text = "q"\nexpect = "a > 0"\n'
                   'values = { a = "x" }\nerrors = { c = "y" }\n')
    with pytest.raises(claims.ClaimError, match="errors name values the claim does not have: c"):
        claims.table(bad)


def test_the_decay_range_is_interpolated_between_samples():
    """Fig. 2's decay range moves continuously with the profile (a sample's X
    would move in steps of the sample spacing, no order to observe): on the
    linear profile u = 1.2 − 0.1 X sampled at X = 1, 2.5, 4, 7 the level 0.6
    is at X = 6 exactly (the samples' largest X above it is 4); a profile
    above the level at the last sample is a bound."""
    from fibrousx.studies.fig2 import decay_range

    X = np.array([1.0, 2.5, 4.0, 7.0])
    assert decay_range(X, 1.2 - 0.1 * X, 0.6) == pytest.approx(6.0, rel=1e-14)
    assert decay_range(X, 1.2 - 0.1 * X, 0.1) == Censored(">", 7.0)
    assert decay_range(X, np.array([1.0, 0.05, 0.02, 0.01]), 0.5) == pytest.approx(1 + 1.5 * 0.5 / 0.95, rel=1e-14)
