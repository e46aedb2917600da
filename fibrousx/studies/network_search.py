"""App. A / Fig. 1d: a bounded search of the network's unknowns for the
paper's fitted law (issue 13 §3).

The paper gives neither the fibre length ℓ_f, nor the fibre modulus E beyond
"a few 100 kPa", nor its 3D → 2D conversion.  Our fits cannot separate χ and
E_b of a bending-dominated network (:mod:`fibrousx.fit`: "not identified"),
so the networks are compared with the paper's fitted law (λc = 1.05,
χ = 0.17, m = 1.4, E_b = 10 kPa, ν = 0.49) on what the curves identify:

- the shear knee strain (the tangent first reaches 2× its initial value;
  the paper's law never reaches the 10× of :func:`measures.knee_strain`'s
  default),
- the shear stiffening ratio (tangent at 50 % over the initial one),
- the uniaxial/shear stress ratio at 50 %,
- the initial uniaxial/shear modulus ratio E0/G0,

all independent of E (linear-elastic fibres, rigid crosslinks: every stress
is proportional to E), and the initial modulus G0, which E scales: each grid
point reports the E* that would match the paper's G0.  The distance is the
sum of |ln(network / paper)| over the four E-free quantities.

The grid (:data:`GRID`, 3 × 3 points, 3 mg/ml, the networks of
``networks.toml`` [sizes.search]: 150 µm window, seeds 1 and 2, curves
seed-averaged; each quantity's ± is the 95 % half-width of the mean of the
seeds' own values, :mod:`fibrousx.network.ensemble`: with two seeds a
coverage factor of 12.7) spans ℓ_f = 50, 100, 150 µm and the layer thickness
t = 0.5, 1, 2 fibre spacings ρ_L^(−1/2) (``Concentration.layer``; mesh size
29.8, 14.9, 7.5 µm).  The closest point is rerun at 2–5 mg/ml for G0, with
E = 300 kPa and with its E*.  The regime is read from the share of the
stored energy in stretching at 1 % shear (below one half:
bending-dominated).

Measured (these networks, this machine; ``network_search.md``): three
of the nine points do not percolate (ℓ_f = 50 µm at layers 0.5 and 1,
100 µm at 0.5).  The paper's law has knee 0.105, stiffening ratio 5.9,
σ_uni/σ_shear 3.2, E0/G0 2.95.  The closest network is ℓ_f = 150 µm,
layer 2 (mesh size 7.4 µm; distance 1.65: knee 0.18, ratio 6.5,
σ_uni/σ_shear 5.7, E0/G0 4.5); the distance falls with the layer at every
length (150 µm: 7.4, 4.3, 1.65; 100 µm: 4.6, 2.2).  Every grid point is
bending-dominated (stretching stores ≤ 0.40 of the energy at 1 % shear;
the closest 0.40).  One point beyond the grid, ℓ_f = 150 µm at layer 4
(mesh size 3.7 µm, :func:`point` run alone, 32 min here), is
stretching-dominated (0.69) and farther again (distance 2.97: knee 0.35,
ratio 2.9): the paper's law sits between, at the bending → stretching
crossover.  Matching the paper's
G0 = E_b/(2(1+ν)) = 3.4 kPa needs E* = 1.2·10⁵ kPa (120 MPa) fibres, 400×
"a few 100 kPa"; with E = 300 kPa the closest network has G0 = 3.2, 8.2,
16.6, 23.1 Pa at 2, 3, 4, 5 mg/ml, the low end of measured collagen gel
shear moduli (order 10–1000 Pa), while the paper's 3.4 kPa lies above
them.

Run ``python3 -m fibrousx.studies.network_search --out DIR``.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import logging
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from fibrousx import curves
from fibrousx.materials import FibrousWang
from fibrousx.network import ensemble, graph
from fibrousx.network import measures as nm
from fibrousx.network.beam import BeamSection
from fibrousx.network.sizing import Concentration, NetworkError
from fibrousx.results import write_json
from fibrousx.solver import ConvergenceError
from fibrousx.studies import networks

log = logging.getLogger(__name__)

#: The searched unknowns: fibre length (µm) and layer thickness (fibre spacings).
GRID = {"fibre_length": (50.0, 100.0, 150.0), "layer": (0.5, 1.0, 2.0)}
#: Fibre modulus (kPa) of the runs; the E* matching the paper's G0 is derived.
E_RUN = networks.FIBRE["E"]
#: The networks of every grid point (``networks.toml`` [sizes.search]).
SIZE = networks.SIZES["search"]
KNEE_FACTOR = 2.0
STRAIN = np.linspace(0.0, networks.MAX_STRAIN, 51)
SHAPE = ("knee_strain_shear", "stiffening_ratio_shear", "uniaxial_over_shear_at_50", "E0_over_G0")


def shape(strain, uni, shear):
    """The E-free quantities and the moduli of a pair of curves on ``STRAIN``."""
    tangent = np.diff(shear) / np.diff(strain)
    return {"knee_strain_shear": nm.knee_strain(strain, shear, KNEE_FACTOR),
            "stiffening_ratio_shear": float(tangent[-1] / nm.initial_modulus(strain, shear)),
            "uniaxial_over_shear_at_50": float(uni[-1] / shear[-1]),
            "E0_over_G0": nm.initial_modulus(strain, uni) / nm.initial_modulus(strain, shear),
            "G0_kPa": nm.initial_modulus(strain, shear), "E0_kPa": nm.initial_modulus(strain, uni)}


def paper_law() -> dict:
    """:func:`shape` of Fig. 1d's fitted law (nominal stresses)."""
    mat = FibrousWang.fig1d()  # the paper's fitted law (Fig. 1d)
    return shape(STRAIN, curves.curve(mat, "uniaxial", STRAIN).nominal, curves.curve(mat, "shear", STRAIN).nominal)


def distance(net, paper) -> float:
    """Σ |ln(network / paper)| over the E-free quantities (inf if one is missing)."""
    terms = [net[k] / paper[k] for k in SHAPE]
    return float(sum(abs(math.log(t)) for t in terms)) if all(np.isfinite(terms)) and all(
        t > 0 for t in terms) else math.inf


def _mean(results, key="stress"):
    return np.mean([np.interp(STRAIN, r["strain"], r[key]) for r in results], axis=0)


def point(rho_c, fibre_length, layer, size, modes=("uniaxial", "shear")) -> dict:
    """Seed-averaged curves of one grid point: {mode: stress on STRAIN}, the
    stretching share at 1 % shear, the network's mesh size and seconds, and
    (both modes) ``seeds``: :func:`shape` of each seed's curves, their
    :class:`~fibrousx.network.ensemble.Statistic` as a dict (the scatter)."""
    conc = Concentration(rho_c=rho_c, layer=layer)
    section = BeamSection(E=E_RUN, r=conc.r, nu=networks.FIBRE["nu"])
    tic = time.perf_counter()
    runs: dict[str, list] = {m: [] for m in modes}
    for seed in size["seeds"]:
        net = graph.random_network(size["window"], fibre_length, concentration=conc, seed=seed)
        for m in modes:
            runs[m].append(networks.run_test(net, section, conc, m, size["per_mesh_size"], quiet=True)[1])
    out = {m: _mean(r) for m, r in runs.items()}
    if "shear" in runs:
        frac = [np.interp(0.01, r["strain"][1:], r["stretching_fraction"][1:]) for r in runs["shear"]]
        out["stretching_share_at_1_percent"] = float(np.mean(frac))
    if set(modes) == {"uniaxial", "shear"}:
        each = [shape(STRAIN, *(np.interp(STRAIN, r["strain"], r["stress"]) for r in pair))
                for pair in zip(runs["uniaxial"], runs["shear"])]
        out["seeds"] = {k: dataclasses.asdict(ensemble.Statistic.of([e[k] for e in each])) for k in (*SHAPE, "G0_kPa")}
    out.update(mesh_size_um=conc.mesh_size, thickness_um=conc.thickness, seconds=time.perf_counter() - tic)
    return out


def run(out, size=SIZE) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paper = paper_law()
    rows = []
    for fibre_length, layer in itertools.product(GRID["fibre_length"], GRID["layer"]):
        row: dict[str, Any] = {"fibre_length_um": fibre_length, "layer": layer}
        try:
            p = point(3.0, fibre_length, layer, size)
        except (ConvergenceError, NetworkError) as exc:
            row.update(status="failed", error=str(exc), distance=math.inf)
            rows.append(row)
            log.info("ℓ_f %g, layer %g: failed: %s", fibre_length, layer, exc)
            continue
        q = shape(STRAIN, p["uniaxial"], p["shear"])
        row.update(status="done", **q, distance=distance(q, paper), seeds=p["seeds"],
                   E_star_kPa=E_RUN * paper["G0_kPa"] / q["G0_kPa"],
                   regime="stretching" if p["stretching_share_at_1_percent"] >= 0.5 else "bending",
                   **{k: p[k] for k in ("stretching_share_at_1_percent", "mesh_size_um", "thickness_um",
                                        "seconds")})
        rows.append(row)
        log.info("ℓ_f %g, layer %g: distance %.3g, %s", fibre_length, layer, row["distance"], row["regime"])
    best = min(rows, key=lambda r: r["distance"])
    concentration: dict[str, dict] = {}
    if math.isfinite(best["distance"]):
        for rho_c in networks.CONCENTRATIONS:
            try:
                p = point(rho_c, best["fibre_length_um"], best["layer"], size, modes=("shear",))
            except (ConvergenceError, NetworkError) as exc:
                concentration[f"{rho_c:g}"] = {"status": "failed", "error": str(exc)}
                continue
            G0 = nm.initial_modulus(STRAIN, p["shear"])
            concentration[f"{rho_c:g}"] = {"G0_Pa_at_E_run": 1e3 * G0,
                                           "G0_Pa_at_E_star": 1e3 * G0 * best["E_star_kPa"] / E_RUN,
                                           "seconds": p["seconds"]}
    summary = {"study": "network_search", "size": size, "grid": {k: list(v) for k, v in GRID.items()},
               "E_run_kPa": E_RUN, "knee_factor": KNEE_FACTOR, "paper_law": paper, "rows": rows,
               "closest": best, "concentration_of_closest": concentration,
               "seconds": float(sum(r.get("seconds", 0.0) for r in rows))}
    write_json(out / "network_search.json", summary)
    (out / "network_search.md").write_text(markdown(summary))
    return summary


def markdown(s) -> str:
    p = s["paper_law"]
    lines = [("| ℓ_f (µm) | layer t/ρ_L^(−1/2) | mesh size (µm) | knee (shear) | stiffening ratio "
              "| σ_uni/σ_shear at 50 % | E0/G0 | distance | regime (stretching share at 1 %) "
              "| E* for the paper's G0 (kPa) |"),
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
             (f"| paper's law | | | {p['knee_strain_shear']:.3g} | {p['stiffening_ratio_shear']:.3g} | "
              f"{p['uniaxial_over_shear_at_50']:.3g} | {p['E0_over_G0']:.3g} | 0 | | G0 = {p['G0_kPa']:.3g} kPa |")]
    for r in s["rows"]:
        if r["status"] != "done":
            lines.append(f"| {r['fibre_length_um']:g} | {r['layer']:g} | | failed: {r['error']} | | | | | | |")
            continue
        mark = "**" if r == s["closest"] else ""
        quantities = " | ".join(_with_error(r, k) for k in SHAPE)
        lines.append(f"| {mark}{r['fibre_length_um']:g}{mark} | {r['layer']:g} | {r['mesh_size_um']:.3g} | "
                     f"{quantities} | {mark}{r['distance']:.3g}{mark} | "
                     f"{r['regime']} ({r['stretching_share_at_1_percent']:.2f}) | {r['E_star_kPa']:.3g} |")
    if s["concentration_of_closest"]:
        lines += ["", f"| ρ_c (mg/ml) | G0 (Pa), E = {s['E_run_kPa']:g} kPa | G0 (Pa), E = E* |",
                  "| --- | --- | --- |"]
        for k, v in s["concentration_of_closest"].items():
            if "G0_Pa_at_E_run" in v:
                lines.append(f"| {k} | {v['G0_Pa_at_E_run']:.3g} | {v['G0_Pa_at_E_star']:.3g} |")
            else:
                lines.append(f"| {k} | failed: {v['error']} | |")
    return "\n".join(lines) + "\n"


def _with_error(row, key) -> str:
    """A quantity of the seed-averaged curves, ± the 95 % half-width of the
    seeds' mean (:mod:`fibrousx.network.ensemble`) where there is one."""
    error = row["seeds"][key]["error"]
    return f"{row[key]:.3g}" + ("" if error is None else f" ± {error:.2g}")


def main(argv=None):
    p = argparse.ArgumentParser(prog="python3 -m fibrousx.studies.network_search", description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, help="output folder (network_search.md, .json)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    s = run(args.out)
    print(markdown(s))


if __name__ == "__main__":
    main()
