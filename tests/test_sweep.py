"""Sweeps: expansion, concurrent runs, failures recorded, resume, table."""

import csv
import json

import pytest

from fibrousx import sweep
from fibrousx.case import CaseError

BASE = {
    "geometry": {"type": "AxisymmetricCell", "a": 1.0, "b": 1.0, "L": 8.0, "h_cell": 0.2, "growth": 0.4},
    "material": {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0, "lambda_c": 1.04, "m": 30.0},
    "loading": {"strain": 0.2},
    "solver": {"degree": 1},
}


def test_expand_grid_and_list():
    cases = sweep.expand({"name": "s", "base": BASE,
                          "grid": {"material.chi": [10.0, 50.0], "loading.strain": [0.1, 0.2]}})
    assert [c[0] for c in cases] == ["chi=10_strain=0.1", "chi=10_strain=0.2", "chi=50_strain=0.1", "chi=50_strain=0.2"]
    assert cases[1][2]["loading"]["strain"] == 0.2 and cases[1][2]["material"]["chi"] == 10.0
    listed = sweep.expand({"base": BASE, "cases": [{"name": "soft", "material.chi": 1.0}]})
    assert listed[0][0] == "soft" and listed[0][2]["material"]["chi"] == 1.0
    both = sweep.expand({"base": BASE, "cases": [{"name": "soft", "material.chi": 1.0}, {"name": "stiff"}],
                         "grid": {"loading.strain": [0.1, 0.2]}})
    assert [c[0] for c in both] == ["soft_strain=0.1", "soft_strain=0.2", "stiff_strain=0.1", "stiff_strain=0.2"]
    quick = sweep.apply_quick({"base": BASE, "grid": {"loading.strain": [0.1, 0.2, 0.3]},
                               "quick": {"geometry.h_cell": 0.4, "grid": {"loading.strain": [0.2]}}})
    assert quick["base"]["geometry"]["h_cell"] == 0.4 and quick["grid"] == {"loading.strain": [0.2]}


def test_expand_rejects_bad_studies():
    with pytest.raises(CaseError, match="give a \\[grid\\], \\[\\[cases\\]\\] or both"):
        sweep.expand({"base": BASE})
    with pytest.raises(CaseError, match="'material.chii' names nothing"):
        sweep.expand({"base": BASE, "grid": {"material.chii": [1.0]}})
    with pytest.raises(CaseError, match="unknown key"):
        sweep.expand({"base": BASE, "grid": {}, "extra": 1})


def test_sweep_runs_records_failures_and_resumes(tmp_path):
    study = {"name": "t", "base": BASE,
             "cases": [{"name": "ok", "loading.strain": 0.2},
                       {"name": "bad", "loading.strain": 0.9, "solver.min_increment": 0.3,
                        "solver.initial_increment": 1.0, "solver.petsc": {"snes_max_it": 2}}]}
    rows = sweep.run(study, tmp_path, workers=2)
    status = {r["case"]: r["status"] for r in rows}
    assert status == {"ok": "converged", "bad": "failed"}
    table = list(csv.DictReader(open(tmp_path / "table.csv")))
    assert {r["case"] for r in table} == {"ok", "bad"}
    ok = next(r for r in table if r["case"] == "ok")
    assert float(ok["X_t_over_R"]) > 1.0 and float(ok["seconds"]) > 0
    assert "load stepping stopped" in next(r for r in table if r["case"] == "bad")["error"]
    # resume: finished cases are not run again
    stamp = (tmp_path / "ok" / "results.json").stat().st_mtime_ns
    sweep.run(study, tmp_path, workers=2)
    assert (tmp_path / "ok" / "results.json").stat().st_mtime_ns == stamp
    assert json.loads((tmp_path / "ok" / "results.json").read_text())["status"] == "converged"


@pytest.mark.mpi
def test_sweep_on_subcommunicators(tmp_path_factory):
    """Under mpirun each rank (a sub-communicator of one) takes its share of
    the cases; serially the same study runs in worker processes."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    out = comm.bcast(str(tmp_path_factory.mktemp("sweep")) if comm.rank == 0 else None, root=0)
    study = {"name": "mpi", "base": BASE, "grid": {"material.chi": [10.0, 50.0]}}
    rows = sweep.run(study, out, workers=2)
    if comm.rank == 0:
        assert [r["status"] for r in rows] == ["converged", "converged"]
        assert float(rows[1]["X_c_over_R_z"]) > float(rows[0]["X_c_over_R_z"])  # stiffer fibres reach farther


def test_sweep_reruns_a_case_whose_parameters_changed(tmp_path):
    study = {"name": "t", "base": BASE, "cases": [{"name": "ok", "loading.strain": 0.2}]}
    sweep.run(study, tmp_path, workers=1)
    first = json.loads((tmp_path / "ok" / "results.json").read_text())
    changed = {**study, "cases": [{"name": "ok", "loading.strain": 0.15}]}
    sweep.run(changed, tmp_path, workers=1)
    second = json.loads((tmp_path / "ok" / "results.json").read_text())
    assert second["case_hash"] != first["case_hash"]
    assert second["case"]["contraction"]["epsilon_a"] == pytest.approx(0.15)


def test_sweep_reruns_a_case_made_by_other_code(tmp_path):
    """A finished case is reused only if today's code made it (its
    results.json's provenance.source_sha256): after a change of fibrousx
    the case is solved again, not mixed with today's results."""
    from fibrousx import results

    study = {"name": "t", "base": BASE, "cases": [{"name": "ok", "loading.strain": 0.2}]}
    sweep.run(study, tmp_path, workers=1)
    path = tmp_path / "ok" / "results.json"
    first = json.loads(path.read_text())
    assert sweep.finished(tmp_path / "ok", sweep.expand(study)[0][2])
    first["provenance"]["source_sha256"] = "0" * 16  # as if another version of fibrousx had made it
    first["newton_iterations"] = -1
    path.write_text(json.dumps(first))
    assert not sweep.finished(tmp_path / "ok", sweep.expand(study)[0][2])
    sweep.run(study, tmp_path, workers=1)
    again = json.loads(path.read_text())
    assert again["provenance"]["source_sha256"] == results.source_digest() and again["newton_iterations"] > 0
