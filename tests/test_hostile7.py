"""A demanding FEBio/Abaqus/saenopy user of `fibrousx sample`, `invert` and
of results.json's provenance (session 7): each test is a finding of that
round, made to fail on the code before its fix."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_failures import case_dict, cli, failing_case, one_sentence, write_case

from fibrousx import results as results_module
from fibrousx.case import Case
from fibrousx.inverse import beads as bead_files
from fibrousx.inverse import command

EXAMPLES = Path(__file__).resolve().parent.parent / "meshes" / "examples"


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A converged axisymmetric run (P1, 0.2R at the cell) with a PETSc
    option and a load-stepping parameter of its own."""
    tmp = tmp_path_factory.mktemp("run")
    case = write_case(tmp / "c.toml", case_dict("c", **{"solver.initial_increment": 0.3,
                                                        "solver.petsc": {"snes_max_it": 30}}))
    p = cli("run", case, "--out", tmp / "run")
    assert p.returncode == 0, p.stderr
    return tmp / "run"


def points(tmp_path, text, name="p.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_sample_refuses_a_solution_file_cut_short(run_folder, tmp_path):
    """A half-written solution.npz (a copy cut short): BadZipFile, exit 3
    (under mpirun MPI_ABORT) before; now one sentence naming the file."""
    folder = tmp_path / "cut"
    folder.mkdir()
    (folder / "solution.npz").write_bytes((run_folder / "solution.npz").read_bytes()[:3000])
    p = cli("sample", folder, "--points", points(tmp_path, "x,y,z\n2,0,0\n"), "--out", tmp_path / "s.csv")
    assert p.returncode == 2
    assert "solution.npz: not a fibrousx solution file, or cut short" in one_sentence(p, "fibrousx: error:")
    assert not (tmp_path / "s.csv").exists()


def test_sample_refuses_a_failed_run_and_a_working_folder(tmp_path):
    """The folder of a run whose load stepping failed was answered with
    "solution.npz: no such file (a converged run writes it)"; now the run's
    status and error are named.  A missing folder is named as a folder, and a
    run's hidden working folder is refused."""
    case = write_case(tmp_path / "f.toml", failing_case("f"))
    assert cli("run", case, "--out", tmp_path / "failed").returncode == 1
    p_csv = points(tmp_path, "x,y,z\n2,0,0\n")
    p = cli("sample", tmp_path / "failed", "--points", p_csv)
    assert p.returncode == 2
    line = one_sentence(p, "fibrousx: error:")
    assert "holds a run that did not converge (status 'failed': load stepping stopped" in line
    p = cli("sample", tmp_path / "nosuch", "--points", p_csv)
    assert "nosuch: no such run folder" in one_sentence(p, "fibrousx: error:")
    (tmp_path / ".r.running-1@host-x").mkdir()
    p = cli("sample", tmp_path / ".r.running-1@host-x", "--points", p_csv)
    assert "is the working folder of a run that has not ended" in one_sentence(p, "fibrousx: error:")


def test_sample_honours_the_points_units(run_folder, tmp_path):
    """A points file with '# units: um' was sampled as if in the run's own
    unit (10 µm read as 10 R: nan, silently).  Now a run without a physical
    length unit refuses it; a run in µm converts nm points, and writes the
    displacement in the points' unit with the units line."""
    um = points(tmp_path, "# units: um\nx,y,z\n2,0,0\n")
    p = cli("sample", run_folder, "--points", um, "--out", tmp_path / "s.csv")
    assert p.returncode == 2
    assert "the points are in um, but the run has no physical length unit" in one_sentence(p, "fibrousx: error:")
    # the same points as '# units: R' (the run's own unit) sample as without a units line
    plain = cli("sample", run_folder, "--points", points(tmp_path, "x,y,z\n2,0,0\n", "a.csv"), "--out",
                tmp_path / "a_out.csv")
    own = cli("sample", run_folder, "--points", points(tmp_path, "# units: R\nx,y,z\n2,0,0\n", "b.csv"), "--out",
              tmp_path / "b_out.csv")
    assert plain.returncode == own.returncode == 0
    a = (tmp_path / "a_out.csv").read_text().splitlines()
    b = (tmp_path / "b_out.csv").read_text().splitlines()
    assert b == ["# units: R", *a] and np.isfinite(float(a[1].split(",")[3]))
    # a run in µm (an ImportedCell's unit = "um"): nm points are 1e-3 µm
    assert command_scale("nm", "µm") == pytest.approx(1e-3, rel=1e-15)
    assert command_scale("R", "µm") == 1.0 and command_scale(None, None) == 1.0


def command_scale(unit, run_unit):
    from fibrousx.cli import _points_scale

    return _points_scale("p.csv", unit, {"units": {"length": run_unit}} if run_unit else None)


def test_beads_at_one_position_are_refused(tmp_path):
    """Twenty bead rows pasted twice, or two displacements for one bead,
    were fitted as more data (the pasted beads weighing twice); now refused
    with their line numbers, before any mesh."""
    rows = [f"{2 + 0.01 * i},{0.5},{0.1 * i},-0.01,0,0" for i in range(40)]
    path = points(tmp_path, "# units: R\nx,y,z,ux,uy,uz\n" + "\n".join(rows + [rows[3].replace("-0.01", "-0.02")]))
    with pytest.raises(bead_files.BeadError, match=r"2 beads share a reference position with another "
                                                   r"\(lines 6, 43\); give each bead once"):
        bead_files.read_beads(path)
    path.write_text("# units: R\nx,y,z,ux,uy,uz\n" + "\n".join(rows))
    assert len(bead_files.read_beads(path)) == 40


def test_beads_in_nm_are_converted_to_an_imported_cells_micrometres(tmp_path):
    """An ImportedCell with unit = "um" took the beads' unit (nm) as its own
    when --case-units was not given: beads 8–13 µm from a 5 µm cell were read
    as 8 000–13 000 µm and all refused as outside the gel.  Now the case's
    own unit is used (and a contradicting --case-units refused); a case in
    cell sizes (unit = "R") refuses physical beads with its reason."""
    rng = np.random.default_rng(3)
    d = rng.normal(size=(50, 3))
    x = d / np.linalg.norm(d, axis=1)[:, None] * rng.uniform(8, 13, 50)[:, None]
    path = points(tmp_path, "# units: nm\nx,y,z,ux,uy,uz\n" + "\n".join(
        ",".join(f"{v:.9g}" for v in (*1000 * p, -10.0, 0, 0)) for p in x))
    geometry = {"type": "ImportedCell", "surface": str(EXAMPLES / "sphere.stl"), "unit": "um", "gel_size": 4.0,
                "h_cell": 2.0}
    base = {"material": {"type": "NeoHookean", "E_b": 1.0, "nu": 0.3}, "loading": {"strain": 0.1}}
    case = Case.from_dict({"name": "s", "geometry": geometry, **base})
    beads, _, counts = command.load(case, path)
    assert beads.unit == "um" and counts["outside_gel"] == 0
    assert np.allclose(beads.x, x, rtol=1e-8) and np.allclose(beads.u[:, 0], -1e-2)
    with pytest.raises(bead_files.BeadError, match="--case-units nm contradicts the case's unit = 'um'"):
        command.load(case, path, case_units="nm")
    own = points(tmp_path, "# units: R\nx,y,z,ux,uy,uz\n" + "\n".join(  # the case's own unit: taken as it is
        ",".join(f"{v:.9g}" for v in (*p, -0.01, 0, 0)) for p in x), "own.csv")
    beads, _, counts = command.load(case, own)
    assert beads.unit == "R" and counts["outside_gel"] == 0 and np.allclose(beads.x, x, rtol=1e-8)
    in_R = Case.from_dict({"name": "s", "geometry": {**geometry, "unit": "R", "h_cell": 0.4}, **base})
    with pytest.raises(bead_files.BeadError, match="beads in nm and the case in R"):
        command.load(in_R, path)


def test_results_name_the_source_and_every_solver_setting(run_folder, tmp_path, monkeypatch):
    """results.json named the package version (0.1.0 for every commit) and
    only the solver options the case gave.  Now its provenance holds the
    source's digest, which changes with any source file, and `solver` every
    PETSc option the solver was set to (the defaults with the case's) and
    the load stepping's parameters."""
    r = json.loads((run_folder / "results.json").read_text())
    assert r["provenance"]["source_sha256"] == results_module.source_digest()
    solver = r["solver"]
    assert solver["petsc_options"]["snes_max_it"] == "30"  # the case's
    assert solver["petsc_options"]["snes_type"] == "newtonls" and "ksp_type" in solver["petsc_options"]
    assert solver["stepping"]["initial_increment"] == 0.3 and solver["stepping"]["min_increment"] == 1e-3
    assert solver["degree"] == 1
    # the digest follows the source: a copy of the package, then one file changed
    import fibrousx

    copy = tmp_path / "fibrousx"
    shutil.copytree(Path(fibrousx.__file__).parent, copy,
                    ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(fibrousx, "__file__", str(copy / "__init__.py"))
    digest = results_module.source_digest.__wrapped__
    assert digest() == results_module.source_digest()
    (copy / "errors.py").write_text((copy / "errors.py").read_text() + "\n")
    assert digest() != results_module.source_digest()


def test_an_inversion_names_its_beads_file_and_solver(run_folder, tmp_path):
    """A parametric inversion's results.json named the bead file by path
    only (an edited file looked the same) and gave only the solver options
    the case set; now the file's sha256 and every solver setting.  The beads
    are the run's own displacements (`fibrousx sample`, '# units: R'), so
    the fit recovers the run's strain."""
    rng = np.random.default_rng(5)
    d = rng.normal(size=(60, 3))
    x = d / np.linalg.norm(d, axis=1)[:, None] * rng.uniform(1.6, 4.0, 60)[:, None]
    pts = points(tmp_path, "# units: R\nx,y,z\n" + "\n".join(",".join(f"{v:.9g}" for v in p) for p in x))
    assert cli("sample", run_folder, "--points", pts, "--out", tmp_path / "beads.csv").returncode == 0
    case = write_case(tmp_path / "c.toml", case_dict("c"))
    p = cli("invert", case, "--beads", tmp_path / "beads.csv", "--out", tmp_path / "inv")
    assert p.returncode == 0, p.stderr
    r = json.loads((tmp_path / "inv" / "results.json").read_text())
    import hashlib

    assert r["beads_sha256"] == hashlib.sha256((tmp_path / "beads.csv").read_bytes()).hexdigest()[:16]
    assert r["solver"]["petsc_options"]["snes_type"] == "newtonls" and "initial_increment" in r["solver"]["stepping"]
    assert "source_sha256" in r["provenance"]
    # the run's strain u0/R = 0.2 on both axes of the sphere, from the CSV's 10 digits
    # (measured: within 2.6e-11 of it, tolerance 1e-10); no drift (measured 1.4e-12, tolerance 1e-11)
    estimates = {k: v["value"] for k, v in r["estimates"].items()}
    assert abs(estimates["epsilon_a"] - 0.2) < 1e-10 and abs(estimates["epsilon_b"] - 0.2) < 1e-10
    assert max(abs(estimates[k]) for k in ("t_x", "t_y", "t_z")) < 1e-11


def test_a_fit_stopped_at_its_evaluation_limit_is_not_a_result(run_folder, tmp_path, monkeypatch):
    """least_squares stopped by its evaluation limit (success False) was
    written as "status": "converged" (exit 0); now it is a failed
    inversion that names why, its estimates kept in results.json."""
    import functools

    from fibrousx.inverse import parametric

    x = np.array([[2.0, 0.3, 0.5], [0.4, 2.5, 1.0], [1.5, 1.5, -1.2], [0.2, 0.3, 3.0], [3.1, 0.0, 0.2]])
    pts = points(tmp_path, "# units: R\nx,y,z\n" + "\n".join(",".join(map(str, p)) for p in x))
    assert cli("sample", run_folder, "--points", pts, "--out", tmp_path / "beads.csv").returncode == 0
    case = Case.from_dict({**case_dict("c", **{"loading.strain": 0.1})})
    monkeypatch.setattr(command, "fit", functools.partial(parametric.fit, max_nfev=1))
    r = command.invert(case, tmp_path / "beads.csv", tmp_path / "inv")
    assert r["status"] == "failed" and r["success"] is False
    assert r["error"].startswith("the fit stopped before it converged after 1 model evaluations")
    assert json.loads((tmp_path / "inv" / "results.json").read_text())["status"] == "failed"


@pytest.mark.parametrize("load, key", [({"type": "surface_displacement"}, "file"), ({"type": "traction"}, "file"),
                                       ({"type": "pressure"}, "value")])
def test_a_surface_load_without_its_file_or_value_names_the_key(tmp_path, load, key):
    """`[loading] type = "surface_displacement"` without `file` (or a
    pressure without `value`) was a TypeError from the constructor, exit 3;
    now one sentence naming the key, before any mesh."""
    d = case_dict("c")
    d["loading"] = load
    p = cli("run", write_case(tmp_path / "c.toml", d), "--out", tmp_path / "out")
    assert p.returncode == 2
    assert one_sentence(p, "fibrousx: error: [loading]").endswith(f": give {key}")
    assert not (tmp_path / "out").exists()


@pytest.mark.mpi
def test_a_cut_short_solution_file_is_refused_on_every_rank(tmp_path_factory):
    """Under mpirun a solution.npz cut short was a BadZipFile on each rank
    (exit 3, MPI_ABORT); now every rank raises the same UserError."""
    from mpi4py import MPI

    from fibrousx import solutions
    from fibrousx.errors import UserError

    comm = MPI.COMM_WORLD
    folder = Path(comm.bcast(str(tmp_path_factory.mktemp("cut")) if comm.rank == 0 else None, root=0))
    if comm.rank == 0:  # a zip's first local header, then nothing: what a copy stopped after 30 bytes holds
        (folder / "solution.npz").write_bytes(b"PK\x03\x04" + bytes(26))
    comm.barrier()
    with pytest.raises(UserError, match="solution.npz: not a fibrousx solution file, or cut short"):
        solutions.load(folder / "solution.npz", comm)
