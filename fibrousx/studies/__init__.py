"""The paper's studies, one module per figure, its cases in this folder's
TOML files (``fibrousx sweep`` runs any of them), its claims in
``claims.toml``.

Each module has ``Result`` (a typed, versioned :class:`fibrousx.results.StudyResult`
holding the measures and the arrays its plots need), ``compute(out, quick)``
returning it, and ``plot(result, out)`` drawing from it alone;
:func:`reproduce` is the one runner: compute, save (``out/results.json`` and
``results.npz``), plot.

A case that fails does not stop its study: the result holds
:class:`fibrousx.results.Failed` in place of its measures, lists it under
``failed`` ({case: error}) and the plots draw what converged.
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import re
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fibrousx import gridconvergence
from fibrousx.results import Failed, StudyResult, read_status, source_digest

log = logging.getLogger(__name__)

HERE = Path(__file__).parent

#: every study, in the report's order
STUDIES = ("fig1", "networks", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7")


def study_file(name: str, quick: bool) -> dict:
    """A shipped study file of this folder (its [quick] variant if asked)."""
    from fibrousx import sweep

    return sweep.load(HERE / f"{name}.toml", quick=quick)


@dataclasses.dataclass
class Solved:
    """One case of a study file once run: its overrides of the study's base,
    its case dict, its results.json and what ``extract`` took from the
    converged state (None where it failed or was not asked)."""

    name: str
    entry: str                        # the [[cases]] entry's name ("" without entries)
    overrides: dict
    case: dict
    results: dict
    extracted: Any = None

    @property
    def converged(self) -> bool:
        return self.results.get("status") == "converged"

    @property
    def failure(self) -> Failed:
        return Failed(self.name, self.results.get("error") or self.results.get("status", "no result"))

    @property
    def measures(self) -> dict:
        return self.results.get("measures", {})


def cases(study: dict) -> list[tuple[str, str, dict, dict]]:
    """(name, entry name, overrides, case dict) of every case of ``study``."""
    from fibrousx import sweep

    out = []
    for entry in study.get("cases", [{}]):
        part = {**study, "cases": [entry]} if "cases" in study else study
        out += [(name, entry.get("name", ""), ov, d) for name, ov, d in sweep.expand(part)]
    return out


def solve(study: dict, out, extract: Callable | None = None, select: Callable[[dict], bool] | None = None,
          fields=False, measures: Callable | None = None) -> dict[str, Solved]:
    """Run the cases of ``study`` (those whose overrides ``select`` accepts)
    in this process, each in ``out/<case>``, keeping ``extract(problem)`` of
    each converged state (and ``measures``, as :func:`solve_case`)."""
    return {name: solve_case(name, entry, overrides, d, Path(out) / name, extract, fields, measures)
            for name, entry, overrides, d in cases(study) if select is None or select(overrides)}


def solve_case(name: str, entry: str, overrides: dict, d: dict, out, extract: Callable | None = None,
               fields=False, measures: Callable | None = None) -> Solved:
    """Run the case dict ``d`` in this process in ``out``, keeping
    ``extract(problem)`` of its converged state; ``measures(problem)``, a
    mapping of numbers, joins the measures of its results.json (so that a
    run read back, not solved again, has them too)."""
    from fibrousx.case import Case
    from fibrousx.run import run as run_case

    kept: list = []

    def hook(problem, results):
        if measures:
            results["measures"].update(measures(problem))
        if extract:
            kept.append(extract(problem))

    res = run_case(Case.from_dict(d), Path(out), fields=fields, quiet=True,
                   on_converged=hook if extract or measures else None)
    return Solved(name, entry, overrides, d, res, kept[0] if kept else None)


def family_store(out) -> Path:
    """Where the coarser mesh-family members of a study writing into
    ``out`` are kept: ``mesh_family`` beside ``out``, which one reproduction
    shares among its studies (``fibrousx reproduce`` writes each into
    ``OUT/<study>``), so that a case two studies share is solved once (Fig.
    3's α = 2/3, β = 1 at 55 % is Fig. 4's reference).  Its ``sweep.log``
    gathers every study's member runs; its ``table.csv`` lists the last
    study's members."""
    return Path(out).absolute().parent / "mesh_family"


#: A member's folder in the store: case hash, mesh key, source digest (:func:`member_key`).
MEMBER_FOLDER = re.compile(r"^[0-9a-f]{16}-[0-9a-f]{16}-(?P<digest>[0-9a-f]{16})$")


def prune_store(store: Path) -> list[Path]:
    """Remove the members in ``store`` made by other code than today's (a
    digest other than :func:`fibrousx.results.source_digest`: never read
    back, :func:`member_key`); returns them.  Rank 0 only (the others
    return []).  Two reproductions by different code into one output
    folder at the same time would remove each other's members: give each
    its own folder."""
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank != 0 or not store.is_dir():
        return []
    try:
        stale = [p for p in store.iterdir() if p.is_dir() and (m := MEMBER_FOLDER.match(p.name))
                 and m["digest"] != source_digest()]
    except OSError as exc:  # rank 0 alone: a cleanup, never a reason to stop (or to leave the others waiting)
        log.warning("cannot look for stale mesh-family members in %s: %s", store, exc)
        return []
    for p in stale:
        shutil.rmtree(p, ignore_errors=True)
    if stale:
        log.info("removed %d mesh-family member(s) made by other code from %s", len(stale), store)
    return stale


def member_key(d: dict) -> str:
    """The folder of a mesh-family member in the store: its case hash, its
    mesh's key (the geometry's parameters, the gmsh version and the
    builder's code, :func:`fibrousx.meshing.cache_key`) and the code's
    (:func:`fibrousx.results.source_digest`), so that a finished member is
    reused only for the same case on the same mesh by the same code: the finest member of a
    family solved in this process (Figs. 2, 3a–d, 4a–d, 5's thinnest and
    thickest gels, 6, 7) is always today's, and a member from before a
    change of the solver or a measure beside it would mix two codes in one
    estimate."""
    from fibrousx import meshing
    from fibrousx.case import Case

    case = Case.from_dict(d)
    return f"{case.hash()}-{meshing.cache_key(case.geometry)}-{source_digest()}"


def family_members(finest: dict[str, Solved], out, factors=gridconvergence.FACTORS,
                   measures: Callable | None = None) -> dict[str, list[Solved] | Failed]:
    """The members of the mesh family of each case of ``finest`` ({name:
    converged case}, the finest member, factor 1;
    :mod:`fibrousx.gridconvergence`), fine to coarse, or the
    :class:`Failed` member, for a study writing into ``out``.  The coarser
    members run in the reproduction's store (:func:`family_store` of
    ``out``), each in ``<store>/<member_key>``, as one sweep
    (worker processes), or, with ``measures`` (numbers the run's own
    measures do not hold, :func:`solve_case`), in this process; a member
    finished there before, by this study or another, is read back, not
    solved again (:func:`fibrousx.sweep.run`'s rule for its cases)."""
    from fibrousx import sweep

    factors = gridconvergence.family(factors)
    if factors[0] != 1.0 or not all(s.converged for s in finest.values()):
        raise ValueError(f"{', '.join(finest)}: a mesh family is estimated from its converged finest member "
                         "(factor 1)")
    members = {(name, f): gridconvergence.scaled_case(s.case, f) for name, s in finest.items() for f in factors[1:]}
    keys = {m: member_key(d) for m, d in members.items()}
    unique = {keys[m]: {**d, "name": keys[m]} for m, d in members.items()}  # same parameters: one family
    store = family_store(out)
    prune_store(store)
    if measures:
        for key, d in unique.items():
            if not sweep.finished(store / key, d):
                solve_case(key, "", {}, d, store / key, measures=measures)
    elif unique:  # every section of a member given whole: members of different cases share no base
        schema = {k: v for d in unique.values() for k, v in d.items() if k == "schema"}
        sweep.run({"name": "mesh_family", "base": schema,
                   "cases": [{k: v for k, v in d.items() if k != "schema"} for d in unique.values()]}, store)

    def family(name: str, s: Solved) -> list[Solved] | Failed:
        solved = [s]
        for f in factors[1:]:
            member = Solved(keys[name, f], s.entry, s.overrides, members[name, f],
                            read_status(store / keys[name, f]) or {})
            if not member.converged:
                return Failed(f"{name} (mesh family, size × {f:.3g})", member.failure.error)
            solved.append(member)
        return solved

    return {name: family(name, s) for name, s in finest.items()}


def mesh_families(finest: dict[str, Solved], out, measure: Callable[[Solved], dict], band,
                  factors=gridconvergence.FACTORS, formal=gridconvergence.LEVEL_SET_FORMAL,
                  measures: Callable | None = None) -> dict[str, dict | Failed]:
    """The error bars of the numbers ``measure`` takes from a converged case
    (name → value or censored value), the observed orders in ``band``
    called asymptotic, on the mesh family of each case of ``finest``
    (:func:`family_members`).  Returns name → (name →
    :class:`GridConvergence`), or name → the :class:`Failed` member."""
    factors = gridconvergence.family(factors)
    return {name: members if isinstance(members, Failed) else
            gridconvergence.records([measure(m) for m in members], factors, band, formal)
            for name, members in family_members(finest, out, factors, measures).items()}


def error_bar(bars: dict | Failed | None, name: str):
    """The record ``name`` of one family of :func:`mesh_families`'s answer
    (its failure if a member failed; None where no family was solved)."""
    return bars if bars is None or isinstance(bars, Failed) else bars[name]


def sweep_cases(study: dict, out, done: dict[str, Solved] | None = None) -> dict[str, Solved]:
    """Every case of ``study`` through :func:`fibrousx.sweep.run` in
    ``out`` (worker processes; cases already run there, e.g. by :func:`solve`
    with the same parameters, are skipped), with each case's results."""
    from fibrousx import sweep

    sweep.run(study, out)
    done = done or {}
    return {name: done.get(name) or Solved(name, entry, ov, d, read_status(Path(out) / name) or {})
            for name, entry, ov, d in cases(study)}


def failures(solved: dict[str, Solved]) -> dict[str, str]:
    """{case: error} of the cases that did not converge."""
    return {s.name: s.failure.error for s in solved.values() if not s.converged}


def near(a: float, b: float) -> bool:
    """Whether two parameter values of a study file are the same (the files
    hold 2/3 as 0.6666666666666666)."""
    return bool(np.isclose(a, b, rtol=1e-9, atol=1e-12))


def module(name: str):
    return importlib.import_module(f"fibrousx.studies.{name}")


def reproduce(name: str, out, quick=False) -> StudyResult:
    """The one runner: compute the study ``name`` into ``out``, save its
    result and draw its figures (rank 0 saves and draws)."""
    from mpi4py import MPI

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    m = module(name)
    result = m.compute(out, quick)
    if MPI.COMM_WORLD.rank == 0:
        result.save(out)
        m.plot(result, out)
    MPI.COMM_WORLD.barrier()
    return result


def load(name: str, folder) -> StudyResult:
    """The saved result of study ``name`` in ``folder`` (see :meth:`StudyResult.load`)."""
    return module(name).Result.load(folder)
