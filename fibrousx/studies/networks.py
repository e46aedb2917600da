"""App. A and Fig. 1a, b, d: discrete collagen networks.

- Fig. 1a–b: a 3 mg/ml network before and after 50 % simple shear, fibres above
  1 % axial strain in red, length-weighted orientation histograms;
- Fig. 1d: the network's stress–strain curves in uniaxial tension and simple
  shear, and the FibrousWang parameters (λc, χ, m, E_b, ν) fitted to both;
- App. A: simple shear at 2, 3, 4, 5 mg/ml — initial stiffness and knee strain.

The paper gives neither the fibre length nor the fibre modulus beyond "a few
100 kPa" nor the window size; our choices are in :data:`FIBRE`,
:data:`FIBRE_LENGTH` and :data:`SIZES`, and every result file records them.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from fibrousx import curves, plotting
from fibrousx.fit import write_csv
from fibrousx.materials import FibrousWang
from fibrousx.network import experiment, graph, io, loading, measures
from fibrousx.network.beam import BeamSection
from fibrousx.network.sizing import Concentration
from fibrousx.results import write_json
from fibrousx.solver import ConvergenceError

log = logging.getLogger(__name__)

#: Fibre Young's modulus (kPa) and Poisson's ratio; radius from App. A (0.25 µm).
FIBRE = {"E": 300.0, "nu": 0.3}
#: Fibre length (µm): about ten mesh sizes at 3 mg/ml (ℓ_c = 14.9 µm).
FIBRE_LENGTH = 150.0
#: Window (µm), elements per mesh size, seeds.
SIZES = {"quick": {"window": 150.0, "per_mesh_size": 3, "seeds": (1, 2)},
         "full": {"window": 300.0, "per_mesh_size": 4, "seeds": (1, 2, 3, 4, 5)}}
CONCENTRATIONS = (2.0, 3.0, 4.0, 5.0)
#: Fig. 1d's fit to the paper's discrete simulations.
PAPER_FIT = {"lambda_c": 1.05, "chi": 0.17, "m": 1.4, "E_b": 10.0, "nu": 0.49}
MAX_STRAIN = 0.5


def build(rho_c, size, seed):
    """(network, section, concentration) of App. A's sizing."""
    conc = Concentration(rho_c=rho_c)
    net = graph.random_network(size["window"], FIBRE_LENGTH, concentration=conc, seed=seed)
    return net, BeamSection(E=FIBRE["E"], r=conc.r, nu=FIBRE["nu"]), conc


def run_test(net, section, conc, mode, size, log):
    test = loading.TESTS[mode](strain=MAX_STRAIN, thickness=conc.thickness)
    return experiment.load_test(net, section, test, element_size=conc.mesh_size / size["per_mesh_size"], log=log)


def _summary(res):
    keep = ("mode", "elements", "dofs", "steps", "cutbacks", "newton_iterations", "seconds", "stabilised_steps",
            "dissipated_to_stored_energy", "max_imbalance_of_stabilised_steps", "knee_strain",
            "stretching_dominated_strain")
    out = {k: res[k] for k in keep}
    out["initial_modulus_kPa"] = measures.initial_modulus(res["strain"], res["stress"])
    out["stress_at_max_strain_kPa"] = float(res["stress"][-1])
    for when in ("before", "after"):
        out[when] = {k: v for k, v in res[when].items() if k not in ("histogram_deg",)}
    return out


def fig1ab(out, size, log):
    net, section, conc = build(3.0, size, size["seeds"][0])
    io.save(net, out / "network_3mgml.json")
    model, res = run_test(net, section, conc, "shear", size, log)
    F = np.array([[1.0, MAX_STRAIN], [0.0, 1.0]])  # the imposed simple shear
    before = model.cell_points(deformed=False)
    after = model.cell_points(deformed=True)
    red = measures.aligned(model.axial_strain())
    plotting.network(out / "fig1a.png", before, histogram=(res["before"]["histogram_deg"], res["before"]["histogram_density"]),
                     title="Fig. 1a: 3 mg/ml network", window=(net.width, net.height))
    plotting.network(out / "fig1b.png", after, red=red,
                     histogram=(res["after"]["histogram_deg"], res["after"]["histogram_density"]),
                     arrow_deg=measures.principal_direction(F),
                     title="Fig. 1b: after 50 % shear (red: axial strain > 1 %)")
    return {"network": net.info, "imposed_principal_stretch_angle_deg": measures.principal_direction(F), **_summary(res)}, res


def fig1d(out, size, log, shear):
    net, section, conc = build(3.0, size, size["seeds"][0])
    _, uni = run_test(net, section, conc, "uniaxial", size, log)
    for res in (uni, shear):
        write_csv(out / f"network_{res['mode']}.csv", res["strain"], res["stress"])
    result = experiment.fit_continuum(uni, shear)
    series = []
    for res, colour in ((uni, "k"), (shear, "r")):
        model = curves.curve(result.material, res["mode"], res["strain"])
        series += [(f"network, {res['mode']}", res["strain"], res["stress"], colour + "o"),
                   (f"FibrousWang fit, {res['mode']}", res["strain"], model.nominal, colour + "-")]
    plotting.stress_strain(out / "fig1d_network.png", series, title="Fig. 1d: 3 mg/ml network and the fitted law",
                           ylabel="nominal stress (kPa)")
    paper = FibrousWang(**PAPER_FIT)
    return {"fitted": result.values, "errors": result.errors, "rms_kPa": result.rms, "paper": PAPER_FIT,
            "fibre_modulus_E_f_kPa": float(result.material.E_f),
            "paper_fibre_modulus_E_f_kPa": float(paper.E_f),
            "uniaxial": _summary(uni), "fit_success": result.success}


def ensemble(results, points=51):
    """Seed average of shear results on a common strain grid: (strain,
    mean stress, mean stretching fraction of the stored energy)."""
    strain = np.linspace(0.0, MAX_STRAIN, points)
    stress = np.mean([np.interp(strain, r["strain"], r["stress"]) for r in results], axis=0)
    frac = np.mean([np.interp(strain[1:], r["strain"][1:], r["stretching_fraction"][1:]) for r in results], axis=0)
    return strain, stress, np.concatenate([[np.nan], frac])


def concentration_study(out, size, log, done=None):
    """Shear at each concentration, several seeds: the seed-averaged curve's
    initial modulus (secant to 1 %), knee strain (tangent 10× the initial) and
    the strain where stretching carries half the stored energy.  ``done``
    maps (ρ_c, seed) to results already computed (Fig. 1a–b's network)."""
    rows, mean, series = [], {}, []
    for rho_c in CONCENTRATIONS:
        results = []
        for seed in size["seeds"]:
            res = (done or {}).get((rho_c, seed))
            if res is None:
                _, res = run_test(*build(rho_c, size, seed), "shear", size, log)
            write_csv(out / f"shear_{rho_c:g}mgml_seed{seed}.csv", res["strain"], res["stress"],
                      {"stretching_fraction": res["stretching_fraction"]})
            results.append(res)
            rows.append({"rho_c": rho_c, "seed": seed, "mesh_size_um": Concentration(rho_c=rho_c).mesh_size,
                         **{k: res[k] for k in ("elements", "seconds", "stabilised_steps", "dissipated_to_stored_energy",
                                                "max_imbalance_of_stabilised_steps", "stretching_dominated_strain")},
                         "stress_at_50_percent_kPa": float(res["stress"][-1])})
        strain, stress, frac = ensemble(results)
        write_csv(out / f"shear_{rho_c:g}mgml_mean.csv", strain, stress, {"stretching_fraction": frac})
        mean[f"{rho_c:g}"] = {"initial_modulus_kPa": measures.initial_modulus(strain, stress),
                              "knee_strain": measures.knee_strain(strain, stress),
                              "stretching_dominated_strain": measures.crossing(strain, frac, 0.5),
                              "stress_at_50_percent_kPa": float(stress[-1]), "seeds": len(results)}
        series.append((f"{rho_c:g} mg/ml", strain[1:], stress[1:], "-"))
    plotting.stress_strain(out / "concentration.png", series,
                           title=f"App. A: simple shear, mean of {len(size['seeds'])} networks",
                           xlabel="shear strain", ylabel="nominal shear stress (kPa)", logy=True)
    return {"cases": rows, "mean": mean}


def run(out, quick=False) -> dict:
    """The three studies; under mpirun rank 0 runs them (networks are
    serial, see :mod:`fibrousx.network.model`) and the others wait.  A load
    test that fails ends the study: its results.json says so."""
    from mpi4py import MPI

    from fibrousx.run import agree

    comm = MPI.COMM_WORLD
    return agree(comm, lambda: _run(Path(out), quick), root_only=True)


def _run(out, quick):
    out.mkdir(parents=True, exist_ok=True)
    size = SIZES["quick" if quick else "full"]
    try:
        ab, shear = fig1ab(out, size, log.info)
        summary = {"study": "networks", "quick": quick, "fibre": {**FIBRE, "r": 0.25, "length": FIBRE_LENGTH},
                   "sizes": size, "fig1ab": ab, "fig1d": fig1d(out, size, log.info, shear),
                   "concentration": concentration_study(out, size, log.info, done={(3.0, size["seeds"][0]): shear})}
    except ConvergenceError as exc:
        log.error("networks: %s", exc)
        failed = {"networks": str(exc)}
        write_json(out / "results.json", {"study": "networks", "quick": quick, "status": "failed", "failed": failed})
        return {"failed": failed}
    summary["fig1d"]["shear"] = {k: ab[k] for k in ("knee_strain", "initial_modulus_kPa", "stress_at_max_strain_kPa")}
    write_json(out / "results.json", summary)
    return {"fig1ab": {k: ab["after"][k] for k in ("peak_deg", "principal_fibre_angle_deg", "order_parameter")},
            "fit": summary["fig1d"]["fitted"],
            "concentration": summary["concentration"]["mean"],
            "concentration_solve_time_s": math.fsum(c["seconds"] for c in summary["concentration"]["cases"])}
