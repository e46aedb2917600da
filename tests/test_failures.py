"""Failures are loud and never look like results (issue 10, sections 0, 1, 3).

Each test drives the ``fibrousx`` command as a user would and asserts the
exit code (0 done, 1 a computation failed, 2 bad input, 3 a bug), the one
sentence on stderr, what is on disk afterwards, and that no traceback
reaches the terminal.  Failed cases come from real failing runs: a load
step that cannot converge (``snes_max_it = 1`` with an increment floor
above the first cut-back).
"""

import copy
import fcntl
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

BASE = {
    "geometry": {"type": "AxisymmetricCell", "a": 1.0, "b": 1.0, "L": 8.0, "h_cell": 0.2, "growth": 0.4},
    "material": {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0, "lambda_c": 1.04, "m": 30.0},
    "loading": {"strain": 0.2},
    "solver": {"degree": 1},
}
#: overrides that make load stepping fail at once: one Newton iteration per
#: attempt, and the first cut-back (0.5) already below the floor (0.6)
FAILING = {"loading.strain": 0.9, "solver.initial_increment": 1.0, "solver.min_increment": 0.6,
           "solver.petsc": {"snes_max_it": 1}}


def case_dict(name, **overrides):
    d = copy.deepcopy(BASE)
    d["name"] = name
    for key, value in overrides.items():
        section, k = key.split(".")
        d[section][k] = value
    return d


def failing_case(name):
    return case_dict(name, **FAILING)


def toml(d, indent=""):
    """TOML text of a case or study dict (tables of scalars, lists, nested tables)."""
    def value(v):
        return json.dumps(v) if not isinstance(v, bool) else str(v).lower()

    lines, tables = [], []
    for k, v in d.items():
        (tables if isinstance(v, dict) else lines).append((k, v))
    out = [f'"{k}" = {value(v)}' if "." in k else f"{k} = {value(v)}" for k, v in lines]
    for k, v in tables:
        out.append(f"[{indent}{k}]")
        out.append(toml(v, indent=f"{indent}{k}."))
    return "\n".join(out)


def write_case(path, d):
    path.write_text(toml({"schema": 2, **d}) + "\n")
    return path


def cli(*args, cwd=None, timeout=300, env=None):
    return subprocess.run([sys.executable, "-m", "fibrousx.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env=env)


def one_sentence(p, start):
    """stderr is one line that starts with ``start`` and holds no traceback."""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(start), p.stderr
    assert "Traceback" not in p.stderr + p.stdout
    return lines[0]


# -- section 0: three kinds of ending -------------------------------------------------------------

def test_failed_run_exits_1_and_records_the_failure(tmp_path):
    p = cli("run", write_case(tmp_path / "bad.toml", failing_case("bad")), "--out", tmp_path / "out")
    assert p.returncode == 1
    line = one_sentence(p, "fibrousx: failed: bad: load stepping stopped")
    assert str(tmp_path / "out" / "results.json") in line
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    assert res["status"] == "failed" and "load stepping stopped" in res["error"] and "measures" not in res
    assert "FAILED" in (tmp_path / "out" / "run.log").read_text()
    assert not (tmp_path / "out" / "displacement.bp").exists()


@pytest.mark.parametrize("content, says", [
    ("name = 'x'\n[geometry\n", "cannot be read"),  # truncated TOML
    (None, "no such file"),
])
def test_bad_case_file_exits_2_with_one_sentence(tmp_path, content, says):
    path = tmp_path / "case.toml"
    if content is not None:
        path.write_text(content)
    p = cli("run", path, "--out", tmp_path / "out")
    assert p.returncode == 2
    assert says in one_sentence(p, f"fibrousx: error: {path}")
    assert not (tmp_path / "out").exists()


def test_a_bug_exits_3_and_its_traceback_is_in_run_log(tmp_path):
    """A bug (here: a measure that raises ZeroDivisionError) is not a user
    error: exit 3, a short message naming run.log, the traceback there."""
    case = write_case(tmp_path / "ok.toml", case_dict("ok"))
    code = textwrap.dedent(f"""
        import sys
        import fibrousx.run
        def broken(case, problem):
            return 1 / 0
        fibrousx.run.measure = broken
        from fibrousx.cli import main
        sys.exit(main(["run", {str(case)!r}, "--out", {str(tmp_path / "out")!r}]))
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 3
    line = one_sentence(p, "fibrousx: internal error (a bug), ZeroDivisionError: division by zero")
    assert line.endswith(str(tmp_path / "out" / "run.log"))
    log = (tmp_path / "out" / "run.log").read_text()
    assert "Traceback (most recent call last)" in log and "return 1 / 0" in log
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    assert res["status"] == "failed" and res["error"] == "ZeroDivisionError: division by zero"


def test_a_bug_outside_a_run_names_its_own_log_file(tmp_path):
    """Commands without a run folder put the traceback under $XDG_CACHE_HOME."""
    code = textwrap.dedent(f"""
        import sys
        import fibrousx.report
        def broken(d):
            raise KeyError("oops")
        fibrousx.report.write = broken
        from fibrousx.cli import main
        sys.exit(main(["report", {str(tmp_path)!r}]))
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")})
    assert p.returncode == 3
    line = one_sentence(p, "fibrousx: internal error (a bug), KeyError: 'oops'; the traceback is in ")
    log = Path(line.rsplit(" ", 1)[-1])
    assert log.parent == tmp_path / "cache" / "fibrousx" and 'raise KeyError("oops")' in log.read_text()


# -- section 3: nothing lost or left stale --------------------------------------------------------

def test_failed_rerun_moves_converged_results_aside(tmp_path):
    out = tmp_path / "out"
    assert cli("run", write_case(tmp_path / "ok.toml", case_dict("same")), "--out", out).returncode == 0
    first = (out / "results.json").read_text()
    p = cli("run", write_case(tmp_path / "bad.toml", failing_case("same")), "--out", out)
    assert p.returncode == 1
    assert f"the earlier converged results of {out} are kept in {out}.previous" in p.stdout
    assert (tmp_path / "out.previous" / "results.json").read_text() == first
    assert (tmp_path / "out.previous" / "displacement.bp").exists()
    # what is in out comes from one run: failed results, its log, no fields
    assert json.loads((out / "results.json").read_text())["status"] == "failed"
    assert "[same] FAILED" in (out / "run.log").read_text() and not (out / "displacement.bp").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml", "ok.toml", "out", "out.previous"]


def test_converged_rerun_replaces_the_old_folder(tmp_path):
    out = tmp_path / "out"
    assert cli("run", write_case(tmp_path / "ok.toml", case_dict("c")), "--out", out).returncode == 0
    assert (out / "displacement.bp").is_dir()  # fields of the first run
    log_first = (out / "run.log").read_text()
    assert cli("run", tmp_path / "ok.toml", "--out", out, "--no-fields").returncode == 0
    assert not (out / "displacement.bp").exists() and (out / "run.log").read_text().count("meshing") == 1
    assert (out / "run.log").read_text() != log_first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.toml", "out"]


@pytest.mark.parametrize("command", ["run", "invert"])
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_interrupt_inside_a_petsc_callback_is_an_interrupt(tmp_path, sig, command):
    """A signal that arrives while SNES assembles a residual (PETSc turns the
    callback's exception into its own error code) ends the run, or the
    inversion's forward solve, as an interrupt: exit 128 + signal, no results
    installed, no working folder left (before: exit 3, "internal error (a
    bug), Error: error code -1"; for invert until this round)."""
    out = tmp_path / "out"
    case = write_case(tmp_path / "ok.toml", case_dict("c"))
    extra = []
    if command == "invert":  # beads in the matrix (their values do not matter: the first forward solve is stopped)
        beads = tmp_path / "beads.csv"
        rows = [f"{2 + 0.2 * k},0,{0.1 * k},0,0,0" for k in range(10)]
        beads.write_text("# units: R\nx,y,z,ux,uy,uz\n" + "\n".join(rows) + "\n")
        extra = ["--beads", str(beads)]
    args = [command, str(case), *extra, "--out", str(out)] + (["--no-fields"] if command == "run" else [])
    code = textwrap.dedent(f"""
        import os, sys
        import fibrousx.solver
        calls = []
        residual = fibrousx.solver.NewtonSolver._residual
        def interrupted(self, *args):
            calls.append(1)
            if len(calls) == 3:
                os.kill(os.getpid(), {int(sig)})
            return residual(self, *args)
        fibrousx.solver.NewtonSolver._residual = interrupted
        from fibrousx.cli import main
        sys.exit(main({args!r}))
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 128 + sig, p.stderr
    assert "interrupted" in p.stderr and "internal error" not in p.stderr, p.stderr
    assert sorted(q.name for q in tmp_path.iterdir()) == sorted(["ok.toml"] + (["beads.csv"] if extra else []))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_interrupted_rerun_keeps_the_earlier_results(tmp_path, sig):
    """SIGTERM or Ctrl-C during a rerun: the earlier results stay byte for
    byte, and no working folder is left behind."""
    out = tmp_path / "out"
    case = write_case(tmp_path / "ok.toml", case_dict("c"))
    assert cli("run", case, "--out", out, "--no-fields").returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    code = textwrap.dedent(f"""
        import sys, time
        import fibrousx.problem
        def slow(self, report=None, **stepping):
            print("solving", flush=True)
            time.sleep(60)
        fibrousx.problem.CellProblem.solve = slow
        from fibrousx.cli import main
        sys.exit(main(["run", {str(case)!r}, "--out", {str(out)!r}, "--no-fields"]))
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert "solving" in proc.stdout.readline() + proc.stdout.readline() + proc.stdout.readline()
    assert len(list(tmp_path.glob(".out.running-*"))) == 1  # the rerun works beside out
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 128 + sig and "Traceback" not in stderr, stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.toml", "out"]


@pytest.mark.parametrize("name", ["../escaped", "/abs/olute", "a/b", "..", ""])
def test_case_name_is_no_path(tmp_path, name):
    """The default output folder output/<name> stays inside output/."""
    p = cli("run", write_case(tmp_path / "case.toml", case_dict(name)), cwd=tmp_path)
    assert p.returncode == 2
    assert "name" in one_sentence(p, "fibrousx: error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml"]


def test_solver_options_petsc_refuses_are_bad_input(tmp_path):
    """An unknown KSP type in the case file or on the command line: exit 2 with
    PETSc's reason, nothing written, no working folder left (before: exit 3,
    "internal error (a bug)", and under mpirun an MPI_ABORT and a hidden
    .out.running-* folder on every attempt)."""
    bad = case_dict("c")
    bad["solver"]["petsc"] = {"ksp_type": "nosuchksp"}
    case = write_case(tmp_path / "bad.toml", bad)
    p = cli("run", case, "--out", tmp_path / "out")
    assert p.returncode == 2 and "nosuchksp" in one_sentence(p, "fibrousx: error: PETSc refused")
    ok = write_case(tmp_path / "ok.toml", case_dict("c"))
    p = cli("run", ok, "--out", tmp_path / "out", "-fibrousx_ksp_type", "nosuch")
    assert p.returncode == 2 and "nosuch" in one_sentence(p, "fibrousx: error: PETSc refused")
    assert sorted(q.name for q in tmp_path.iterdir()) == ["bad.toml", "ok.toml"]


def test_solver_options_petsc_refuses_under_mpirun(tmp_path):
    bad = case_dict("c")
    bad["solver"]["petsc"] = {"ksp_type": "nosuchksp"}
    case = write_case(tmp_path / "bad.toml", bad)
    p = mpirun("-m", "fibrousx.cli", "run", case, "--out", tmp_path / "out")
    assert p.returncode == 2 and "nosuchksp" in p.stderr and "MPI_ABORT" not in p.stderr + p.stdout, p.stderr
    assert sorted(q.name for q in tmp_path.iterdir()) == ["bad.toml"]


def test_output_folder_that_is_a_file_or_foreign(tmp_path):
    case = write_case(tmp_path / "ok.toml", case_dict("c"))
    (tmp_path / "file").write_text("x")
    p = cli("run", case, "--out", tmp_path / "file")
    assert p.returncode == 2 and "is a file" in one_sentence(p, "fibrousx: error: ")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("precious")
    p = cli("run", case, "--out", tmp_path / "mine")
    assert p.returncode == 2 and "not a fibrousx run" in one_sentence(p, "fibrousx: error: ")
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "precious"
    # a user's file in an earlier run's folder: refused too (before: deleted by the rerun, exit 0)
    assert cli("run", case, "--out", tmp_path / "run", "--no-fields").returncode == 0
    (tmp_path / "run" / "notes.txt").write_text("mine")
    p = cli("run", case, "--out", tmp_path / "run", "--no-fields")
    assert p.returncode == 2 and "notes.txt" in one_sentence(p, "fibrousx: error: ")
    assert (tmp_path / "run" / "notes.txt").read_text() == "mine"


def write_study(path, study):
    """A study file: name, [base], [grid] and [[cases]] as fibrousx.sweep reads them."""
    text = [f"name = {json.dumps(study['name'])}", toml({"base": study["base"]})]
    if "grid" in study:
        text.append("[grid]\n" + "\n".join(f'"{k}" = {json.dumps(v)}' for k, v in study["grid"].items()))
    for entry in study.get("cases", []):
        text.append("[[cases]]\n" + "\n".join(
            f'"{k}" = {json.dumps(v)}' if not isinstance(v, dict) else
            f'"{k}" = {{ {", ".join(f"{a} = {json.dumps(b)}" for a, b in v.items())} }}' for k, v in entry.items()))
    path.write_text("\n".join(text) + "\n")
    return path


def base():
    return {k: v for k, v in case_dict("base").items() if k != "name"}


def test_sweep_with_a_failed_case_exits_1_and_resumes_past_corrupt_results(tmp_path):
    study = write_study(tmp_path / "s.toml", {"name": "s", "base": base(),
                                              "cases": [{"name": "ok"}, {"name": "bad", **FAILING}]})
    out = tmp_path / "out"
    p = cli("sweep", study, "--out", out, "--workers", "2")
    assert p.returncode == 1
    line = one_sentence(p, "fibrousx: failed: 1 of 2 cases of s failed: bad")
    assert str(out / "table.csv") in line
    assert json.loads((out / "bad" / "results.json").read_text())["status"] == "failed"
    # a truncated results.json does not block the resume: the case runs again, with a message
    text = (out / "ok" / "results.json").read_text()
    (out / "ok" / "results.json").write_text(text[: len(text) // 2])
    p = cli("sweep", study, "--out", out, "--workers", "2")
    assert p.returncode == 1
    assert f"{out / 'ok' / 'results.json'}: cannot be read" in p.stdout and "the case is run again" in p.stdout
    assert "1 of 2 cases already done" in p.stdout  # bad is final for its parameters
    assert json.loads((out / "ok" / "results.json").read_text())["status"] == "converged"


def test_sweep_refuses_duplicate_case_names(tmp_path):
    study = write_study(tmp_path / "s.toml", {"name": "s", "base": base(),
                                              "cases": [{"name": "x", "material.chi": 1.0},
                                                        {"name": "x", "material.chi": 2.0}]})
    p = cli("sweep", study, "--out", tmp_path / "out")
    assert p.returncode == 2
    assert "more than one case is named 'x'" in one_sentence(p, "fibrousx: error: ")
    assert not (tmp_path / "out").exists()


def test_second_sweep_in_the_same_folder_is_refused(tmp_path):
    study = write_study(tmp_path / "s.toml", {"name": "s", "base": base(), "cases": [{"name": "ok"}]})
    (tmp_path / "out").mkdir()
    with open(tmp_path / "out" / ".lock", "a+") as fh:  # another sweep holds the folder
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fh.write("12345")
        fh.flush()
        p = cli("sweep", study, "--out", tmp_path / "out")
    assert p.returncode == 2
    assert "is in use by another sweep (process 12345)" in one_sentence(p, f"fibrousx: error: {tmp_path / 'out'}")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [".lock"]


def _children(pid, command="spawn_main"):
    """The child processes of ``pid`` that run ``command`` (by default the
    sweep's pool workers; a forked child still runs its parent's command line
    until it execs)."""
    def runs(child):
        try:
            return command in Path(f"/proc/{child}/cmdline").read_text().replace("\0", " ")
        except FileNotFoundError:
            return False
    try:
        kids = [int(c) for t in Path(f"/proc/{pid}/task").iterdir() for c in (t / "children").read_text().split()]
    except FileNotFoundError:
        return []
    return [c for c in kids if runs(c)]


def _alive(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killing_the_sweep_stops_its_workers(tmp_path, sig):
    cases = [{"name": f"c{i}", "geometry.h_cell": 0.05} for i in range(3)]
    study = write_study(tmp_path / "s.toml", {"name": "s", "base": base(), "cases": cases})
    proc = subprocess.Popen([sys.executable, "-m", "fibrousx.cli", "sweep", str(study), "--out", str(tmp_path / "out"),
                             "--workers", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while not list((tmp_path / "out").glob(".c*.running-*")) and time.time() < deadline:
        time.sleep(0.1)  # a case has started
    workers = _children(proc.pid)
    assert len(workers) == 2
    proc.send_signal(sig)
    assert proc.wait(timeout=30) in (-signal.SIGKILL, 128 + signal.SIGTERM)  # the sweep stopped, it did not finish
    deadline = time.time() + 10
    while any(map(_alive, workers)) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(map(_alive, workers)), "a worker outlived the sweep"
    # the interrupted cases left neither results nor working folders
    assert not list((tmp_path / "out").glob("c*/results.json"))
    time.sleep(1)
    assert not list((tmp_path / "out").glob(".c*.running-*"))


# -- section 3 under MPI: errors agreed on by every rank ------------------------------------------

def mpirun(*args, timeout=180):
    return subprocess.run(["timeout", str(timeout), "mpirun", "-n", "2", sys.executable, *map(str, args)],
                          capture_output=True, text=True)


def test_unwritable_output_under_mpirun_does_not_hang(tmp_path):
    """Only rank 0 creates the folder; every rank learns of its failure."""
    case = write_case(tmp_path / "ok.toml", case_dict("c"))
    tic = time.perf_counter()
    p = mpirun("-m", "fibrousx.cli", "run", case, "--out", "/proc/forbidden/out")
    assert p.returncode == 2, p.stderr  # 124 would be the timeout
    assert p.stderr.count("fibrousx: error: cannot create the output folder /proc/forbidden/out") == 1
    assert "Traceback" not in p.stderr + p.stdout
    print(f"refused in {time.perf_counter() - tic:.1f} s")


def test_callback_failing_on_one_rank_under_mpirun(tmp_path):
    """A study's post-processing that raises on rank 1 only: every rank
    stops (no hang), the run is recorded as failed and rank 1's traceback
    is in run.log; the command exits 3."""
    script = tmp_path / "script.py"
    script.write_text(textwrap.dedent(f"""
        import sys
        from mpi4py import MPI
        import fibrousx.cli, fibrousx.run
        plain = fibrousx.run.run
        def run(case, out, **kw):
            def post(problem, results):
                if MPI.COMM_WORLD.rank == 1:
                    raise RuntimeError("post-processing failed on rank 1")
            return plain(case, out, on_converged=post, **kw)
        fibrousx.run.run = run
        sys.exit(fibrousx.cli.main(["run", {str(write_case(tmp_path / "ok.toml", case_dict("c")))!r},
                                    "--out", {str(tmp_path / "out")!r}, "--no-fields"]))
    """))
    p = mpirun(script)
    assert p.returncode == 3, p.stderr
    assert "RuntimeError: post-processing failed on rank 1" in p.stderr and "Traceback" not in p.stderr
    log = (tmp_path / "out" / "run.log").read_text()
    assert "[rank 1]" in log and 'raise RuntimeError("post-processing failed on rank 1")' in log
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    assert res["status"] == "failed" and "rank 1 failed: RuntimeError" in res["error"]


def test_sweep_under_mpirun_exits_1_on_a_failed_case(tmp_path):
    study = write_study(tmp_path / "s.toml", {"name": "s", "base": base(),
                                              "cases": [{"name": "ok"}, {"name": "bad", **FAILING}]})
    p = mpirun("-m", "fibrousx.cli", "sweep", study, "--out", tmp_path / "out")
    assert p.returncode == 1, p.stderr
    assert p.stderr.count("fibrousx: failed: 1 of 2 cases of s failed: bad") == 1
    statuses = {d.name: json.loads((d / "results.json").read_text())["status"]
                for d in (tmp_path / "out").iterdir() if (d / "results.json").exists()}
    assert statuses == {"ok": "converged", "bad": "failed"}


# -- section 1: failures are never shown as results -----------------------------------------------

FIG5_WITH_A_FAILING_MATERIAL = textwrap.dedent("""
    import sys
    from fibrousx.studies import fig5
    shipped = fig5.study_file
    def small(name, quick):  # two gels, coarse meshes; the neo-Hookean cases cannot converge
        s = shipped(name, True)
        s["grid"] = {"geometry.H": [2 / 3, 10 / 3]}
        s["base"]["geometry"].update(h_cell=0.1, growth=0.4)
        for entry in s["cases"]:
            if entry["name"] == "neo-Hookean":
                entry.update({FAILING})
        return s
    fig5.study_file = small
    from fibrousx.cli import main
    sys.exit(main(["reproduce", "fig5", "--out", sys.argv[1]]))
""").replace("{FAILING}", repr({k: v for k, v in FAILING.items() if k != "loading.strain"}))


@pytest.fixture(scope="module")
def reproduction_with_failed_cases(tmp_path_factory):
    """`fibrousx reproduce fig5` where every neo-Hookean case fails (a real
    failing load stepping), then `fibrousx report` of that folder."""
    out = tmp_path_factory.mktemp("reproduction")
    made = subprocess.run([sys.executable, "-c", FIG5_WITH_A_FAILING_MATERIAL, str(out)], capture_output=True,
                          text=True, timeout=600)
    report = cli("report", out)
    return out, made, report


def test_reproduce_with_failed_cases_exits_1_after_writing(reproduction_with_failed_cases):
    from fibrousx import studies
    from fibrousx.results import Failed

    out, made, _ = reproduction_with_failed_cases
    assert made.returncode == 1, made.stderr
    line = one_sentence(made, "fibrousx: failed: 2 case(s) failed: ")
    for name in ("neo-Hookean_H=0.666667", "neo-Hookean_H=3.33333"):
        assert f"fig5: {name} (load stepping stopped" in line
    res = studies.load("fig5", out / "fig5")
    assert [v.failed for v in res.X_c["neo-Hookean"]] == ["neo-Hookean_H=0.666667", "neo-Hookean_H=3.33333"]
    assert all(isinstance(v, Failed) for v in res.X_c["neo-Hookean"])
    assert all(isinstance(v, float) for v in res.X_c["linear"])
    for name in ("fig5g_surface_profiles.png", "fig5h_sensing_distance.png", "fig5af_contours.png"):
        assert (out / "fig5" / name).stat().st_size > 10_000  # what converged is drawn


def test_report_shows_failed_cases_as_failed_and_exits_1(reproduction_with_failed_cases):
    out, _, p = reproduction_with_failed_cases
    assert p.returncode == 1
    line = one_sentence(p, "fibrousx: failed: the report shows 2 failed case(s): ")
    assert "fig5: neo-Hookean_H=3.33333 (load stepping stopped" in line
    md = (out / "report.md").read_text()
    page = (out / "report.html").read_text()
    rows = [r for r in md.splitlines() if r.startswith("| 5")]
    neo = [r for r in rows if "strain-hardening" in r.split("|")[2]]
    assert len(neo) == 3  # 5g, 5h and the qualitative 5g–h claim
    # each row fed by a failed case shows it failed, with its error, no number in its place and no verdict
    for row in neo:
        cols = [c.strip() for c in row.split("|")]  # '', figure, claim, paper, ours, error bar, verdict, note, ''
        ours, verdict, note = cols[4], cols[6], cols[7]
        assert "FAILED (neo-Hookean_H=" in ours and verdict == "not comparable", row
        assert "FAILED neo-Hookean_H=" in note and "load stepping stopped at load factor 0" in note, row
    assert "FAILED (neo-Hookean_H=0.666667)" in page and "nan" not in md.lower()


def test_beyond_the_domain_only_where_measured(reproduction_with_failed_cases):
    """'beyond the domain' is printed for a censored value only: with the
    disc's edge clamped (the default, NOTES 9) the fibrous surface profile
    falls below 0.1 before r = L, so Fig. 5's X_c is a number and no Fig. 5
    row says "beyond the domain"."""
    from fibrousx import studies

    out, _, _ = reproduction_with_failed_cases
    md = (out / "report.md").read_text()
    res = json.loads((out / "fig5" / "cases" / "fibrous_H=3.33333" / "results.json").read_text())
    prof = res["measures"]["profile_surface"]
    assert min(prof["u_over_u0"]) < 0.1  # measured: below the level before the clamped edge
    assert isinstance(res["measures"]["X_c_over_R"], float) and 5 < res["measures"]["X_c_over_R"] < 10
    fig5 = studies.load("fig5", out / "fig5").X_c
    assert isinstance(fig5["fibrous"][-1], float)
    assert not [r for r in md.splitlines() if r.startswith("| 5") and "beyond the domain" in r]


def test_study_whose_contour_case_fails_reports_it(tmp_path):
    """Fig. 3a-d draws each panel; a failing case is recorded, not a KeyError."""
    from fibrousx.results import Failed
    from fibrousx.studies import fig3

    study = {"name": "s", "base": base(), "cases": [{"name": "contour_ok"}, {"name": "contour_bad", **FAILING}]}
    panels = fig3.contour_panels(study, tmp_path, lambda overrides: True, lambda s: s.name)
    assert isinstance(panels["contour_ok"].X_t, float) and panels["contour_ok"].X_t > 1.0
    bad = panels["contour_bad"].X_t
    assert isinstance(bad, Failed) and bad.failed == "contour_bad" and "load stepping stopped" in bad.error
    fig3.plot_panels(tmp_path / "panels.png", panels)
    assert (tmp_path / "panels.png").stat().st_size > 10_000


def test_report_of_truncated_study_results_is_one_sentence(tmp_path):
    (tmp_path / "fig2").mkdir()
    (tmp_path / "fig2" / "results.json").write_text('{"study": "fig2", "cases": {"linear": {"range_')
    p = cli("report", tmp_path)
    assert p.returncode == 2
    assert "cannot be read" in one_sentence(p, f"fibrousx: error: {tmp_path / 'fig2' / 'results.json'}")
    assert not (tmp_path / "report.md").exists()
    for args, says in (((tmp_path / "nothing",), "no such folder"), ((tmp_path / "fig2",), "no study results")):
        p = cli("report", *args)
        assert p.returncode == 2 and says in one_sentence(p, "fibrousx: error: ")


def test_report_never_prints_a_missing_or_nan_measure_as_a_number(tmp_path):
    import numpy as np

    from fibrousx.studies import fig7

    nan = np.array([np.nan])
    (tmp_path / "fig7").mkdir()
    fig7.Result(quick=True, material={}, strain=nan, total_stress=nan, bulk_stress=nan, fibre_stress=nan,
                fibre_share_of_stress_at_5_percent=float("nan"), matrix_u_over_u0_at_10R=None,
                matrix_range_10_percent=float("nan"), matrix_range_10_percent_error=None, matrix_field=None,
                substrate_X_c=None, substrate_X_c_error=None, substrate_X_over_R=None, substrate_u_over_u0=None,
                failed={}).save(tmp_path / "fig7")
    p = cli("report", tmp_path)
    assert p.returncode == 0, p.stderr
    rows = [r for r in (tmp_path / "report.md").read_text().splitlines() if r.startswith("| 7")]
    assert len(rows) == 2
    assert "exponential NaN (no value)" in rows[0] and "exponential missing" in rows[1]
    assert all(r.split("|")[6].strip() == "not comparable" for r in rows)


def test_a_case_that_kills_its_worker_is_recorded_as_failed(tmp_path):
    """A case whose process dies (a crash, the out-of-memory killer: here a
    SIGKILL injected through sitecustomize) is a failed case once it has
    killed its worker when run alone too; the cases that shared the pool
    with it converge, and the sweep exits 1."""
    (tmp_path / "inject").mkdir()
    (tmp_path / "inject" / "sitecustomize.py").write_text(textwrap.dedent("""
        import os, signal
        import fibrousx.run
        plain = fibrousx.run.measure
        def measure(case, problem):
            if case.name == "crash":
                os.kill(os.getpid(), signal.SIGKILL)
            return plain(case, problem)
        fibrousx.run.measure = measure
    """))
    study = write_study(tmp_path / "s.toml", {"name": "s", "base": base(),
                                              "cases": [{"name": n} for n in ("ok1", "crash", "ok2")]})
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path / "inject"), os.environ.get("PYTHONPATH", "")])}
    p = cli("sweep", study, "--out", tmp_path / "out", "--workers", "2", env=env)
    assert p.returncode == 1, p.stderr
    assert p.stderr.startswith("fibrousx: failed: 1 of 3 cases of s failed: crash") and "Traceback" not in p.stderr
    res = json.loads((tmp_path / "out" / "crash" / "results.json").read_text())
    assert res["status"] == "failed" and res["error"].startswith("its worker process died")
    for name in ("ok1", "ok2"):
        assert json.loads((tmp_path / "out" / name / "results.json").read_text())["status"] == "converged"
    assert not list((tmp_path / "out").glob(".*.running-*"))


def test_a_worker_killed_from_outside_reruns_its_case(tmp_path):
    """A worker killed once from outside (not by its case) breaks the pool;
    the case it was running runs again alone and converges."""
    study = write_study(tmp_path / "s.toml", {"name": "s", "base": base(),
                                              "cases": [{"name": "killed", "geometry.h_cell": 0.05}]})
    proc = subprocess.Popen([sys.executable, "-m", "fibrousx.cli", "sweep", str(study), "--out", str(tmp_path / "out")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not list((tmp_path / "out").glob(".killed.running-*")) and time.time() < deadline:
        time.sleep(0.05)
    os.kill(_children(proc.pid)[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    assert json.loads((tmp_path / "out" / "killed" / "results.json").read_text())["status"] == "converged"
    assert not list((tmp_path / "out").glob(".killed.running-*"))


def test_a_bug_on_one_rank_inside_collective_code_ends_every_rank(tmp_path):
    """The safety net behind the agreed checks: a bug raised on rank 1 while
    rank 0 waits in a collective (the measures) ends the job through
    MPI.Abort with exit code 3 and the log named, instead of hanging."""
    script = tmp_path / "script.py"
    script.write_text(textwrap.dedent(f"""
        import sys
        from mpi4py import MPI
        import fibrousx.cli, fibrousx.run
        plain = fibrousx.run.measure
        def measure(case, problem):
            if MPI.COMM_WORLD.rank == 1:
                raise ZeroDivisionError("a bug on rank 1")
            return plain(case, problem)
        fibrousx.run.measure = measure
        sys.exit(fibrousx.cli.main(["run", {str(write_case(tmp_path / "ok.toml", case_dict("c")))!r},
                                    "--out", {str(tmp_path / "out")!r}, "--no-fields"]))
    """))
    p = mpirun(script, timeout=120)
    assert p.returncode == 3, p.stderr  # 124: the timeout, a hang
    message = next((line for line in p.stderr.splitlines() if line.startswith("fibrousx: ")), p.stderr + p.stdout)
    assert message.startswith("fibrousx: internal error (a bug), ZeroDivisionError: a bug on rank 1; "
                              "the traceback is in ")
    log = Path(message.rsplit(" ", 1)[-1])
    assert 'raise ZeroDivisionError("a bug on rank 1")' in log.read_text()
    assert not (tmp_path / "out").exists()  # nothing half-done stands as results


def test_a_bug_in_one_case_of_a_sweep_exits_3(tmp_path):
    """The sweep goes on past a case that hits a bug (a measure raising in
    the worker process, injected through sitecustomize), records it with its
    traceback, and exits 3 naming the case."""
    (tmp_path / "inject").mkdir()
    (tmp_path / "inject" / "sitecustomize.py").write_text(textwrap.dedent("""
        import fibrousx.run
        plain = fibrousx.run.measure
        def measure(case, problem):
            if case.name == "buggy":
                raise ZeroDivisionError("injected bug")
            return plain(case, problem)
        fibrousx.run.measure = measure
    """))
    study = write_study(tmp_path / "s.toml", {"name": "s", "base": base(),
                                              "cases": [{"name": "ok"}, {"name": "buggy"}]})
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path / "inject"), os.environ.get("PYTHONPATH", "")])}
    p = cli("sweep", study, "--out", tmp_path / "out", env=env)
    assert p.returncode == 3, p.stderr
    line = one_sentence(p, "fibrousx: internal error (a bug) in 1 of 2 cases of s: buggy; the tracebacks are in ")
    assert line.endswith(f"{tmp_path / 'out'}/<case>/run.log")
    assert 'raise ZeroDivisionError("injected bug")' in (tmp_path / "out" / "buggy" / "run.log").read_text()
    assert json.loads((tmp_path / "out" / "ok" / "results.json").read_text())["status"] == "converged"
