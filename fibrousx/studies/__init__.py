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
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fibrousx import gridconvergence
from fibrousx.results import Failed, StudyResult, read_status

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
          fields=False) -> dict[str, Solved]:
    """Run the cases of ``study`` (those whose overrides ``select`` accepts)
    in this process, each in ``out/<case>``, keeping ``extract(problem)`` of
    each converged state."""
    return {name: solve_case(name, entry, overrides, d, Path(out) / name, extract, fields)
            for name, entry, overrides, d in cases(study) if select is None or select(overrides)}


def solve_case(name: str, entry: str, overrides: dict, d: dict, out, extract: Callable | None = None,
               fields=False) -> Solved:
    """Run the case dict ``d`` in this process in ``out``, keeping
    ``extract(problem)`` of its converged state."""
    from fibrousx.case import Case
    from fibrousx.run import run as run_case

    kept: list = []
    hook = (lambda problem, results: kept.append(extract(problem))) if extract else None
    res = run_case(Case.from_dict(d), Path(out), fields=fields, quiet=True, on_converged=hook)
    return Solved(name, entry, overrides, d, res, kept[0] if kept else None)


def mesh_family(solved: Solved, out, measure: Callable[[Solved], dict], band, factors=gridconvergence.FACTORS,
                formal=gridconvergence.LEVEL_SET_FORMAL) -> dict | Failed:
    """The error bars of the numbers ``measure`` takes from a converged case
    (name → value or censored value), the observed orders in ``band``
    called asymptotic: ``solved`` is the finest member of its
    mesh family (factor 1; :mod:`fibrousx.gridconvergence`), the coarser ones
    are solved in ``out/<case>/x<factor>``.  Returns name →
    :class:`GridConvergence`, or the :class:`Failed` member."""
    factors = gridconvergence.family(factors)
    if factors[0] != 1.0 or not solved.converged:
        raise ValueError(f"{solved.name}: a mesh family is estimated from its converged finest member (factor 1)")
    members = [solved]
    for f in factors[1:]:
        member = solve_case(solved.name, solved.entry, solved.overrides, gridconvergence.scaled_case(solved.case, f),
                            Path(out) / solved.name / f"x{f:.4g}")
        if not member.converged:
            return Failed(f"{solved.name} (mesh family, size × {f:.3g})", member.failure.error)
        members.append(member)
    return gridconvergence.records([measure(m) for m in members], factors, band, formal)


def error_bar(bars: dict | Failed | None, name: str):
    """The record ``name`` of :func:`mesh_family`'s answer (its failure if a
    member failed; None where no family was solved)."""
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
