"""Hardening of `fibrousx run` (issue 13, leftovers): misspelt PETSc options
are named, a SIGKILLed run's working folder is cleaned up by the next run,
and a case that is bad on one rank only stops every rank."""

import json
import os
import signal
import subprocess
import sys
import textwrap

from test_failures import case_dict, cli, mpirun, write_case


def test_unused_petsc_options_are_named_in_results_and_log(tmp_path):
    """`-fibrousx_ksp_tpye cg` (and a misspelt [solver.petsc] key) were accepted
    silently; now results.json and the log name them.  The correctly spelt
    option next to them is used and not named."""
    d = case_dict("c")
    d["solver"]["petsc"] = {"snes_rtoll": 1e-10}
    case = write_case(tmp_path / "c.toml", d)
    p = cli("run", case, "--out", tmp_path / "out", "--no-fields", "-fibrousx_ksp_tpye", "cg",
            "-fibrousx_snes_max_it", "30")
    assert p.returncode == 0, p.stderr
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    assert res["status"] == "converged" and res["petsc_options_unused"] == ["snes_rtoll", "ksp_tpye"]
    sentence = "PETSc did not use the option(s) -fibrousx_snes_rtoll, -fibrousx_ksp_tpye"
    assert sentence in p.stdout and sentence in (tmp_path / "out" / "run.log").read_text()


def test_a_sigkilled_runs_working_folder_is_removed_by_the_next_run(tmp_path):
    """A run killed by SIGKILL (here from its own post-processing) leaves
    `.c.running-<pid>@<host>-…`; the next run of the case says so and removes
    it.  A working folder whose process is alive (this one's) stays."""
    case = write_case(tmp_path / "c.toml", case_dict("c"))
    out = tmp_path / "out"
    script = textwrap.dedent(f"""
        import os, signal
        from fibrousx.case import Case
        from fibrousx.run import run
        run(Case.load({str(case)!r}), {str(out)!r}, fields=False,
            on_converged=lambda problem, results: os.kill(os.getpid(), signal.SIGKILL))
    """)
    killed = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True)
    assert killed.wait(timeout=300) == -signal.SIGKILL, killed.stderr.read()
    killed.stderr.close()
    left = list(tmp_path.glob(".out.running-*"))
    assert len(left) == 1 and left[0].name.startswith(f".out.running-{killed.pid}@")
    alive = tmp_path / f".out.running-{os.getpid()}@{os.uname().nodename}-keepme"
    alive.mkdir()
    p = cli("run", case, "--out", out, "--no-fields")
    assert p.returncode == 0, p.stderr
    assert f"{left[0]} is the working folder of a run (process {killed.pid}) that ended without removing it: " \
           "removed" in p.stdout
    assert sorted(tmp_path.glob(".out.running-*")) == [alive]
    assert json.loads((out / "results.json").read_text())["status"] == "converged"


ON_TWO_RANKS = textwrap.dedent("""
    import sys
    from mpi4py import MPI
    import fibrousx.cli
    rank = MPI.COMM_WORLD.rank
    sys.exit(fibrousx.cli.main([sys.argv[1], sys.argv[2 + rank], "--out", sys.argv[4], *sys.argv[5:]]))
""")


def test_a_case_bad_on_one_rank_stops_every_rank(tmp_path):
    """Under mpirun -n 2, rank 1 reads a case with chi = -1 and rank 0 a
    good one: today rank 1 exits and rank 0 waits for it forever (the
    timeout's 124); now both stop with rank 1's sentence.  Two valid but
    different cases are refused too."""
    script = tmp_path / "two.py"
    script.write_text(ON_TWO_RANKS)
    good = write_case(tmp_path / "good.toml", case_dict("c"))
    d = case_dict("c")
    d["material"]["chi"] = -1.0
    bad = write_case(tmp_path / "bad.toml", d)
    p = mpirun(script, "run", good, bad, tmp_path / "out", "--no-fields", timeout=120)
    assert p.returncode == 2, p.stderr  # 124: the timeout, a hang
    first = p.stderr.splitlines()[0]  # then mpirun's report of the exit code
    assert first == "fibrousx: error: [material] FibrousWang: chi = -1.0: must be a finite number ≥ 0", p.stderr
    assert p.stderr.count("fibrousx: error:") == 1 and "Traceback" not in p.stderr
    assert not (tmp_path / "out").exists()
    d["material"]["chi"] = 10.0
    other = write_case(tmp_path / "other.toml", d)
    p = mpirun(script, "run", good, other, tmp_path / "out", "--no-fields", timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr.splitlines()[0] == (f"fibrousx: error: {good} reads differently on ranks 0 and 1: "
                                        "give every rank the same file"), p.stderr
