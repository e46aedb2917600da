"""A hostile new user of `fibrousx run`, `sample`, `sweep` and `network`
(session 6): each test is a finding of that round, made to fail on the code
before its fix, or a decision of the review (a study's ranks per case in a
serial run; one clean-up of working folders)."""

import os
import socket
import subprocess
import sys

import pytest
from test_failures import base, case_dict, cli, write_case

from fibrousx import sweep
from fibrousx.run import remove_working_folders


def test_working_folders_are_removed_by_one_function(tmp_path):
    """`.NAME.running-<pid>@<host>-…` folders: by default only those of a
    dead process on this host go (said in the log); ``abandoned_only=False``
    (a sweep's worker that ended) removes all of the case's, and nothing of
    another case whose name starts alike."""
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    host = socket.gethostname()
    out = tmp_path / "c"
    folders = {kind: tmp_path / f".c.running-{pid}@{where}-x1" for kind, pid, where in (
        ("dead", int(dead.stdout), host), ("alive", os.getpid(), host), ("elsewhere", int(dead.stdout), "other"))}
    other_case = tmp_path / f".c2.running-{int(dead.stdout)}@{host}-x1"
    for folder in (*folders.values(), other_case):
        folder.mkdir()
    assert remove_working_folders(out) == [folders["dead"]]
    assert folders["alive"].exists() and folders["elsewhere"].exists() and other_case.exists()
    assert sorted(remove_working_folders(out, abandoned_only=False)) == sorted([folders["alive"],
                                                                               folders["elsewhere"]])
    assert other_case.exists()


def test_a_studys_ranks_per_case_runs_serially_on_one_rank(tmp_path):
    """A study written for mpirun (`[sweep] ranks_per_case = 2`) was refused
    in a serial run, where its cases run in worker processes anyway; now each
    case runs on the one rank the run has, and sweep.log says so (serial and
    parallel results agree to round-off: tests/test_mpi.py)."""
    study = {"name": "s", "base": base(), "cases": [{"name": "c"}], "sweep": {"ranks_per_case": 2}}
    rows = sweep.run(study, tmp_path / "out", workers=1)
    assert [r["status"] for r in rows] == ["converged"]
    assert ("s: [sweep] ranks_per_case = 2, but this run has 1 rank(s): each case runs on 1"
            in (tmp_path / "out" / "sweep.log").read_text())
    assert sweep.ranks_per_case_of(study, None, 4) == 2 and sweep.ranks_per_case_of(study, 3, 4) == 3
    with pytest.raises(sweep.UserError, match="--ranks-per-case 3 is more than the 1 rank"):
        sweep.ranks_per_case_of(study, 3, 1)


def test_a_studys_ranks_per_case_is_checked_before_it_is_used(tmp_path):
    """`[sweep] ranks_per_case = "x"` was compared with the run's rank count
    before the study was checked: TypeError, exit 3; now the study's check
    names it, before anything is written."""
    from fibrousx.case import CaseError

    study = {"name": "s", "base": base(), "cases": [{"name": "c"}], "sweep": {"ranks_per_case": "x"}}
    with pytest.raises(CaseError, match=r"\[sweep\] ranks_per_case = 'x': must be an integer"):
        sweep.run(study, tmp_path / "out", workers=1)
    assert not (tmp_path / "out").exists()


def test_sample_writes_into_a_folder_it_makes(tmp_path):
    """`fibrousx sample RUN --out new/folder/s.csv` sampled, then stopped with
    an internal error (FileNotFoundError, exit 3); now the folder is made and
    the file written whole (atomically)."""
    case = write_case(tmp_path / "c.toml", case_dict("c"))
    assert cli("run", case, "--out", tmp_path / "run").returncode == 0
    (tmp_path / "p.csv").write_text("x,y,z\n2,0,0\n0,0,2\n0,0,0\n")
    p = cli("sample", tmp_path / "run", "--points", tmp_path / "p.csv", "--out", tmp_path / "new" / "folder" / "s.csv")
    assert p.returncode == 0, p.stderr
    rows = (tmp_path / "new" / "folder" / "s.csv").read_text().splitlines()
    assert rows[0] == "x,y,z,ux,uy,uz" and len(rows) == 4 and rows[3].endswith("nan,nan,nan")  # the centre: in the cell
    ux = float(rows[1].split(",")[3])
    assert -0.2 < ux < 0  # the gel at 2R follows the contracting cell (u0 = -0.2 R at R)
    assert [f.name for f in (tmp_path / "new" / "folder").iterdir()] == ["s.csv"]


def _hidden(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_a_full_disk_is_one_sentence_and_leaves_the_folder_as_it_was(tmp_path, monkeypatch):
    """On a full disk `fibrousx run` ended with an internal error (exit 3,
    results.json unwritable: OSError ENOSPC) and left its working folder, or,
    writing the ParaView files, ADIOS2 aborted the process (SIGABRT, exit 134;
    seen on a 40 kB tmpfs).  Now both are a UserError naming the folder, the
    working folder goes and an earlier run's results stay; the VTX files are
    checked against the free space before ADIOS2 writes them."""
    import errno
    import json
    import types

    import fibrousx.run
    from fibrousx.case import Case
    from fibrousx.errors import UserError

    case = Case.from_dict(case_dict("c"))
    out = tmp_path / "out"
    fibrousx.run.run(case, out, fields=False, quiet=True)
    before = (out / "results.json").read_text()
    assert json.loads(before)["status"] == "converged"

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with monkeypatch.context() as m:
        m.setattr(fibrousx.run, "write_json", full)
        with pytest.raises(UserError, match=f"cannot write to {out}: No space left on device"):
            fibrousx.run.run(case, out, fields=False, quiet=True)
    assert (out / "results.json").read_text() == before and _hidden(tmp_path) == []
    with monkeypatch.context() as m:  # the disk has 1 kB left: refused before ADIOS2 writes
        m.setattr(fibrousx.run.shutil, "disk_usage", lambda path: types.SimpleNamespace(free=1000))
        with pytest.raises(UserError, match=r"cannot write to .*: 1000 bytes free, the ParaView files need about"):
            fibrousx.run.run(case, out, quiet=True)
    assert (out / "results.json").read_text() == before and _hidden(tmp_path) == []
    assert sorted(p.name for p in out.iterdir()) == ["results.json", "run.log"]


def test_an_interrupted_network_fit_leaves_its_folder_as_it_was(tmp_path, monkeypatch):
    """`fibrousx network fit` wrote each test's files into --out as it went:
    interrupted in the shear test, --out held this run's uniaxial curve
    beside an earlier run's shear curve and fit.json.  Now the files go to a
    working folder that replaces them only when every test has ended; the
    network file beside them stays."""
    from fibrousx import cli
    from fibrousx.network import graph, io
    from fibrousx.network.sizing import Concentration

    out = tmp_path / "net"
    out.mkdir()
    net = graph.random_network(120.0, 150.0, concentration=Concentration(rho_c=3.0, r=0.25), seed=2)
    io.save(net, out / "network.json")
    (out / "shear.csv").write_text("earlier\n")
    calls = []

    def test_then_interrupt(net, section, test, args, folder, *rest):
        calls.append(test.mode)
        if len(calls) == 2:
            raise KeyboardInterrupt
        (folder / f"{test.mode}.csv").write_text("new\n")
        return {}

    monkeypatch.setattr(cli, "_network_test", test_then_interrupt)
    assert cli.main(["network", "fit", str(out / "network.json"), "--out", str(out)]) == 130
    assert calls == ["uniaxial", "shear"]
    assert sorted(p.name for p in out.iterdir()) == ["network.json", "shear.csv"]
    assert (out / "shear.csv").read_text() == "earlier\n" and _hidden(tmp_path) == []


def test_network_strain_out_of_range_names_the_option(tmp_path, capsys):
    """`fibrousx network load NET --strain 5` said "shear test: strain = 5.0"
    (after reading the network); the parser now names --strain and its range."""
    from fibrousx.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["network", "load", str(tmp_path / "none.json"), "--strain", "5"])
    assert exit_.value.code == 2
    assert capsys.readouterr().err.strip() == ("fibrousx network load: error: argument --strain: 5: must be a finite "
                                                "number in (0, 2] (see fibrousx network load --help)")
