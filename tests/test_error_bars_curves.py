"""Error bars of the contraction curves (Figs. 3f, 4e) and the members the
store holds already: synthetic member results written into a store (no
solves), read back by the studies' runner as a finished sweep's."""

import math

import pytest

from fibrousx import gridconvergence as gc
from fibrousx import studies
from fibrousx.case import Case
from fibrousx.results import write_json
from fibrousx.studies import fig3

CELL = {"schema": 2, "geometry": {"type": "AxisymmetricCell", "R": 1.0, "alpha": 0.0, "L": 20.0, "h_cell": 0.1,
                                  "growth": 0.25},
        "material": {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0, "lambda_c": 1.04, "m": 30.0},
        "loading": {"volume_contraction": 0.15, "beta": 0.0}}


def finished(name, d, measures) -> studies.Solved:
    return studies.Solved(name, "", {}, d, {"status": "converged", "case_hash": Case.from_dict(d).hash(),
                                            "measures": measures})


def family(store, name, d, X_t):
    """The finest case ``d`` of X_t/R = X_t(f) on the family's factors f,
    its two coarser members written into ``store`` as finished runs."""
    for f in gc.FACTORS[1:]:
        member = gc.scaled_case(d, f)
        write_json(store / studies.member_key(member) / "results.json",
                   {"status": "converged", "case_hash": Case.from_dict(member).hash(),
                    "measures": {"X_t_over_R": X_t(f)}})
    return finished(name, {**d, "name": name}, {"X_t_over_R": X_t(1.0)})


def test_a_curves_gain_gets_its_error_bar_from_its_two_ends_families(tmp_path):
    """X_t = 3 + 0.2 f^1.5 at 15 % and 10 + 0.5 f^1.5 at 55 % contraction
    on the size-field factors f = 1, √2, 2: the gain 7 + 0.3 f^1.5 has
    order 1.5, extrapolate 7 and GCI 1.25 · 0.3 = 0.375 (ε21 = 0.3 (r^p − 1)
    on factors from 1); the ends' X_t errors 1.25 · 0.2 and 1.25 · 0.5 are
    the curve's error bars there.  A last end censored on the coarsest mesh
    makes the gain a bound, without an error bar; a first end censored
    gives no gain."""
    out = tmp_path / "fig3"
    store = studies.family_store(out)
    assert store == tmp_path / "mesh_family"
    last = {**CELL, "loading": {"volume_contraction": 0.55, "beta": 0.0}}
    group = [family(store, "c15", CELL, lambda f: 3 + 0.2 * f**1.5),
             family(store, "c35", {**CELL, "loading": {"volume_contraction": 0.35, "beta": 0.0}}, lambda f: 99.0),
             family(store, "c55", last, lambda f: 10 + 0.5 * f**1.5)]
    curve = fig3.reaches({"sphere": group}, out)["sphere"]
    assert curve.gain == pytest.approx(7.3, rel=1e-12)
    g = curve.gain_error
    assert g.asymptotic and g.order == pytest.approx(1.5, rel=1e-9)
    assert g.extrapolated == pytest.approx(7.0, rel=1e-9) and g.error == pytest.approx(0.375, rel=1e-9)
    assert curve.X_t_error[[0, -1]] == pytest.approx([0.25, 0.625], rel=1e-9) and math.isnan(curve.X_t_error[1])

    beyond = {**last, "material": {**last["material"], "m": 10.0}}
    bound = fig3.reaches({"c": [family(store, "d15", {**CELL, "material": beyond["material"]}, lambda f: 3.0 + f),
                                family(store, "d55", beyond, lambda f: 20.0 if f < 2 else
                                       {"bound": ">", "value": 20.5})]}, out)["c"]
    assert bound.gain == pytest.approx(16.0) and bound.gain_error.bound == ">"
    assert math.isnan(bound.gain_error.error)
    blind = {**CELL, "material": {**CELL["material"], "chi": 10.0}}
    none = fig3.reaches({"c": [family(store, "e15", blind, lambda f: {"bound": ">", "value": 20.5}),
                               family(store, "e55", {**blind, "loading": last["loading"]}, lambda f: 25.0)]}, out)["c"]
    assert none.gain is None and none.gain_error is None


def test_a_member_finished_in_the_store_is_not_solved_again_in_this_process(tmp_path):
    """The in-process path (a study's own measures, Fig. 6's line) reads a
    finished member back too: its measures function would raise if a
    member were solved."""
    out = tmp_path / "fig6"
    store = studies.family_store(out)

    def never(problem):
        raise AssertionError("a finished member was solved again")

    s = family(store, "c15", CELL, lambda f: 3.0 + f)
    bars = studies.mesh_families({"c15": s}, out, fig3.X_t, gc.STRETCH_LEVEL_SET_BAND, measures=never)["c15"]
    assert bars["X_t"].values == (4.0, 3.0 + math.sqrt(2), 5.0)
    assert bars["X_t"].value == 4.0
