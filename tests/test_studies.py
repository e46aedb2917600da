"""Studies as data: every figure's cases in TOML, typed results that save and
load back equal, and an old results folder refused in one sentence."""

import json
import subprocess
import sys

import numpy as np
import pytest

from fibrousx import studies
from fibrousx.results import FORMAT, Censored, Failed, ResultsFormatError, equal


@pytest.mark.parametrize("name, expected", [
    ("fig2", ["linear", "neo-Hookean", "fibrous_m0", "fibrous_m0_fixed", "fibrous_m30"]),
    ("fig6", ["matrix_neo-Hookean", "matrix_fibrous", "substrate_neo-Hookean", "substrate_fibrous"]),
    ("fig7", ["matrix", "substrate"]),
])
def test_every_case_of_a_figure_is_in_its_study_file(name, expected):
    for quick in (False, True):
        cases = studies.cases(studies.study_file(name, quick))
        assert [c[0] for c in cases] == expected
    full, quick = (studies.cases(studies.study_file(name, q)) for q in (False, True))
    for (_, _, _, f), (_, _, _, q) in zip(full, quick):  # --quick coarsens every case's mesh
        assert q["geometry"]["h_cell"] > f["geometry"]["h_cell"]


def test_fig6_geometries_and_fig7_material_come_from_the_files():
    fig6 = {n: d for n, _, _, d in studies.cases(studies.study_file("fig6", False))}
    assert fig6["matrix_fibrous"]["geometry"]["type"] == "CellPairAxisymmetric"
    assert fig6["substrate_fibrous"]["geometry"]["type"] == "SubstratePair"
    assert fig6["substrate_fibrous"]["solver"] == {"degree": 1}
    fig7 = {n: d for n, _, _, d in studies.cases(studies.study_file("fig7", True))}
    assert fig7["substrate"]["material"]["chi"] == 0.25 and fig7["substrate"]["geometry"]["H"] == pytest.approx(10 / 3)


def test_fig1_result_saves_and_loads_back_equal(tmp_path):
    from fibrousx.studies import fig1

    result = fig1.compute(tmp_path)
    result.save(tmp_path)
    back = studies.load("fig1", tmp_path)
    assert equal(back, result) and isinstance(back.panels["fig1d"].curves["shear"].strain, np.ndarray)
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["format"] == FORMAT and saved["study"] == "fig1" and "provenance" in saved
    back.panels["fig1d"].curves["shear"].nominal[3] += 1e-9  # equal() sees a changed array element
    assert not equal(back, result)


def test_a_result_with_bounds_failures_fields_and_none_round_trips(tmp_path):
    from fibrousx.studies import fig2

    x = np.linspace(1, 100, 7)
    case = fig2.Case(material="FibrousWang", m=0.0, outer="roller", X_over_R=x, u_over_u0=1 / x, force_X_over_R=x,
                     F_over_F0=np.ones(7), u_over_u0_at={"2R": 0.5}, range_10_percent=8.5,
                     range_1_percent=Censored(">", 100.0), newton_iterations=30, dofs=1234, seconds=1.5,
                     field=fig2.Field(np.random.default_rng(1).random((5, 2)), np.array([[0, 1, 2], [2, 3, 4]]),
                                      np.array([1.0, np.nan, 0.5, 0.2, 0.1])))
    result = fig2.Result(quick=True, L_over_R=100.0, contraction=0.2,
                         cases={"fibrous_m0": case, "linear": Failed("linear", "load stepping stopped"),
                                "none": dataclass_replace(case, field=None, range_10_percent=None)},
                         failed={"linear": "load stepping stopped"})
    result.save(tmp_path)
    back = fig2.Result.load(tmp_path)
    assert equal(back, result)
    assert back.cases["fibrous_m0"].range_1_percent == Censored(">", 100.0)
    assert back.cases["linear"] == Failed("linear", "load stepping stopped")
    assert back.cases["none"].field is None and back.cases["fibrous_m0"].field.triangles.dtype.kind == "i"
    assert equal(fig2.Result.from_dict(result.to_dict()), result)  # to_dict keeps arrays: no files needed


def dataclass_replace(obj, **changes):
    import dataclasses

    return dataclasses.replace(obj, **changes)


def test_an_old_results_folder_is_refused_in_one_sentence(tmp_path):
    """`fibrousx report` on the output of the code before typed results
    (format 1: no "format" key) says which format it needs."""
    old = {"study": "fig2", "quick": True, "L_over_R": 100.0, "contraction": 0.2,
           "cases": {"linear": {"u_over_u0_at": {"2R": 0.25}, "range_10_percent_over_R": 3.1}}, "failed": {},
           "provenance": {"fibrousx": "0.1.0"}}
    (tmp_path / "fig2").mkdir()
    (tmp_path / "fig2" / "results.json").write_text(json.dumps(old))
    p = subprocess.run([sys.executable, "-m", "fibrousx.cli", "report", str(tmp_path)], capture_output=True,
                       text=True)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert lines == [f"fibrousx: error: {tmp_path / 'fig2' / 'results.json'} holds fig2 results of format 1 "
                     f"(written by fibrousx before typed study results); this fibrousx reads format {FORMAT}: "
                     "run `fibrousx reproduce fig2` again"]
    assert not (tmp_path / "report.md").exists()
    newer = {**old, "format": FORMAT + 1}
    (tmp_path / "fig2" / "results.json").write_text(json.dumps(newer))
    with pytest.raises(ResultsFormatError, match=f"format {FORMAT + 1}; this fibrousx reads format {FORMAT}"):
        studies.load("fig2", tmp_path / "fig2")
    wrong = {"study": "fig2", "format": FORMAT, "quick": True}  # the right format, fields missing
    (tmp_path / "fig2" / "results.json").write_text(json.dumps(wrong))
    (tmp_path / "fig2" / "results.npz").write_bytes(b"")
    with pytest.raises(ResultsFormatError, match="results.npz: cannot be read"):
        studies.load("fig2", tmp_path / "fig2")
    np.savez(tmp_path / "fig2" / "results.npz")
    with pytest.raises(ResultsFormatError, match=f"not fig2 results of format {FORMAT} \\(Result: missing L_over_R"):
        studies.load("fig2", tmp_path / "fig2")
