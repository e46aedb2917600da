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

import math
from pathlib import Path

import numpy as np

from fibrousx import plotting
from fibrousx.fit import write_csv
from fibrousx.network import experiment, graph, io, loading
from fibrousx.network.beam import BeamSection
from fibrousx.network.measures import principal_direction
from fibrousx.network.sizing import Concentration
from fibrousx.results import write_json

#: Fibre Young's modulus (kPa) and Poisson's ratio; radius from App. A (0.25 µm).
FIBRE = {"E": 300.0, "nu": 0.3}
#: Fibre length (µm): about ten mesh sizes at 3 mg/ml (ℓ_c = 14.9 µm).
FIBRE_LENGTH = 150.0
#: Window (µm), elements per mesh size, seeds.
SIZES = {"quick": {"window": 150.0, "per_mesh_size": 3, "seeds": (1,)},
         "full": {"window": 300.0, "per_mesh_size": 4, "seeds": (1, 2, 3)}}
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
            "dissipated_to_stored_energy", "knee_strain", "stretching_dominated_strain")
    out = {k: res[k] for k in keep}
    out["initial_modulus_kPa"] = float(res["stress"][1] / res["strain"][1])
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
    red = model.axial_strain() > 0.01
    plotting.network(out / "fig1a.png", before, histogram=(res["before"]["histogram_deg"], res["before"]["histogram_density"]),
                     title="Fig. 1a: 3 mg/ml network", window=(net.width, net.height))
    plotting.network(out / "fig1b.png", after, red=red,
                     histogram=(res["after"]["histogram_deg"], res["after"]["histogram_density"]),
                     arrow_deg=principal_direction(F),
                     title="Fig. 1b: after 50 % shear (red: axial strain > 1 %)")
    return {"network": net.info, "imposed_principal_stretch_angle_deg": principal_direction(F), **_summary(res)}, res


def fig1d(out, size, log, shear):
    net, section, conc = build(3.0, size, size["seeds"][0])
    _, uni = run_test(net, section, conc, "uniaxial", size, log)
    for res in (uni, shear):
        write_csv(out / f"network_{res['mode']}.csv", res["strain"], res["stress"])
    result = experiment.fit_continuum(uni, shear)
    from fibrousx import curves

    series = []
    for res, colour in ((uni, "k"), (shear, "r")):
        model = curves.curve(result.material, res["mode"], res["strain"])
        series += [(f"network, {res['mode']}", res["strain"], res["stress"], colour + "o"),
                   (f"FibrousWang fit, {res['mode']}", res["strain"], model.nominal, colour + "-")]
    plotting.stress_strain(out / "fig1d_network.png", series, title="Fig. 1d: 3 mg/ml network and the fitted law",
                           ylabel="nominal stress (kPa)")
    return {"fitted": result.values, "errors": result.errors, "rms_kPa": result.rms, "paper": PAPER_FIT,
            "uniaxial": _summary(uni), "fit_success": result.success}


def concentration_study(out, size, log):
    rows = []
    for rho_c in CONCENTRATIONS:
        for seed in size["seeds"]:
            net, section, conc = build(rho_c, size, seed)
            _, res = run_test(net, section, conc, "shear", size, log)
            write_csv(out / f"shear_{rho_c:g}mgml_seed{seed}.csv", res["strain"], res["stress"])
            s = _summary(res)
            rows.append({"rho_c": rho_c, "seed": seed, "mesh_size_um": conc.mesh_size,
                         "initial_modulus_kPa": s["initial_modulus_kPa"], "knee_strain": s["knee_strain"],
                         "stretching_dominated_strain": s["stretching_dominated_strain"],
                         "stress_at_50_percent_kPa": s["stress_at_max_strain_kPa"], "elements": s["elements"],
                         "seconds": s["seconds"]})
    by = {}
    for r in rows:
        by.setdefault(r["rho_c"], []).append(r)
    mean = {rho: {k: float(np.mean([r[k] for r in rs])) for k in ("initial_modulus_kPa", "knee_strain",
                                                                   "stretching_dominated_strain",
                                                                   "stress_at_50_percent_kPa")}
            for rho, rs in by.items()}
    series = []
    for rho, rs in by.items():
        import csv

        with (out / f"shear_{rho:g}mgml_seed{rs[0]['seed']}.csv").open() as fh:
            table = np.array([[float(a), float(b)] for a, b in list(csv.reader(fh))[1:]])
        series.append((f"{rho:g} mg/ml", table[1:, 0], table[1:, 1], "-"))
    plotting.stress_strain(out / "concentration.png", series, title="App. A: simple shear at 2–5 mg/ml",
                           xlabel="shear strain", ylabel="nominal shear stress (kPa)", logy=True)
    return {"cases": rows, "mean": {f"{k:g}": v for k, v in mean.items()}}


def run(out, quick=False) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    size = SIZES["quick" if quick else "full"]

    def log(msg):
        print(msg, flush=True)

    ab, shear = fig1ab(out, size, log)
    summary = {"study": "networks", "quick": quick, "fibre": {**FIBRE, "r": 0.25, "length": FIBRE_LENGTH},
               "sizes": size, "fig1ab": ab, "fig1d": fig1d(out, size, log, shear),
               "concentration": concentration_study(out, size, log)}
    summary["fig1d"]["shear"] = {k: ab[k] for k in ("knee_strain", "initial_modulus_kPa", "stress_at_max_strain_kPa")}
    write_json(out / "results.json", summary)
    return {"fig1ab": {k: ab["after"][k] for k in ("peak_deg", "principal_fibre_angle_deg", "order_parameter")},
            "fit": summary["fig1d"]["fitted"],
            "concentration": summary["concentration"]["mean"],
            "time_s": math.fsum(c["seconds"] for c in summary["concentration"]["cases"])}
