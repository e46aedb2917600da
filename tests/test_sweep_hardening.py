"""Hardening of `fibrousx sweep` (issue 13, leftovers): names that collide
on case-insensitive file systems, more ranks per case than the run has,
and the command line's PETSc options in the worker processes."""

import json

import pytest
from test_failures import base, cli, write_study

from fibrousx import sweep
from fibrousx.case import CaseError
from fibrousx.cli import main


def test_case_names_differing_only_in_case_are_refused():
    study = {"name": "s", "base": base(), "cases": [{"name": "A"}, {"name": "b"}, {"name": "a"}]}
    with pytest.raises(CaseError, match="the cases 'A' and 'a' differ only in upper and lower case"):
        sweep.expand(study)


@pytest.mark.mpi
def test_more_ranks_per_case_than_ranks_is_refused(tmp_path, capsys):
    """Serially (1 rank) --ranks-per-case 2, under mpirun -n 2 3: refused on
    every rank before anything is written (it was clamped silently)."""
    from mpi4py import MPI

    size = MPI.COMM_WORLD.size
    study = write_study(tmp_path / "s.toml", {"name": "s", "base": base(), "cases": [{"name": "ok"}]})
    code = main(["sweep", str(study), "--out", str(tmp_path / "out"), "--ranks-per-case", str(size + 1)])
    assert code == 2
    if MPI.COMM_WORLD.rank == 0:
        assert capsys.readouterr().err.strip() == (
            f"fibrousx: error: --ranks-per-case {size + 1} is more than the {size} rank(s) of this run: run under "
            f"mpirun -n {size + 1} or more, or give fewer ranks per case")
    assert not (tmp_path / "out").exists()


def test_sweep_workers_take_the_command_lines_petsc_options(tmp_path):
    """`-fibrousx_snes_max_it 1` makes the case fail (one Newton iteration
    per attempt, the cut-back below the floor); it used to stay in the
    sweep's process and the case converged."""
    study = write_study(tmp_path / "s.toml", {"name": "s", "base": base(), "cases": [
        {"name": "c", "loading.strain": 0.9, "solver.initial_increment": 1.0, "solver.min_increment": 0.6}]})
    p = cli("sweep", study, "--out", tmp_path / "out", "--workers", "1", "-fibrousx_snes_max_it", "1")
    assert p.returncode == 1, p.stderr
    res = json.loads((tmp_path / "out" / "c" / "results.json").read_text())
    assert res["petsc_options_from_command_line"] == {"snes_max_it": "1"}
    assert res["status"] == "failed" and "load stepping stopped" in res["error"]


def test_a_resumed_sweep_removes_a_dead_runs_working_folder(tmp_path):
    """A case whose worker was SIGKILLed left `.c.running-<pid>@<host>-…`
    (here: the folder of a process that has ended); the resumed sweep says
    so in sweep.log and removes it, and runs the case."""
    import os
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    out = tmp_path / "out"
    stale = out / f".c.running-{pid}@{os.uname().nodename}-abcd1234"
    stale.mkdir(parents=True)
    rows = sweep.run({"name": "s", "base": base(), "cases": [{"name": "c"}]}, out, workers=1)
    assert [r["status"] for r in rows] == ["converged"]
    assert not stale.exists() and not list(out.glob(".c.running-*"))
    assert (f"{stale} is the working folder of a run (process {pid}) that ended without removing it: removed"
            in (out / "sweep.log").read_text())
