"""The ``fibrousx`` command: a thin layer over the Python API.

Exit codes (:mod:`fibrousx.errors`): 0 done; 1 a computation failed (a run
whose load stepping stopped, a sweep, study or report with failed cases),
after writing what it has; 2 bad input, with one sentence
``fibrousx: error: ...``; 3 a bug, with a short message naming the log file
that holds the traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import shutil
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

from fibrousx import errors, validation
from fibrousx.errors import EXIT_FAILED, EXIT_INTERNAL, EXIT_USER, UserError
from fibrousx.studies import STUDIES

log = logging.getLogger(__name__)



def _number(kind=float, lo=-math.inf, hi=math.inf, lo_open=False):
    """An argparse type: a finite number (or integer) in a range, as a
    :class:`fibrousx.validation.Check` states it (argparse names the option)."""
    spec = validation.Check(kind, lo, hi, lo_open)

    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if not spec.accepts(value):
            raise argparse.ArgumentTypeError(f"{text}: must be {spec.requirement()}")
        return value
    return parse


POSITIVE = _number(lo=0, lo_open=True)
COUNT = _number(int, lo=1)


def _parse_assignments(items, what):
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep:
            raise UserError(f"{what} {item!r} is not of the form NAME=VALUE")
        if key in out:
            raise UserError(f"{what} {key} is given twice")
        try:
            out[key] = float(value)
        except ValueError:
            raise UserError(f"{what} {key}: {value!r} is not a number") from None
    return out


#: A parameter given with --set replaces these of a preset (its alternatives).
_REPLACES = {"E_f": ("chi",), "chi": ("E_f",), "mu": ("E_b", "nu"), "kappa": ("E_b", "nu")}


def _material(args):
    """The material of ``--preset`` or ``--material``, with the ``--set``
    parameters over the preset's (FibrousWang's; E_f replaces the preset's
    chi, mu and kappa its E_b and nu)."""
    import dataclasses

    from fibrousx import materials

    if args.preset and args.material not in (None, "FibrousWang"):
        raise UserError(f"--preset {args.preset} is a FibrousWang parameter set; drop --material {args.material}")
    name = "FibrousWang" if args.preset else args.material or "FibrousWang"
    cls = materials.MATERIALS.get(name)
    if cls is None:
        raise UserError(f"--material {name!r}: unknown; choose one of {', '.join(materials.MATERIALS)}")
    given = _parse_assignments(args.set, "--set")
    names = [f.name for f in dataclasses.fields(cls)]
    for key in given:
        if key not in names:
            raise UserError(f"--set {key}: {name} has no parameter {key}; its parameters: {', '.join(names)}")
    preset = dict(materials.PRESETS[args.preset]) if args.preset else {}
    for key in given:
        for replaced in _REPLACES.get(key, ()):
            preset.pop(replaced, None)
    return cls(**{**preset, **given})


def cmd_curve(args):
    import numpy as np

    from fibrousx import curves, plotting
    from fibrousx.fit import write_csv

    out = validation.output_path("--out", args.out)
    mat = _material(args)
    if args.max_strain == 0 or (args.mode == "uniaxial" and args.max_strain <= -1):
        raise UserError(f"--max-strain {args.max_strain:g}: must be non-zero"
                        + (" and > -1 (a positive stretch)" if args.mode == "uniaxial" else ""))
    try:
        c = curves.curve(mat, args.mode, np.linspace(0, args.max_strain, args.points))
    except curves.NewtonFailure as exc:
        raise UserError(f"--max-strain {args.max_strain:g} is beyond what this material can take: {exc}") from None
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{type(mat).__name__}_{args.mode}"
    write_csv(out / f"{stem}.csv", c.strain, c.stress(args.measure),
              {"cauchy": c.cauchy, "nominal": c.nominal, "lateral_stretch": c.lateral_stretch})
    plotting.stress_strain(out / f"{stem}.png",
                           [(f"{args.mode}, {args.measure}", c.strain, c.stress(args.measure), "r-")],
                           title=f"{type(mat).__name__} {args.mode}", ylabel=f"{args.measure} stress")
    print(f"wrote {out / (stem + '.csv')} and {out / (stem + '.png')}")


def cmd_fit(args):
    from fibrousx import fit

    if args.json:
        validation.output_path("--json", args.json, folder=False)
    data = [fit.read_csv(p, "uniaxial", args.measure) for p in args.uniaxial or []]
    data += [fit.read_csv(p, "shear", args.measure) for p in args.shear or []]
    if not data:
        raise UserError("fit: give data with --uniaxial FILE and/or --shear FILE")
    fixed = _parse_assignments(args.fix, "--fix")
    if args.free is None:  # the default free parameters, less the ones fixed
        free = tuple(k for k in fit.DEFAULT_FREE if k not in fixed)
    else:
        free = tuple(k.strip() for k in args.free.split(","))
        if not all(free):
            raise UserError(f"--free {args.free!r}: give comma-separated parameter names, e.g. lambda_c,chi,m")
    result = fit.fit(data, free=free, fixed=fixed, initial=_parse_assignments(args.initial, "--initial"))
    print(result.summary())
    if args.json:
        from fibrousx.results import write_json

        write_json(args.json, {"values": result.values, "errors": result.errors, "rms": result.rms,
                               "n_points": result.n_points, "material": result.material.parameters(),
                               "data": [d.source for d in data]})


def cmd_run(args):
    from fibrousx.run import case_folder, load_case, run

    case = load_case(args.case)
    out = Path(args.out) if args.out else case_folder("output", case.name)
    results = run(case, out, fields=not args.no_fields)
    if results["status"] != "converged":
        _say(f"fibrousx: failed: {case.name}: {results.get('error')} (see {out / 'results.json'})")
        return EXIT_FAILED
    log.info("wrote %s", out)


def _run_to_sample(folder) -> dict | None:
    """The results.json of the run folder ``folder`` (None if an older
    version wrote none); a missing folder, a run's working folder, or a run
    that did not converge is refused in one sentence."""
    from fibrousx.results import read_status
    from fibrousx.run import is_working_folder

    folder = Path(folder)
    if not folder.is_dir():
        raise UserError(f"{folder}: no such run folder" if not folder.exists() else f"{folder}: is not a folder")
    if is_working_folder(folder):
        raise UserError(f"{folder}: is the working folder of a run that has not ended (or died); sample the run's "
                        "--out folder once it has ended")
    results = read_status(folder)
    if results is not None and results.get("status") != "converged":
        raise UserError(f"{folder}: holds a run that did not converge (status {results.get('status')!r}: "
                        f"{results.get('error', 'no error recorded')}), so no solution to sample")
    return results


def _points_scale(path, unit, results) -> float:
    """The run's length unit per unit of the points (``unit``: their
    '# units:' line, or None: the run's own unit)."""
    from fibrousx.inverse.beads import UNITS, factor

    if unit is None or unit == "R":
        return 1.0
    run_unit = (results or {}).get("units", {}).get("length")
    if run_unit not in UNITS or UNITS[run_unit] is None:
        raise UserError(f"{path}: the points are in {unit}, but the run has no physical length unit (its lengths "
                        f"are {run_unit or 'not recorded'}); give the points in the run's unit and "
                        "'# units: R', or no units line")
    return factor(unit, run_unit)


def cmd_sample(args):
    """The displacement of a run's ``solution.npz`` at the points of a CSV
    (x, y, z in the run's length unit, or in the unit of a '# units:' line
    when the run has a physical one: then the output is in that unit too);
    points outside the mesh (inside the cell, outside the gel) are written as
    nan and counted.  A folder of a failed or unfinished run is refused."""
    import csv
    import io

    import numpy as np

    from fibrousx import solutions
    from fibrousx.inverse.beads import read_points
    from fibrousx.results import atomic_write_text
    from fibrousx.sampling import Sampler, SymmetryMap

    out = validation.output_path("--out", args.out, folder=False)
    results = _run_to_sample(args.result)
    points, unit = read_points(args.points, error=UserError)
    scale = _points_scale(args.points, unit, results)
    u, axisymmetric, mirrors = solutions.load(Path(args.result) / "solution.npz")
    reduced = SymmetryMap(points * scale, axisymmetric, mirrors)
    sampler = Sampler(u.function_space, reduced.model_points)
    values = reduced.displacement(sampler.values(u)) / scale
    values[sampler.outside] = np.nan
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank == 0:  # whole or not at all, its folder made (an interrupt leaves no half file)
        text = io.StringIO(newline="")
        if unit is not None:
            text.write(f"# units: {unit}\n")
        w = csv.writer(text)
        w.writerow(["x", "y", "z", "ux", "uy", "uz"])
        w.writerows([[f"{v:.10g}" for v in row] for row in np.hstack([points, values])])
        try:
            atomic_write_text(out, text.getvalue())
        except OSError as exc:
            raise errors.cannot_write(exc, out) or exc from None
    if len(sampler.outside):
        log.warning("%d of %d points lie outside the mesh (inside the cell or outside the gel): nan in %s",
                    len(sampler.outside), len(points), out)
    log.info("wrote %s", out)


def cmd_migrate(args):
    """Print a schema-1 case or study file in schema 2 (:func:`fibrousx.schema.migrate_text`), validated."""
    import tomllib

    from fibrousx import sweep
    from fibrousx.case import Case, CaseError
    from fibrousx.results import read_document
    from fibrousx.schema import migrate_text

    read_document(args.file, tomllib.loads, CaseError)  # one sentence for an unreadable file
    text = migrate_text(read_document(args.file, str, CaseError))
    d = tomllib.loads(text)
    sweep.expand(d) if "base" in d else Case.from_dict(d, name=Path(args.file).stem, base=Path(args.file).parent)
    sys.stdout.write(text)


def cmd_sweep(args):
    from fibrousx import sweep
    from fibrousx.results import read_status
    from fibrousx.run import case_folder, read_on_every_rank

    study = read_on_every_rank(args.study, lambda: sweep.load(args.study, quick=args.quick),
                                lambda d: json.dumps(d, sort_keys=True, default=str))
    out = Path(args.out) if args.out else case_folder("output", study["name"])
    rows = sweep.run(study, out, workers=args.workers, ranks_per_case=args.ranks_per_case, fields=args.fields)
    failed = [r["case"] for r in rows if r["status"] != "converged"]
    log.info("%d of %d cases converged; wrote %s", len(rows) - len(failed), len(rows), out / "table.csv")
    bugs = [name for name in failed if "traceback" in (read_status(out / name) or {})]
    if bugs:
        _say(f"fibrousx: internal error (a bug) in {len(bugs)} of {len(rows)} cases of {study['name']}: "
             f"{', '.join(bugs)}; the tracebacks are in {out}/<case>/run.log")
        return EXIT_INTERNAL
    if failed:
        _say(f"fibrousx: failed: {len(failed)} of {len(rows)} cases of {study['name']} failed: {', '.join(failed)} "
             f"(errors in {out / 'table.csv'})")
        return EXIT_FAILED


def cmd_reproduce(args):
    from fibrousx import studies

    targets = studies.STUDIES if args.target in ("all", "main") else (args.target,)
    if args.target == "main":  # the README's main job: every figure, quick
        args.quick = True
    failed = {}
    for target in targets:
        out = Path(args.out) / target
        result = studies.reproduce(target, out, quick=args.quick)
        log.info("%s: wrote %s", target, out)
        failed.update({f"{target}: {case}": error for case, error in result.failed.items()})
    if args.target in ("all", "main"):
        return cmd_report(argparse.Namespace(dir=args.out))
    if failed:
        _say(f"fibrousx: failed: {len(failed)} case(s) failed: {_listing(failed)}")
        return EXIT_FAILED


def _listing(failed: dict) -> str:
    return "; ".join(f"{name} ({error})" for name, error in failed.items())


def _network_section(args):
    from fibrousx.network.beam import BeamSection

    return BeamSection(E=args.E, r=args.radius, nu=args.nu)


@contextlib.contextmanager
def _staged(out: Path):
    """A working folder (:func:`fibrousx.run.working_folder`) whose files
    replace those of the same names in ``out`` when the block ends; if it
    does not end (an interrupt, a failed solve) ``out`` stays as it was, not
    one test's new curve beside another's old one.  Other files of ``out``
    stay (``network load`` writes beside its network file)."""
    from fibrousx.run import working_folder, writing

    work = working_folder(out)
    try:
        with writing(work, out):
            yield work
            out.mkdir(parents=True, exist_ok=True)
            for item in sorted(work.iterdir()):
                target = out / item.name
                if target.is_dir() and not target.is_symlink():
                    shutil.rmtree(target)  # a VTX folder of an earlier run
                os.replace(item, target)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _one_process(action):
    from mpi4py import MPI

    if MPI.COMM_WORLD.size > 1:
        raise UserError(f"network {action}: networks are solved on one process; run it without mpirun")


def cmd_network_generate(args):
    from fibrousx import plotting
    from fibrousx.network import graph, io
    from fibrousx.network.sizing import Concentration

    _one_process("generate")
    out = validation.output_path("--out", args.out)
    conc = Concentration(rho_c=args.concentration, r=args.radius) if args.fibres is None else None
    net = graph.random_network(args.window, args.fibre_length, n_fibres=args.fibres, concentration=conc,
                               seed=args.seed)
    with _staged(out) as work:
        io.save(net, work / "network.json")
        plotting.network(work / "network.png", net.nodes[net.edges], title=f"{len(net.edges)} segments",
                         window=(net.width, net.height))
    print(json.dumps(net.info, indent=1))
    if conc is not None:
        print(f"mesh size {conc.mesh_size:.3g} µm, layer thickness {conc.thickness:.3g} µm")
    print(f"wrote {out / 'network.json'} and {out / 'network.png'}")


def _network_tests(args, modes, then=None):
    """The window tests ``modes`` of ``network load`` and ``network fit``,
    then ``then(thickness, curves, work)`` (the layer thickness, µm, each
    mode's curve, the working folder), all written to ``--out`` only when
    every test has ended (:func:`_staged`)."""
    from fibrousx.network import defaults, io, loading
    from fibrousx.solver import ConvergenceError

    _one_process(args.action)
    if not args.network:
        raise UserError(f"network {args.action}: give the NETWORK.json to {args.action}")
    out = validation.output_path("--out", args.out)
    net = io.load(args.network)
    thickness = defaults.layer_thickness(net.info, args.network, thickness=args.thickness,
                                         rho_c=args.concentration, r=args.radius)
    section = _network_section(args)
    tests = {mode: loading.TESTS[mode](strain=args.strain, thickness=thickness, clamped=args.clamped)
             for mode in modes}
    with _staged(out) as work:
        try:
            curves = {mode: _network_test(net, section, test, args, work) for mode, test in tests.items()}
        except ConvergenceError as exc:
            raise SystemExit(f"fibrousx network {args.action}: {exc} (nothing written to {out})") from None
        if then:
            then(thickness, curves, work)
    for mode in modes:
        print(f"wrote {out / (mode + '.csv')}, .json, .png, _displacement.bp, _fibres.bp")


def cmd_network_load(args):
    _network_tests(args, (args.test,))


def cmd_network_fit(args):
    from fibrousx.network.experiment import fit_continuum
    from fibrousx.results import write_json

    def fit(thickness, curves, work):
        result = fit_continuum(curves["uniaxial"], curves["shear"])
        print(result.summary())
        write_json(work / "fit.json", {"values": result.values, "errors": result.errors, "rms": result.rms,
                                       "network": str(args.network), "thickness_um": thickness})
        print(f"wrote {Path(args.out) / 'fit.json'}")

    _network_tests(args, ("uniaxial", "shear"), then=fit)


def _network_test(net, section, test, args, work):
    """One window test: the curve (CSV), results and parameters (JSON),
    ParaView fields (VTX) and the deformed network (PNG), written into
    ``work``."""
    from fibrousx import plotting
    from fibrousx.fit import write_csv
    from fibrousx.network import experiment, measures
    from fibrousx.results import write_json

    mode = test.mode
    model, res = experiment.load_test(net, section, test, element_size=args.element_size,
                                      quiet=args.quiet)
    write_csv(work / f"{mode}.csv", res["strain"], res["stress"], {"stretching_fraction": res["stretching_fraction"]})
    experiment.write_fields(model, work, mode)
    write_json(work / f"{mode}.json", {"network": str(args.network), "network_info": net.info,
                                       "fibre": {"E": args.E, "r": args.radius, "nu": args.nu},
                                       "element_size": model.element_size, **res})
    plotting.network(work / f"{mode}.png", model.cell_points(), red=measures.aligned(model.axial_strain()),
                     histogram=(res["after"]["histogram_deg"], res["after"]["histogram_density"]),
                     title=f"{mode} {args.strain:g} (red: axial strain > 1 %)")
    print(f"{mode}: {res['elements']} elements, {res['dofs']} DOFs, {res['newton_iterations']} Newton iterations, "
          f"{res['seconds']:.1f} s")
    return res


def cmd_report(args):
    from fibrousx import report

    path, failed = report.write(args.dir)
    log.info("wrote %s and %s", path, path.with_suffix(".html"))
    if failed:
        _say(f"fibrousx: failed: the report shows {len(failed)} failed case(s): {_listing(failed)}")
        return EXIT_FAILED


class _Parser(argparse.ArgumentParser):
    """Bad arguments in one line (``fibrousx curve: error: …``), exit 2."""

    def error(self, message):
        self.exit(EXIT_USER, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser():
    p = _Parser(prog="fibrousx", description=__doc__,
                                epilog="PETSc options pass through with the prefix fibrousx_, "
                                       "e.g. -fibrousx_ksp_type gmres -fibrousx_pc_type gamg")
    p.add_argument("--version", action="version", version=__import__("fibrousx").__version__)
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser("curve", help="material-point stress-strain curve (CSV and PNG)")
    c.add_argument("--preset", choices=("fig1c", "fig1d"), help="a FibrousWang parameter set of the paper")
    c.add_argument("--material", help="material class (default FibrousWang)")
    c.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="a material parameter, e.g. chi=50 (moduli in kPa, or any one stress unit)")
    c.add_argument("--mode", choices=("uniaxial", "shear"), default="uniaxial",
                   help="uniaxial tension (lateral faces free) or simple shear (default uniaxial)")
    c.add_argument("--measure", choices=("nominal", "cauchy"), default="nominal",
                   help="stress written and drawn (default nominal), in the moduli's unit")
    c.add_argument("--max-strain", type=_number(), default=0.3,
                   help="largest strain, or shear γ (default 0.3; uniaxial: > -1)")
    c.add_argument("--points", type=_number(int, lo=2, hi=100_000), default=61,
                   help="strain points from 0 to --max-strain (default 61)")
    c.add_argument("--out", default="output/curve", help="output folder (default output/curve)")
    c.set_defaults(func=cmd_curve)

    f = sub.add_parser("fit", help="fit FibrousWang parameters to stress-strain CSV data")
    f.add_argument("--uniaxial", action="append", metavar="CSV",
                   help="uniaxial data (columns strain, stress; the stress in the unit the moduli come out in)")
    f.add_argument("--shear", action="append", metavar="CSV", help="simple-shear data (columns strain, stress)")
    f.add_argument("--measure", choices=("nominal", "cauchy"), default="nominal",
                   help="the stress measure of the data (default nominal)")
    f.add_argument("--free", help="comma-separated parameters to fit (default lambda_c,chi,m less those fixed)")
    f.add_argument("--fix", action="append", metavar="NAME=VALUE", help="a fixed parameter, e.g. E_b=2")
    f.add_argument("--initial", action="append", metavar="NAME=VALUE", help="a starting value")
    f.add_argument("--json", help="write the fit to this JSON file")
    f.set_defaults(func=cmd_fit)

    c = sub.add_parser("run", help="solve one case from a TOML file (results.json, VTX fields, log)")
    c.add_argument("case", help="CASE.toml")
    c.add_argument("--out", help="output folder (default output/<case name>)")
    c.add_argument("--no-fields", action="store_true", help="skip the ParaView files")
    c.set_defaults(func=cmd_run)

    c = sub.add_parser("sample", help="a run's displacement at given points (CSV x,y,z -> CSV with ux,uy,uz)")
    c.add_argument("result", help="a run's output folder (holding solution.npz)")
    c.add_argument("--points", required=True, help="CSV with columns x, y, z (the run's length unit)")
    c.add_argument("--out", default="samples.csv", help="output CSV (default samples.csv)")
    c.set_defaults(func=cmd_sample)

    from fibrousx.inverse import arguments as inverse_arguments

    inverse_arguments.add_arguments(sub.add_parser("invert", help="the cell's contraction (and stage drift) from bead "
                                                 "displacements"))

    m = sub.add_parser("migrate", help="print a schema-1 case or study file in the current schema (2)")
    m.add_argument("file", help="OLD.toml (the result goes to standard output: > NEW.toml)")
    m.set_defaults(func=cmd_migrate)

    w = sub.add_parser("sweep", help="run every case of a study (grid or list), resumable; writes table.csv")
    w.add_argument("study", help="STUDY.toml")
    w.add_argument("--out", help="output folder (default output/<study name>)")
    w.add_argument("--workers", type=COUNT,
                   help="concurrent cases on this machine (default the study's [sweep] workers, else 2)")
    w.add_argument("--ranks-per-case", type=COUNT,
                   help="under mpirun: ranks of each case's sub-communicator, at most the mpirun's "
                        "(default the study's [sweep] ranks_per_case, up to the mpirun's ranks "
                        "(serially: 1), else 1)")
    w.add_argument("--fields", action="store_true", help="also write each case's ParaView files")
    w.add_argument("--quick", action="store_true", help="apply the study's [quick] overrides")
    w.set_defaults(func=cmd_sweep)

    _network_parsers(sub)

    t = sub.add_parser("report", help="the paper's claims beside ours, with verdicts (Markdown and HTML)")
    t.add_argument("dir", nargs="?", default="output", help="folder of a reproduction (default output)")
    t.set_defaults(func=cmd_report)

    r = sub.add_parser("reproduce", help="reproduce a figure of the paper (all: every figure and the report)")
    r.add_argument("target", choices=(*STUDIES, "all", "main"))
    r.add_argument("--out", default="output", help="output folder, one sub-folder per figure (default output)")
    r.add_argument("--quick", action="store_true", help="coarse meshes: minutes instead of the full resolution")
    r.set_defaults(func=cmd_reproduce)
    return p


def _network_parsers(sub):
    """``fibrousx network generate|load|fit``, each with its own options; the
    defaults are the network module's (:mod:`fibrousx.network.defaults`)."""
    from fibrousx.network import defaults

    n = sub.add_parser("network", help="discrete fibre networks (App. A): generate, load, fit",
                       description="Discrete fibre networks (App. A), solved on one process. "
                                   "Lengths in µm, moduli in kPa.")
    actions = n.add_subparsers(dest="action", required=True, metavar="ACTION")

    def fibre(parser, radius_help):
        parser.add_argument("--radius", type=POSITIVE, default=defaults.FIBRE_RADIUS,
                            help=f"{radius_help}, µm (default {defaults.FIBRE_RADIUS:g})")

    def out(parser, files):
        parser.add_argument("--out", default="output/network", help=f"output folder for {files} "
                                                                     "(default output/network)")

    g = actions.add_parser("generate", help="a random network of straight fibres (network.json, network.png)",
                           description="A random network of straight fibres crossing a square window, "
                                       "welded where they cross; writes network.json and network.png.")
    gel = g.add_mutually_exclusive_group()
    gel.add_argument("--concentration", type=POSITIVE, default=defaults.CONCENTRATION,
                     help=f"collagen concentration, mg/ml (default {defaults.CONCENTRATION:g}): "
                          "sets the number of fibres and the layer thickness")
    gel.add_argument("--fibres", type=COUNT, help="number of fibres instead of a concentration")
    g.add_argument("--window", type=POSITIVE, default=defaults.WINDOW,
                   help=f"window size, µm (default {defaults.WINDOW:g})")
    g.add_argument("--fibre-length", type=POSITIVE, default=defaults.FIBRE_LENGTH,
                   help=f"fibre length, µm (default {defaults.FIBRE_LENGTH:g})")
    fibre(g, "fibre radius (for the concentration's fibre count)")
    g.add_argument("--seed", type=_number(int, lo=0), default=0, help="random seed, an integer >= 0 (default 0)")
    out(g, "network.json and network.png")
    g.set_defaults(func=cmd_network_generate)

    for action, summary in (("load", "one window test: curve CSV, JSON, PNG, VTX fields"),
                            ("fit", "uniaxial and shear tests, then FibrousWang fitted to both (fit.json)")):
        a = actions.add_parser(action, help=summary, description=f"{summary[0].upper()}{summary[1:]}.")
        a.add_argument("network", nargs="?", metavar="NETWORK.json", help="a network file of `network generate`")
        if action == "load":
            a.add_argument("--test", choices=("shear", "uniaxial"), default="shear",
                           help="simple shear or uniaxial tension (default shear)")
        a.add_argument("--strain", type=_number(lo=0, hi=2, lo_open=True), default=defaults.STRAIN,
                       help=f"largest strain, in (0, 2] (default {defaults.STRAIN:g})")
        a.add_argument("--clamped", action="store_true", help="clamp the fibre ends' rotations at the grips")
        a.add_argument("--thickness", type=POSITIVE,
                       help="layer thickness, µm (default: from --concentration, else the network file's)")
        a.add_argument("--concentration", type=POSITIVE,
                       help="collagen concentration, mg/ml, for the layer thickness (default the network file's)")
        fibre(a, "fibre radius (beam section, and the thickness of --concentration)")
        a.add_argument("--E", type=POSITIVE, default=defaults.FIBRE_E,
                       help=f"fibre Young's modulus, kPa (default {defaults.FIBRE_E:g})")
        a.add_argument("--nu", type=_number(), default=defaults.FIBRE_NU,
                       help=f"fibre Poisson's ratio (default {defaults.FIBRE_NU:g})")
        a.add_argument("--element-size", type=POSITIVE, help="beam element size, µm (default a third of the "
                                                             "median segment)")
        a.add_argument("--quiet", action="store_true", help="no progress lines")
        out(a, "the curves and fields")
        a.set_defaults(func=cmd_network_load if action == "load" else cmd_network_fit)


def _refuse_old_spellings(parser, argv):
    """``fibrousx network --window 300 generate`` (options before the action,
    which one flat parser took) is refused with the order that works."""
    if argv[:1] != ["network"] or len(argv) < 2 or not argv[1].startswith("-") or argv[1] in ("-h", "--help"):
        return
    action = next((a for a in argv[2:] if a in ("generate", "load", "fit")), None)
    if action is not None:
        rest = [a for a in argv[1:] if a != action]
        parser.error(f"network: the options come after the action now: fibrousx network {action} {' '.join(rest)}")


class _Brief(logging.Formatter):
    """Terminal lines: time, rank (other than 0) and message, no traceback."""

    def format(self, record):
        return f"{self.formatTime(record, '%H:%M:%S')} {getattr(record, 'rank', '')}{record.getMessage()}"


def _say(message):
    """A final sentence on stderr, once (rank 0; every rank has agreed on it)."""
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank == 0:
        print(message, file=sys.stderr, flush=True)


def _traceback_file(exc) -> Path:
    """Where the traceback of an internal error is: the run's log, or a file
    of its own under $XDG_CACHE_HOME/fibrousx."""
    from mpi4py import MPI

    if getattr(exc, "log_file", None):
        return exc.log_file
    name = f"error-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}-rank{MPI.COMM_WORLD.rank}.log"
    text = f"fibrousx {' '.join(sys.argv[1:])}\n{traceback.format_exc()}"
    for folder in (Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "fibrousx",
                   Path(tempfile.gettempdir())):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            (folder / name).write_text(text)
            return folder / name
        except OSError:
            continue
    return Path("(nowhere: no writable cache folder)")


def main(argv=None):
    from mpi4py import MPI

    from fibrousx.run import RankFilter
    from fibrousx.solver import ConvergenceError, take_petsc_options

    parser = build_parser()
    argv = take_petsc_options(sys.argv[1:] if argv is None else list(argv))
    _refuse_old_spellings(parser, argv)
    args, extra = parser.parse_known_args(argv)
    if extra:  # named with the (sub)command that does not take them
        command = " ".join(filter(None, (args.command, getattr(args, "action", None))))
        parser.exit(EXIT_USER, f"fibrousx: error: {command} takes no {' '.join(extra)} "
                               f"(see fibrousx {command} --help)\n")
    terminal = logging.StreamHandler(sys.stdout)
    terminal.setLevel(logging.INFO)
    terminal.addFilter(RankFilter(MPI.COMM_WORLD, others=None))  # the other ranks' errors: in the log
    terminal.setFormatter(_Brief())
    logging.getLogger("fibrousx").addHandler(terminal)
    logging.getLogger("fibrousx").setLevel(logging.INFO)
    for signum in (signal.SIGINT, signal.SIGTERM):  # runs clean up, earlier results stay
        signal.signal(signum, errors.on_signal)
    try:
        return args.func(args) or 0
    except UserError as exc:  # raised alike on every rank (input is read by all, run/sweep agree on the rest)
        _say(f"fibrousx: error: {exc}")
        return EXIT_USER
    except ConvergenceError as exc:  # SNES reasons are collective: the same on every rank
        _say(f"fibrousx: failed: {exc}")
        return EXIT_FAILED
    except KeyboardInterrupt:
        _say("fibrousx: interrupted")
        return 128 + (errors.interrupted() or signal.SIGINT)
    except Exception as exc:  # a bug
        if errors.interrupted():  # PETSc reports an exception raised in its callback (the interrupt) as its own
            _say("fibrousx: interrupted")
            return 128 + errors.interrupted()
        path = _traceback_file(exc)
        agreed = MPI.COMM_WORLD.size == 1 or getattr(exc, "agreed", False)
        if not agreed or MPI.COMM_WORLD.rank == 0:
            print(f"fibrousx: internal error (a bug), {type(exc).__name__}: {exc}; the traceback is in {path}",
                  file=sys.stderr, flush=True)
        if not agreed:  # the safety net: other ranks may wait in a collective
            time.sleep(1)  # lets mpirun forward the message before it kills the job
            MPI.COMM_WORLD.Abort(EXIT_INTERNAL)
        return EXIT_INTERNAL
    finally:
        logging.getLogger("fibrousx").removeHandler(terminal)


if __name__ == "__main__":
    sys.exit(main())
