"""App. A and Fig. 1a, b, d: discrete collagen networks.

- Fig. 1a–b: a 3 mg/ml network before and after 50 % simple shear, fibres above
  1 % axial strain in red, length-weighted orientation histograms;
- Fig. 1d: the network's stress–strain curves in uniaxial tension and simple
  shear, and the FibrousWang parameters (λc, χ, m, E_b, ν) fitted to both;
- App. A: simple shear at 2, 3, 4, 5 mg/ml — initial stiffness and knee strain.

The paper gives neither the fibre length nor the fibre modulus beyond "a few
100 kPa" nor the window size; our choices are in ``networks.toml``, and
every result file records them.

Every measure is taken on each seed (an independent random network) of two
window sizes (:class:`Sizes`; 3 seeds of 120 and 150 µm quick, 5 of 200 and
300 µm full) and carries :class:`fibrousx.network.ensemble.Windows`: the
claims' value is the mean over the largest window's seeds, the error bar its
95 % half-width t₀.₉₇₅(n − 1)·s/√n, and the smaller window checks that the
mean does not move with the window beyond the seeds' scatter
(``representative``; ``statistics.md`` tabulates every measure).  Fig. 1d
fits each seed of ``fit_windows`` (the largest window only, quick).
"""

from __future__ import annotations

import dataclasses
import logging
import tomllib
from pathlib import Path

import numpy as np

from fibrousx import curves, plotting
from fibrousx.case import CaseError
from fibrousx.fit import write_csv
from fibrousx.materials import FibrousWang
from fibrousx.network import ensemble, experiment, graph, io, loading, measures
from fibrousx.network.beam import BeamSection
from fibrousx.network.sizing import Concentration
from fibrousx.results import StudyResult, read_document
from fibrousx.solver import ConvergenceError

log = logging.getLogger(__name__)

#: the study file: fibre, window sizes and seeds, concentrations
STUDY = read_document(Path(__file__).with_name("networks.toml"), tomllib.loads, CaseError)
#: Fibre Young's modulus (kPa) and Poisson's ratio; radius from App. A (0.25 µm).
FIBRE = {k: STUDY["fibre"][k] for k in ("E", "nu")}
FIBRE_LENGTH = STUDY["fibre"]["length"]
SIZES = STUDY["sizes"]
CONCENTRATIONS = tuple(STUDY["concentrations"])
MAX_STRAIN = STUDY["max_strain"]
#: the parameters of a FibrousWang law that Fig. 1d fits
FITTED = ("lambda_c", "chi", "m", "E_b", "nu")


def build(rho_c, window, seed):
    """(network, section, concentration) of App. A's sizing in a ``window`` (µm) square."""
    conc = Concentration(rho_c=rho_c)
    net = graph.random_network(window, FIBRE_LENGTH, concentration=conc, seed=seed)
    return net, BeamSection(E=FIBRE["E"], r=conc.r, nu=FIBRE["nu"]), conc


def run_test(net, section, conc, mode, per_mesh_size, quiet=False):
    """One load test to :data:`MAX_STRAIN` with ``per_mesh_size`` elements per mesh size."""
    test = loading.TESTS[mode](strain=MAX_STRAIN, thickness=conc.thickness)
    return experiment.load_test(net, section, test, element_size=conc.mesh_size / per_mesh_size, quiet=quiet)


def _finite(x) -> float | None:
    """A crossing strain; None where the curve never crosses (nan)."""
    return float(x) if x is not None and np.isfinite(x) else None


@dataclasses.dataclass
class Sizes:
    """The windows (µm, square), seeds and discretisation of one mode
    (``networks.toml``'s [sizes.quick] or [sizes.full])."""

    windows: list[float]       # every test runs at each; claims use the largest
    seeds: list[int]           # independent networks per window
    per_mesh_size: int         # beam elements per mesh size (crosslink spacing)
    fit_windows: list[float]   # the windows whose every seed is fitted (Fig. 1d)

    @classmethod
    def of(cls, table: dict, where: str) -> Sizes:
        sizes = cls([float(w) for w in table["windows"]], [int(s) for s in table["seeds"]],
                    int(table["per_mesh_size"]), [float(w) for w in table["fit_windows"]])
        if len(set(sizes.seeds)) < 2 or not set(sizes.fit_windows) <= set(sizes.windows):
            raise CaseError(f"networks.toml [{where}]: give at least two seeds, and fit_windows among windows")
        return sizes

    @property
    def window(self) -> float:
        """The largest window: the claims' values and error bars come from its seeds."""
        return max(self.windows)


@dataclasses.dataclass
class Orientation:
    """Length-weighted orientation statistics of a network state."""

    peak_deg: float
    principal_fibre_angle_deg: float
    order_parameter: float
    aligned_length_fraction: float
    aligned_fibre_angle_deg: float | None   # of the fibres above 1 % axial strain (None: none are)
    histogram_deg: np.ndarray
    histogram_density: np.ndarray

    @property
    def bin_half_width_deg(self) -> float:
        """Half the width of a histogram bin: what the peak's angle resolves."""
        return float(self.histogram_deg[1] - self.histogram_deg[0]) / 2

    @classmethod
    def of(cls, state: dict) -> Orientation:
        peak, principal, order, aligned = (float(state[k]) for k in ("peak_deg", "principal_fibre_angle_deg",
                                                                     "order_parameter", "aligned_length_fraction"))
        return cls(peak, principal, order, aligned, _finite(state.get("aligned_fibre_angle_deg")),
                   state["histogram_deg"], state["histogram_density"])


@dataclasses.dataclass
class Test:
    """One window test: the curve, its measures and the solver's costs."""

    mode: str
    strain: np.ndarray
    stress: np.ndarray
    stretching_fraction: np.ndarray
    initial_modulus_kPa: float
    stress_at_max_strain_kPa: float
    knee_strain: float | None
    stretching_dominated_strain: float | None
    elements: int
    dofs: int
    steps: int
    cutbacks: int
    newton_iterations: int
    seconds: float
    stabilised_steps: int
    dissipated_to_stored_energy: float
    max_imbalance_of_stabilised_steps: float | None
    before: Orientation
    after: Orientation

    @classmethod
    def of(cls, res: dict) -> Test:
        elements, dofs, steps, cutbacks, newton = (int(res[k]) for k in ("elements", "dofs", "steps", "cutbacks",
                                                                          "newton_iterations"))
        return cls(res["mode"], res["strain"], res["stress"], res["stretching_fraction"],
                   measures.initial_modulus(res["strain"], res["stress"]), float(res["stress"][-1]),
                   _finite(res["knee_strain"]), _finite(res["stretching_dominated_strain"]),
                   elements, dofs, steps, cutbacks, newton, float(res["seconds"]), int(res["stabilised_steps"]),
                   float(res["dissipated_to_stored_energy"]),
                   _finite(res["max_imbalance_of_stabilised_steps"]), Orientation.of(res["before"]),
                   Orientation.of(res["after"]))


#: {window: {seed: Test}} of one concentration and mode
Tests = dict[float, dict[int, Test]]


def over_seeds(tests: Tests, measure) -> ensemble.Windows:
    """``measure(test)`` of every seed at every window, with its error bar and window trend."""
    return ensemble.Windows.of({w: [measure(t) for t in by_seed.values()] for w, by_seed in tests.items()})


def load_tests(sizes: Sizes, first=None) -> dict[tuple[float, str], Tests]:
    """{(ρ_c, mode): {window: {seed: Test}}}: simple shear at every
    concentration and uniaxial tension at 3 mg/ml, each seed of each window.
    ``first`` is the shear test of 3 mg/ml at the largest window and the
    first seed, already run (Fig. 1a–b's network)."""
    runs = [(rho_c, "shear") for rho_c in CONCENTRATIONS] + [(3.0, "uniaxial")]
    out: dict[tuple[float, str], Tests] = {run: {w: {} for w in sizes.windows} for run in runs}
    for window in sizes.windows:
        for seed in sizes.seeds:
            for rho_c, mode in runs:
                if first is not None and (rho_c, mode, window, seed) == (3.0, "shear", sizes.window, sizes.seeds[0]):
                    out[rho_c, mode][window][seed] = first
                    continue
                net, section, conc = build(rho_c, window, seed)
                out[rho_c, mode][window][seed] = Test.of(run_test(net, section, conc, mode, sizes.per_mesh_size)[1])
    return out


@dataclasses.dataclass
class Shear:
    """Fig. 1a–b: a 3 mg/ml network before and after 50 % shear (the
    largest window's first seed), and the orientation measures over every
    seed and window."""

    network: dict[str, float]
    test: Test
    imposed_principal_stretch_angle_deg: float
    segments_before: np.ndarray
    segments_after: np.ndarray
    aligned: np.ndarray            # segments above 1 % axial strain
    window: tuple[float, float]
    peak_deg: ensemble.Windows     # the peak of the length-weighted histogram after shear
    peak_error_deg: float | None   # the claim's error bar: √(peak_deg.error² + half a bin²)
    aligned_fibre_angle_deg: ensemble.Windows
    aligned_length_fraction: ensemble.Windows
    order_parameter: ensemble.Windows


def fig1ab(out, sizes: Sizes) -> dict:
    """The shown network (the largest window's first seed) sheared: the
    fields of :class:`Shear` that draw it; :func:`orientations` adds the
    seeds' statistics."""
    net, section, conc = build(3.0, sizes.window, sizes.seeds[0])
    io.save(net, out / "network_3mgml.json")
    model, res = run_test(net, section, conc, "shear", sizes.per_mesh_size)
    F = np.array([[1.0, MAX_STRAIN], [0.0, 1.0]])  # the imposed simple shear
    return {"network": {k: float(v) for k, v in net.info.items() if isinstance(v, int | float)},
            "test": Test.of(res), "imposed_principal_stretch_angle_deg": measures.principal_direction(F),
            "segments_before": model.cell_points(deformed=False), "segments_after": model.cell_points(deformed=True),
            "aligned": measures.aligned(model.axial_strain()), "window": (float(net.width), float(net.height))}


def orientations(drawing: dict, tests: Tests) -> Shear:
    """Fig. 1a–b: the drawing of :func:`fig1ab` and the measures after
    shear over the seeds and windows of ``tests`` (3 mg/ml shear)."""
    peak = over_seeds(tests, lambda t: t.after.peak_deg)
    half_bin = drawing["test"].after.bin_half_width_deg
    return Shear(**drawing, peak_deg=peak,
                 peak_error_deg=None if peak.error is None else float(np.hypot(peak.error, half_bin)),
                 aligned_fibre_angle_deg=over_seeds(tests, lambda t: t.after.aligned_fibre_angle_deg),
                 aligned_length_fraction=over_seeds(tests, lambda t: t.after.aligned_length_fraction),
                 order_parameter=over_seeds(tests, lambda t: t.after.order_parameter))


@dataclasses.dataclass
class SeedFit:
    """FibrousWang fitted to one network's uniaxial and shear curves."""

    window: float
    seed: int
    fitted: dict[str, float | None]    # None: not identified by the data (fibrousx.fit)
    errors: dict[str, float | None]    # the fit's standard errors
    rms_kPa: float
    success: bool
    fibre_modulus_E_f_kPa: float
    uniaxial_to_shear_stress_ratio: float  # at the largest strain: the network's
    fitted_uniaxial_to_shear_stress_ratio: float


def fit_seed(window, seed, uni: Test, shear: Test) -> tuple[SeedFit, dict[str, np.ndarray]]:
    """The fit of one network and the fitted law's stresses at its strains, by mode."""
    result = experiment.fit_continuum({"mode": "uniaxial", "strain": uni.strain, "stress": uni.stress},
                                      {"mode": "shear", "strain": shear.strain, "stress": shear.stress})
    fitted = {t.mode: curves.curve(result.material, t.mode, t.strain).nominal for t in (uni, shear)}
    ok = {k: result.errors.get(k) is not None for k in result.values}
    return SeedFit(window, seed, {k: float(v) if ok[k] else None for k, v in result.values.items()},
                   {k: float(v) if ok[k] else None for k, v in result.errors.items()}, float(result.rms),
                   bool(result.success), float(result.material.E_f), float(uni.stress[-1] / shear.stress[-1]),
                   float(fitted["uniaxial"][-1] / fitted["shear"][-1])), fitted


@dataclasses.dataclass
class Fit:
    """Fig. 1d: FibrousWang fitted to each network's uniaxial and shear
    curves, the parameters over the seeds, beside the paper's fitted law."""

    uniaxial: Test                     # the shown network's (the largest window's first seed)
    shear: Test
    fitted_stress: dict[str, np.ndarray]   # its fitted law at its strains, by mode
    paper_stress: dict[str, np.ndarray]    # the paper's fitted law at the same strains
    paper: dict[str, float]
    paper_fibre_modulus_E_f_kPa: float
    seeds: list[SeedFit]               # every fit (the fit windows' seeds)
    parameters: dict[str, ensemble.Windows]   # λc, χ, m, E_b, ν over the fits that identify them
    not_identified: dict[str, int]     # the fits that do not identify each parameter
    fibre_modulus_E_f_kPa: ensemble.Windows
    uniaxial_to_shear_stress_ratio: ensemble.Windows
    fitted_uniaxial_to_shear_stress_ratio: ensemble.Windows
    success: bool                      # every fit converged


def fig1d(sizes: Sizes, uniaxial: Tests, shear: Tests) -> Fit:
    """Every seed of the fit windows fitted (Fig. 1d), the parameters' statistics."""
    fits, shown = [], None
    for window in sizes.fit_windows:
        for seed in sizes.seeds:
            f, stress = fit_seed(window, seed, uniaxial[window][seed], shear[window][seed])
            fits.append(f)
            if (window, seed) == (sizes.window, sizes.seeds[0]):
                shown = stress
    assert shown is not None  # the largest window is a fit window (Sizes.of)

    def over_fits(measure):
        return ensemble.Windows.of({w: [measure(f) for f in fits if f.window == w] for w in sizes.fit_windows})

    paper = FibrousWang.fig1d()  # the paper's fit to its discrete simulations
    uni, sh = uniaxial[sizes.window][sizes.seeds[0]], shear[sizes.window][sizes.seeds[0]]
    return Fit(uni, sh, shown, {t.mode: curves.curve(paper, t.mode, t.strain).nominal for t in (uni, sh)},
               {k: float(paper.parameters()[k]) for k in FITTED}, float(paper.E_f), fits,
               {k: over_fits(lambda f, k=k: f.fitted[k]) for k in FITTED},
               {k: sum(f.fitted[k] is None for f in fits) for k in FITTED},
               over_fits(lambda f: f.fibre_modulus_E_f_kPa), over_fits(lambda f: f.uniaxial_to_shear_stress_ratio),
               over_fits(lambda f: f.fitted_uniaxial_to_shear_stress_ratio), all(f.success for f in fits))


def ensemble_curve(tests, points=51):
    """Seed average of shear tests on a common strain grid: (strain,
    mean stress, mean stretching fraction of the stored energy)."""
    strain = np.linspace(0.0, MAX_STRAIN, points)
    stress = np.mean([np.interp(strain, t.strain, t.stress) for t in tests], axis=0)
    frac = np.mean([np.interp(strain[1:], t.strain[1:], t.stretching_fraction[1:]) for t in tests], axis=0)
    return strain, stress, np.concatenate([[np.nan], frac])


@dataclasses.dataclass
class Gel:
    """App. A: simple shear at one concentration: each seed's measures over
    the seeds and windows, and the largest window's seed-averaged curve."""

    rho_c: float
    mesh_size_um: float
    strain: np.ndarray
    stress: np.ndarray
    stretching_fraction: np.ndarray
    initial_modulus_kPa: ensemble.Windows
    knee_strain: ensemble.Windows                  # tangent 10× the initial (None: a seed that never reaches it)
    stretching_dominated_strain: ensemble.Windows  # stretching stores half the energy
    stress_at_50_percent_kPa: ensemble.Windows
    seeds: list[Test]                              # the largest window's


def concentration_study(sizes: Sizes, tests: dict[tuple[float, str], Tests]) -> dict[str, Gel]:
    """App. A's measures at each concentration."""
    gels = {}
    for rho_c in CONCENTRATIONS:
        shear = tests[rho_c, "shear"]
        largest = list(shear[sizes.window].values())
        strain, stress, frac = ensemble_curve(largest)
        gels[f"{rho_c:g}"] = Gel(rho_c, Concentration(rho_c=rho_c).mesh_size, strain, stress, frac,
                                 over_seeds(shear, lambda t: t.initial_modulus_kPa),
                                 over_seeds(shear, lambda t: t.knee_strain),
                                 over_seeds(shear, lambda t: t.stretching_dominated_strain),
                                 over_seeds(shear, lambda t: t.stress_at_max_strain_kPa), largest)
    return gels


@dataclasses.dataclass
class Result(StudyResult):
    study = "networks"
    quick: bool
    fibre: dict[str, float]
    sizes: Sizes
    fig1ab: Shear | None
    fig1d: Fit | None
    concentration: dict[str, Gel]
    failed: dict[str, str]


def compute(out, quick=False) -> Result:
    """The three studies; under mpirun rank 0 runs them (networks are
    serial, see :mod:`fibrousx.network.model`) and the others wait.  A load
    test that fails ends the study: its result says so."""
    from mpi4py import MPI

    from fibrousx.run import agree

    return agree(MPI.COMM_WORLD, lambda: _compute(Path(out), quick), root_only=True)


def _compute(out, quick):
    out.mkdir(parents=True, exist_ok=True)
    mode = "quick" if quick else "full"
    sizes = Sizes.of(SIZES[mode], f"sizes.{mode}")
    fibre = {**FIBRE, "r": 0.25, "length": FIBRE_LENGTH}
    try:
        drawing = fig1ab(out, sizes)
        tests = load_tests(sizes, first=drawing["test"])
        ab = orientations(drawing, tests[3.0, "shear"])
        fit = fig1d(sizes, tests[3.0, "uniaxial"], tests[3.0, "shear"])
        gels = concentration_study(sizes, tests)
    except ConvergenceError as exc:
        log.error("networks: %s", exc)
        return Result(quick, fibre, sizes, None, None, {}, {"networks": str(exc)})
    return Result(quick, fibre, sizes, ab, fit, gels, {})


def statistics(result: Result) -> dict[str, ensemble.Windows]:
    """Every measure over the seeds and windows, by name."""
    stats: dict[str, ensemble.Windows] = {}
    if result.fig1ab is not None:
        ab = result.fig1ab
        stats.update({"Fig. 1a–b peak (°)": ab.peak_deg, "Fig. 1a–b aligned fibres' angle (°)":
                      ab.aligned_fibre_angle_deg, "Fig. 1a–b aligned length fraction": ab.aligned_length_fraction,
                      "Fig. 1a–b order parameter": ab.order_parameter})
    if result.fig1d is not None:
        fit = result.fig1d
        stats.update({f"Fig. 1d {k}": w for k, w in fit.parameters.items()})
        stats.update({"Fig. 1d E_f (kPa)": fit.fibre_modulus_E_f_kPa,
                      "Fig. 1d σ_uni/σ_shear at 50 %, network": fit.uniaxial_to_shear_stress_ratio,
                      "Fig. 1d σ_uni/σ_shear at 50 %, fitted law": fit.fitted_uniaxial_to_shear_stress_ratio})
    for c, g in result.concentration.items():
        stats.update({f"App. A {c} mg/ml G0 (kPa)": g.initial_modulus_kPa,
                      f"App. A {c} mg/ml knee strain (10× tangent)": g.knee_strain,
                      f"App. A {c} mg/ml stretching-dominated strain": g.stretching_dominated_strain,
                      f"App. A {c} mg/ml stress at 50 % (kPa)": g.stress_at_50_percent_kPa})
    return stats


def statistics_table(result: Result) -> str:
    """Markdown: each measure's mean ± 95 % half-width (n) per window, the
    trend from the smallest to the largest window and whether it lies within
    the scatter."""
    def cell(s: ensemble.Statistic) -> str:
        if s.mean is None:
            return "—"
        return f"{s.mean:.3g}" + ("" if s.error is None else f" ± {s.error:.2g}") + f" ({s.n})"

    windows = [f"{w:g}" for w in sorted(result.sizes.windows)]
    lines = ["| measure | " + " | ".join(f"{w} µm: mean ± 95 % (n)" for w in windows)
             + " | trend (largest − smallest) | representative |",
             "| --- |" + " --- |" * (len(windows) + 2)]
    for name, w in statistics(result).items():
        trend = "—" if w.trend is None else f"{w.trend:.2g} ± {w.trend_error:.2g}"
        ok = {True: "yes", False: "**no**", None: "not checked"}[w.representative]
        lines.append(f"| {name} | " + " | ".join(cell(w.windows[k]) if k in w.windows else "not run"
                                                  for k in windows) + f" | {trend} | {ok} |")
    return "\n".join(lines) + "\n"


def plot(result: Result, out) -> None:
    out = Path(out)
    (out / "statistics.md").write_text(statistics_table(result))
    ab, fit = result.fig1ab, result.fig1d
    seeds, window = result.sizes.seeds, result.sizes.window
    if ab is not None:
        t = ab.test
        plotting.network(out / "fig1a.png", ab.segments_before,
                         histogram=(t.before.histogram_deg, t.before.histogram_density),
                         title="Fig. 1a: 3 mg/ml network", window=ab.window)
        plotting.network(out / "fig1b.png", ab.segments_after, red=ab.aligned,
                         histogram=(t.after.histogram_deg, t.after.histogram_density),
                         arrow_deg=ab.imposed_principal_stretch_angle_deg,
                         title="Fig. 1b: after 50 % shear (red: axial strain > 1 %)")
    if fit is not None:
        ours, paper = [], []
        for t, colour in ((fit.uniaxial, "k"), (fit.shear, "r")):
            write_csv(out / f"network_{t.mode}.csv", t.strain, t.stress)
            ours += [(f"network, {t.mode}", t.strain, t.stress, colour + "o"),
                     (f"FibrousWang fit, {t.mode}", t.strain, fit.fitted_stress[t.mode], colour + "-")]
            paper.append((f"paper's fitted law, {t.mode}", t.strain, fit.paper_stress[t.mode], colour + "-"))
        p = fit.paper
        plotting.side_by_side(out / "fig1d_network.png", [
            (f"paper: λc {p['lambda_c']:g}, χ {p['chi']:g}, m {p['m']:g}, E_b {p['E_b']:g} kPa", paper),
            (f"ours: 3 mg/ml network (seed {seeds[0]}, {window:g} µm), its fit", ours)],
            ylabel="nominal stress (kPa)")
    for g in result.concentration.values():
        for seed, t in zip(seeds, g.seeds):
            write_csv(out / f"shear_{g.rho_c:g}mgml_seed{seed}.csv", t.strain, t.stress,
                      {"stretching_fraction": t.stretching_fraction})
        write_csv(out / f"shear_{g.rho_c:g}mgml_mean.csv", g.strain, g.stress,
                  {"stretching_fraction": g.stretching_fraction})
    if result.concentration:
        plotting.stress_strain(out / "concentration.png",
                               [(f"{g.rho_c:g} mg/ml", g.strain[1:], g.stress[1:], "-")
                                for g in result.concentration.values()],
                               title=f"App. A: simple shear, mean of {len(seeds)} networks ({window:g} µm)",
                               xlabel="shear strain", ylabel="nominal shear stress (kPa)", logy=True)
