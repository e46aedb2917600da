"""Parameter sweeps: many cases from one study, run concurrently, resumable.

A study is a base case plus a grid (Cartesian product) or a list of
overrides of dotted case keys::

    name = "fig3e"
    [base]                      # a case, as in fibrousx.case
    ...
    [grid]
    "geometry.alpha" = [0.0, 0.4, 0.6667]
    "loading.beta" = [0.0, 1.0]

and/or ``[[cases]]`` tables of overrides (each combined with every grid
point), and a ``[quick]`` table of overrides for ``--quick``.  Each case runs in ``OUT/<case>/`` (a case name is one
folder name: two cases never share a folder and none is written outside
OUT); a case whose results.json holds a final result (converged or failed)
for the same parameters (case hash) is skipped, so an interrupted sweep
resumes where it stopped (see :func:`fibrousx.run.run`: a case folder is
replaced only when its run ends) and a changed case reruns; an unreadable
results.json is reported and its case rerun.  A failed case is recorded
with its error and the sweep goes on.  Cases run on a pool of ``workers``
processes (which end with the sweep's process), or, under
``mpirun -n N``, on sub-communicators of ``ranks_per_case`` ranks (a
study's ``[sweep] ranks_per_case`` as far as the run has ranks, so
serially one rank per case; ``--ranks-per-case`` beyond them is refused).  A lock
file ``OUT/.lock`` keeps a second sweep out of the same folder.
``OUT/table.csv`` has one row per case: parameters, measures, status, time;
``OUT/sweep.log`` the sweep's progress and errors.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import ctypes
import fcntl
import io
import itertools
import json
import logging
import math
import multiprocessing
import os
import signal
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from fibrousx import errors, petsc_options, validation
from fibrousx.case import SECTIONS, Case, CaseError, section_keys
from fibrousx.errors import UserError
from fibrousx.results import (
    UnreadableResults,
    atomic_write_text,
    is_censored,
    read_document,
    read_status,
    source_digest,
)
from fibrousx.run import agree, case_folder, log_file, record, remove_working_folders

log = logging.getLogger(__name__)


STUDY_KEYS = ("name", "base", "grid", "cases", "sweep", "quick")
SWEEP_KEYS = ("workers", "ranks_per_case")


def _set(d, dotted, value):
    keys = dotted.split(".")
    for k in keys[:-1]:
        d = d.setdefault(k, {})
    d[keys[-1]] = value


def _label(overrides):
    return "_".join(f"{k.split('.')[-1]}={v:g}" if isinstance(v, float) else f"{k.split('.')[-1]}={v}"
                    for k, v in overrides.items()) or "base"


def _check_overrides(where, overrides: dict, base: dict):
    """Check that every dotted key of ``overrides`` (key → its values) names a
    key of the case: ``section.key``, ``solver.petsc.option``, or a whole
    section given as a table; names are checked against the base's section
    as these overrides change it (its type, or all of it)."""
    merged = copy.deepcopy(base)
    for key, values in overrides.items():
        parts = key.split(".")
        whole = len(parts) == 1 and all(isinstance(v, dict) for v in values)
        nested = len(parts) == 3 and parts[:2] == ["solver", "petsc"]
        if (len(parts) != 2 and not nested and not whole) or parts[0] not in SECTIONS[1:] or not all(parts):
            raise CaseError(f"{where} {key!r}: a key is section.key, solver.petsc.option or a whole section "
                            f"given as a table, the section one of {', '.join(SECTIONS[1:])}")
        if whole:
            merged[key] = values[0]
        elif parts[1] == "type" and isinstance(merged.get(parts[0]), dict):
            merged[parts[0]]["type"] = values[0]
    for key in overrides:
        parts = key.split(".")
        allowed = section_keys(parts[0], merged.get(parts[0], {}))
        if len(parts) == 2 and allowed is not None and parts[1] not in allowed:
            raise CaseError(f"{where} {key!r} names nothing: [{parts[0]}] has {', '.join(allowed)}")


def _grid_and_cases(study) -> tuple[list[dict], list[dict]]:
    """A study's grid points and [[cases]] entries, checked: the grid is a
    table of dotted keys with non-empty lists of values, the cases a
    non-empty list of tables with a file-safe name, every key naming a key
    of the base case."""
    base = study["base"]
    points: list[dict] = [{}]
    if "grid" in study:
        grid = validation.table("[grid]", study["grid"], CaseError)
        if not grid:
            raise CaseError("[grid] is empty: give dotted keys with lists of values, e.g. \"loading.beta\" = [0, 1]")
        for key, values in grid.items():
            if not isinstance(values, list) or not values:
                raise CaseError(f"[grid] {key!r} = {validation.show(values)}: must be a non-empty list of values")
        _check_overrides("[grid]", grid, base)
        points = [dict(zip(grid, values)) for values in itertools.product(*grid.values())]
    entries: list[dict] = [{}]
    if "cases" in study:
        entries = study["cases"]
        if not isinstance(entries, list) or not entries:
            raise CaseError(f"[[cases]] = {validation.show(entries)}: must be a non-empty list of tables")
        for i, entry in enumerate(entries, start=1):
            validation.table(f"[[cases]] entry {i}", entry, CaseError)
            if "name" in entry:
                validation.file_name(f"[[cases]] entry {i} name", entry["name"], CaseError)
            _check_overrides(f"[[cases]] entry {i}", {k: [v] for k, v in entry.items() if k != "name"}, base)
    return points, entries


def _check_study(study):
    """The study's own tables: known keys, a file-safe name, [base], [sweep], [quick]."""
    validation.table("a study", study, CaseError)
    unknown = set(study) - set(STUDY_KEYS)
    if unknown:
        raise CaseError(f"study: unknown key(s) {', '.join(sorted(unknown))}; allowed: {', '.join(STUDY_KEYS)}")
    if "name" in study:
        validation.file_name("study name", study["name"], CaseError)
    if "base" not in study:
        raise CaseError("study: missing [base] case")
    validation.table("[base]", study["base"], CaseError)
    if "grid" not in study and "cases" not in study:
        raise CaseError("study: give a [grid], [[cases]] or both")
    settings = validation.table("[sweep]", study.get("sweep", {}), CaseError)
    for key, value in settings.items():
        if key not in SWEEP_KEYS:
            raise CaseError(f"[sweep] {key!r}: unknown key; allowed: {', '.join(SWEEP_KEYS)}")
        validation.check("[sweep]", key, value, int, lo=1, error=CaseError)
    quick = validation.table("[quick]", study.get("quick", {}), CaseError)
    _check_overrides("[quick]", {k: [v] for k, v in quick.items() if k not in ("grid", "cases")}, study["base"])


def expand(study: dict) -> list[tuple[str, dict, dict]]:
    """(case name, overrides, case dict) for every case of a study: each
    entry of ``cases`` (or the base alone) combined with every point of
    ``grid`` (or none).  Every case is validated before anything runs."""
    _check_study(study)
    points, entries = _grid_and_cases(study)
    out = []
    for entry in entries:
        entry = dict(entry)
        prefix = entry.pop("name", None)
        for point in points:
            overrides = {**entry, **point}
            d = copy.deepcopy(study["base"])
            for k, v in overrides.items():
                _set(d, k, v)
            name = "_".join(x for x in (prefix, _label(point) if point else None) if x) or _label(overrides)
            d["name"] = name
            Case.from_dict(d)
            out.append((name, overrides, d))
    names = [n for n, _, _ in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise CaseError(f"study: more than one case is named {', '.join(map(repr, twice))}; give each entry "
                        "of [[cases]] its own name and each grid key distinct values (no two cases of the same name)")
    folded: dict[str, str] = {}
    for name in names:
        other = folded.setdefault(name.casefold(), name)
        if other != name:
            raise CaseError(f"study: the cases {other!r} and {name!r} differ only in upper and lower case, so their "
                            "folders collide on a case-insensitive file system (macOS, Windows); rename one")
    return out


def apply_quick(study: dict) -> dict:
    """The study with its ``[quick]`` overrides: dotted base keys, and a
    replacement ``grid`` or ``cases``."""
    _check_study(study)
    quick = dict(study.get("quick", {}))
    study = copy.deepcopy({k: v for k, v in study.items() if k != "quick"})
    for key in ("grid", "cases"):
        if key in quick:
            study[key] = quick.pop(key)
    for k, v in quick.items():
        _set(study["base"], k, v)
    return study


def load(path, quick=False) -> dict:
    """A study from TOML (with its [quick] variant if ``quick``)."""
    study = read_document(path, tomllib.loads, CaseError)
    study.setdefault("name", Path(path).stem)
    loading = study.get("base", {}).get("loading") if isinstance(study.get("base"), dict) else None
    if isinstance(loading, dict) and isinstance(loading.get("file"), str):  # a data file, relative to the study file
        loading["file"] = str((Path(path).parent / loading["file"]).resolve())
    return apply_quick(study) if quick else study


def _status(case_dir: Path):
    """The case's results, or None if it has none or they cannot be read
    (said, so that the case is run again)."""
    try:
        return read_status(case_dir)
    except UnreadableResults as exc:
        log.warning("%s; the case is run again", exc)
        return None


def finished(case_dir: Path, d: dict) -> bool:
    """Whether the case has a final result for exactly these parameters,
    made by today's code (:func:`fibrousx.results.source_digest`: a result
    of other code is solved again rather than mixed with today's)."""
    res = _status(case_dir)
    return (bool(res) and res.get("status") in ("converged", "failed")
            and res.get("case_hash") == Case.from_dict(d).hash()
            and res.get("provenance", {}).get("source_sha256") == source_digest())


def _cell(value):
    """A scalar measure for table.csv: '>10' for a censored value, empty for a missing one."""
    if is_censored(value):
        return f"{value['bound']}{value['value']:g}"
    if isinstance(value, float) and math.isnan(value):
        return ""
    return value


def _row(name, overrides, res):
    m = res.get("measures", {}) if res else {}
    row = {"case": name, **overrides}
    for k, v in m.items():  # the scalar measures (profiles stay in results.json)
        if isinstance(v, int | float) or v is None or is_censored(v):
            row[k] = "" if v is None else _cell(v)
    row.update(status=res.get("status", "missing") if res else "missing",
               seconds=round(res.get("seconds", 0.0), 2) if res else "",
               newton_iterations=res.get("newton_iterations", "") if res else "",
               dofs=res.get("dofs", "") if res else "",
               error=(res.get("error", "") if res else "")[:200])
    return row


def write_table(out: Path, cases, results):
    rows = [_row(name, ov, results.get(name)) for name, ov, _ in cases]
    fields = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(out / "table.csv", buf.getvalue())
    return rows


def _progress(i, n, name, res, t0):
    status = res.get("status", "?") if res else "missing"
    m = res.get("measures", {}) if res else {}
    bits = ", ".join(f"{k} = {m[k]:.3g}" if isinstance(m[k], float) else f"{k} = {_cell(m[k])}"
                     for k in ("X_t_over_R", "X_c_over_R") if m.get(k) is not None)
    bar = "#" * int(20 * i / n)
    log.info("[%-20s] %d/%d %s: %s%s (%.0f s elapsed)", bar, i, n, name, status, ", " + bits if bits else "",
             time.perf_counter() - t0)


@contextlib.contextmanager
def _locked(out: Path):
    """Hold ``out/.lock`` (fcntl.flock) while the block runs; another sweep
    in the same folder is refused."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        fh = open(out / ".lock", "a+")
    except OSError as exc:
        raise UserError(f"cannot create the sweep folder {out}: {exc.strerror}") from None
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.seek(0)
        owner = fh.read().strip() or "?"
        fh.close()
        raise UserError(f"{out} is in use by another sweep (process {owner}); "
                        "wait for it to end or give another --out") from None
    fh.truncate(0)
    fh.write(str(os.getpid()))
    fh.flush()
    try:
        yield
    finally:
        fh.close()  # releases the lock


def ranks_per_case_of(study: dict, given: int | None, size: int) -> int:
    """The ranks of each case's sub-communicator in a run of ``size`` ranks:
    ``given`` (``--ranks-per-case``), refused if more than ``size``; else
    the study's ``[sweep] ranks_per_case`` as far as the run has ranks,
    min(ranks_per_case, size), so that a study written for mpirun runs
    serially too (then each case on one rank, in the worker processes:
    parallel and serial results agree to round-off); else 1."""
    if given is not None:
        if given > size:
            raise UserError(f"--ranks-per-case {given} is more than the {size} rank(s) of this run: run under "
                            f"mpirun -n {given} or more, or give fewer ranks per case")
        return given
    return min(study.get("sweep", {}).get("ranks_per_case", 1), size)


def run(study: dict, out, workers=None, ranks_per_case=None, fields=False) -> list[dict]:
    """Run every case of ``study`` not yet finished; returns the table rows.
    ``workers`` (processes of a serial run) defaults to the study's
    ``[sweep] workers``, else 2; ``ranks_per_case`` (under mpirun) to the
    study's, as :func:`ranks_per_case_of` bounds it."""
    from mpi4py import MPI

    out = Path(out)
    comm = MPI.COMM_WORLD
    cases = agree(comm, lambda: expand(study))  # a bad case (a data file unreadable on one rank) stops every rank
    settings = study.get("sweep", {})  # checked by expand
    workers = workers or settings.get("workers", 2)
    asked = settings.get("ranks_per_case", 1) if ranks_per_case is None else ranks_per_case
    ranks_per_case = ranks_per_case_of(study, ranks_per_case, comm.size)
    folders = {name: case_folder(out, name) for name, _, _ in cases}
    with contextlib.ExitStack() as stack:
        agree(comm, lambda: stack.enter_context(_locked(out)), root_only=True)
        stack.enter_context(log_file(out / "sweep.log", comm, logging.INFO))  # each case's steps: in its run.log

        def todo_list():  # one rank decides, so every rank runs the same cases
            atomic_write_text(out / "study.json", json.dumps(study, indent=2, default=str))
            todo = [(name, d) for name, _, d in cases if not finished(folders[name], d)]
            for name, _ in todo:  # said here, in sweep.log (a worker has no log before its run's)
                remove_working_folders(folders[name])
            return todo

        todo = agree(comm, todo_list, root_only=True)
        if ranks_per_case < asked:
            log.info("%s: [sweep] ranks_per_case = %d, but this run has %d rank(s): each case runs on %d",
                     study["name"], asked, comm.size, ranks_per_case)
        t0 = time.perf_counter()
        if len(todo) < len(cases):
            log.info("%s: %d of %d cases already done", study["name"], len(cases) - len(todo), len(cases))
        if comm.size > 1:
            _run_on_subcommunicators(todo, out, ranks_per_case, fields, comm)
        else:
            _run_in_processes(todo, out, workers, fields, len(cases), t0)
        return agree(comm, lambda: write_table(out, cases, {name: _status(folders[name]) for name, _, _ in cases}),
                     root_only=True)


def _start_worker(parent, out, options):
    """A worker's initializer: it gets SIGTERM when the sweep's process ends,
    however it ends (Linux prctl PR_SET_PDEATHSIG); idle, SIGTERM ends it and
    Ctrl-C is the sweep's to handle (:func:`_run_case` for a running case).
    It takes the sweep's PETSc ``options`` (``-fibrousx_…`` on the command
    line).  Its stray output (a library's warning, an interrupt's trace) goes
    to ``OUT/.workers/<pid>.log``, not into the sweep's."""
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    if os.getppid() != parent:  # the sweep ended before prctl
        os._exit(1)
    petsc_options.insert(options)
    logs = Path(out) / ".workers"
    logs.mkdir(exist_ok=True)
    fd = os.open(logs / f"{os.getpid()}.log", os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    _idle()
    logging.getLogger().addHandler(logging.NullHandler())  # the case's log is its run.log


def _idle():
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_case(name, d, out, fields):
    """One case in a worker process (on its own: COMM_SELF); an error is
    recorded by :func:`fibrousx.run.run` where it can be, and returned as text.
    SIGINT or SIGTERM end the case cleanly (:func:`fibrousx.errors.on_signal`:
    no working folder left behind), then the worker: its pool may be gone."""
    from mpi4py import MPI

    from fibrousx.run import run as run_case

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, errors.on_signal)
    try:
        run_case(Case.from_dict(d), Path(out) / name, comm=MPI.COMM_SELF, fields=fields, quiet=True)
    except KeyboardInterrupt:
        # interrupted before the run could abandon its working folder (just made): it goes too
        remove_working_folders(Path(out) / name, abandoned_only=False)
        os._exit(128 + (errors.interrupted() or signal.SIGINT))
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}"
    finally:
        if errors.interrupted():  # an interrupt PETSc turned into its own error still ends the worker
            os._exit(128 + errors.interrupted())
        _idle()
    return None


def _pool(cases, out, workers, fields, finish):
    """Run ``cases`` on a fresh pool of ``workers`` spawned processes;
    ``finish(name, d, error)`` as each ends.  Returns the cases a dead worker
    left unfinished (an empty list if none died)."""
    ctx = multiprocessing.get_context("spawn")
    unfinished = []
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_start_worker,
                              initargs=(os.getpid(), str(out), petsc_options.given()))
    try:
        futures = {pool.submit(_run_case, name, d, str(out), fields): (name, d) for name, d in cases}
        for future in as_completed(futures):
            name, d = futures[future]
            if isinstance(future.exception(), BrokenProcessPool):
                unfinished.append((name, d))
            else:
                finish(name, d, future.result())
    except BaseException:  # interrupted: the workers end their cases too
        pool.shutdown(wait=False, cancel_futures=True)
        for worker in multiprocessing.active_children():
            worker.terminate()
            worker.join(timeout=30)
            if worker.is_alive():  # it absorbed the SIGTERM: no sweep waits on a worker for ever
                worker.kill()
                worker.join()
        raise
    pool.shutdown()
    return unfinished


def _run_in_processes(todo, out, workers, fields, n_cases, t0):
    """The cases on a pool of ``workers`` processes (concurrent.futures,
    spawned), each importing DOLFINx once and keeping its compiled forms
    across cases.  A worker that dies (a crash, the out-of-memory killer)
    breaks the pool: the cases it may have been running (those with a working
    folder) run again one at a time, so the one that kills its worker is
    recorded as failed and the others are not; the rest go on in a new pool."""
    done = n_cases - len(todo)

    def finish(name, d, error):
        nonlocal done
        res = _status(out / name)
        if not (res and res.get("case_hash") == Case.from_dict(d).hash()):  # died before writing its results
            res = {"status": "failed", "case": {"name": name},
                   "error": error or "its worker process died (a crash or the out-of-memory killer)"}
            record(out / name, res)
            log.error("%s: %s", name, res["error"])
        done += 1
        _progress(done, n_cases, name, res, t0)

    def started(name):
        return bool(remove_working_folders(out / name, abandoned_only=False))

    pending = list(todo)
    while pending:
        unfinished = _pool(pending, out, max(1, min(workers, len(pending))), fields, finish)
        suspects = [case for case in unfinished if started(case[0])]
        for case in suspects:
            if _pool([case], out, 1, fields, finish):  # it kills its worker when alone too
                started(case[0])
                finish(*case, None)
        pending = [case for case in unfinished if case not in suspects]


def _run_on_subcommunicators(todo, out, ranks_per_case, fields, comm):
    from fibrousx.run import run as run_case

    k = ranks_per_case
    groups = comm.size // k
    color = min(comm.rank // k, groups - 1)
    sub = comm.Split(color, comm.rank)
    for i, (name, d) in enumerate(todo):
        if i % groups != color:
            continue
        try:
            res = run_case(Case.from_dict(d), out / name, comm=sub, fields=fields, quiet=True)
        except Exception as exc:  # recorded with its traceback in the case's results.json and run.log
            if sub.size > 1 and not getattr(exc, "agreed", False):
                raise  # the case's other ranks may be in a collective: the safety net of fibrousx.cli ends them
            res = {"status": "failed"}
            log.error("%s: internal error %s: %s (traceback in %s)", name, type(exc).__name__, exc,
                      getattr(exc, "log_file", out / "sweep.log"))
        if sub.rank == 0:
            log.log(logging.INFO if res["status"] == "converged" else logging.WARNING, "%s: %s", name, res["status"])
    sub.Free()
    comm.barrier()
