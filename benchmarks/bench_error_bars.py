"""Error bars of the headline numbers: each on three meshes of one family
(one factor scaling the whole size field, :mod:`fibrousx.gridconvergence`),
with the observed order, the GCI and the asymptotic verdict.

    stack/run python3 benchmarks/bench_error_bars.py                # fig3, fig5: the full meshes × (1, √2, 2)
    stack/run python3 benchmarks/bench_error_bars.py fig3 --scale 0.5  # the same family from half their size
    stack/run python3 benchmarks/bench_error_bars.py shell          # X_t measures against the radial solver, per mesh

fig3: the study's base case (λc = 1.04, χ = 50, m = 30, 55 % volume
contraction, L = 20R, rollers) at α = 0 (the sphere) and at α = 2/3,
β = 1: X_t/R as today (cell midpoints over the region; sampled along the
long axis) and root-found along the long axis and over the region
(:mod:`fibrousx.level_sets`), and u/u0 at 3R on the long axis.  fig5: the
thinnest gel H = 2/3 R, fibrous and neo-Hookean: X_c/R as today (linear
interpolation between profile samples) and root-found.  shell: a sphere in
the shell ρ ≤ 20 (25 % contraction, λc = 1.02, χ = 50, m = 30; P2 on
second-order geometry), whose X_t the radial solver gives: the error of
each X_t measure on seven meshes of one family, h_cell = 0.025 to 0.2.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fibrousx import gridconvergence, level_sets, measures
from fibrousx.case import Case
from fibrousx.problem import CellProblem
from fibrousx.studies import fig3, fig5

#: Formal orders (README "Why these orders"): u about 2 (P2 across the
#: unresolved fibre transition layer); X_t and X_c, level sets, 1 with the
#: bands the studies use (:mod:`fibrousx.gridconvergence`); the observed
#: orders called asymptotic.
FORMAL = {"u_over_u0_3R": 2.0}
BANDS = {"u_over_u0_3R": (1.0, 3.0), "X_c (today)": gridconvergence.DISPLACEMENT_LEVEL_SET_BAND,
         "X_c root-found": gridconvergence.DISPLACEMENT_LEVEL_SET_BAND}
LEVEL_SET = (gridconvergence.LEVEL_SET_FORMAL, gridconvergence.STRETCH_LEVEL_SET_BAND)


class ByName(dict):
    """A mapping with one value for every name it does not hold."""

    def __init__(self, values, other):
        super().__init__(values)
        self.other = other

    def get(self, name, default=None):
        return super().get(name, self.other)


def runner(case, measure):
    """run_case for :func:`fibrousx.gridconvergence.on_mesh_family`: solve
    ``case`` on the member geometry, print and return ``measure(problem)``."""

    def run_case(geometry):
        tic = time.perf_counter()
        p = CellProblem(geometry, case.material, case.contraction, degree=case.degree, boundaries=case.boundaries)
        p.solve(**case.stepping)
        out = measure(p)
        print(f"    h_cell = {geometry.h_cell:.4f}: {p.dofs()} dofs, {time.perf_counter() - tic:.1f} s: "
              + ", ".join(f"{k} {fmt(v)}" for k, v in out.items()), flush=True)
        p.solver.destroy()
        return out

    return run_case


def fig3_measures(p, lambda_c):
    region = measures.aligned_region(p, lambda_c)
    u = measures.displacement_profile(p, "z", np.array([p.geometry.b, 3.0]))
    return {"X_t midpoints (today)": region["max"], "X_t long axis, sampled (today)": region["long_axis"],
            "X_t long axis, root-found": level_sets.transmission_distance(p, lambda_c).from_centre,
            "X_t region, root-found": level_sets.region_reach(p, lambda_c)["from_centre"],
            "u_over_u0_3R": float(u[1] / u[0])}


def fig5_measures(p):
    X, u = measures.line_profile(p, "surface")
    return {"X_c (today)": measures.sensing_distance(X, u), "X_c root-found": level_sets.sensing_distance(p)}


def shell():
    """The error of each X_t measure against the radial solver, per mesh."""
    from fibrousx.geometry import AxisymmetricCell
    from fibrousx.loading import Contraction
    from fibrousx.materials import FibrousWang
    from fibrousx.verification.spherical import solve_radial

    material, lambda_c = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.02, m=30.0), 1.02
    exact = solve_radial(material, 0.25, 20.0).transmission_distance(lambda_c)
    print(f"shell: radial solver X_t = {exact:.5f}; errors of X_t/R per mesh (h_cell, growth = 2 h_cell, "
          "h_max = 50 h_cell)")
    base = AxisymmetricCell(L=20.0, outer="sphere", order=2, h_cell=0.1, growth=0.2, h_max=5.0)
    for factor in (2.0, np.sqrt(2), 1.0, 1 / np.sqrt(2), 0.5, 0.5 / np.sqrt(2), 0.25):
        geometry = gridconvergence.scaled(base, factor)
        p = CellProblem(geometry, material, Contraction.isotropic(0.25))
        p.solve()
        region = measures.aligned_region(p, lambda_c)
        out = {"midpoints (today)": region["max"], "long axis sampled (today)": measures.long_axis_reach(p, lambda_c)}
        for degree in (1, 2):
            out[f"long axis P{degree}"] = level_sets.transmission_distance(p, lambda_c, degree=degree).from_centre
            out[f"equator P{degree}"] = level_sets.transmission_distance(p, lambda_c, (1.0, 0.0), degree).from_centre
        out["region P2"] = level_sets.region_reach(p, lambda_c)["from_centre"]
        print(f"  h_cell {geometry.h_cell:.4f} ({p.dofs()} dofs): "
              + ", ".join(f"{k} {v - exact:+.4f}" for k, v in out.items()), flush=True)
        p.solver.destroy()


def fmt(v):
    return f"> {v['value']:.4f}" if isinstance(v, dict) else f"{v:.5f}"


def report(title, records):
    print(title)
    for name, r in records.items():
        if r.bound:
            print(f"  {name:34s} > {r.value:.4f} ({r.reason})")
            continue
        verdict = "asymptotic" if r.asymptotic else r.reason
        print(f"  {name:34s} {r.value:.5f} ± {r.error:.2g}  order {r.order:.3g}  extrapolated "
              f"{r.extrapolated:.5f}  values {', '.join(f'{v:.5f}' for v in r.values)}  [{verdict}]")


def cases(which, factor):
    if "fig3" in which:
        for alpha, beta in ((0.0, 0.0), (2 / 3, 1.0)):
            d = fig3.corner_case(False, alpha, beta)
            case = Case.from_dict(d)
            measure = lambda p, c=case: fig3_measures(p, c.lambda_c)  # noqa: E731
            yield (f"fig3 α = {alpha:.3g}, β = {beta:g}", runner(case, measure),
                   gridconvergence.scaled(case.geometry, factor))
    if "fig5" in which:
        base = fig5.study(False)
        materials = {c["name"]: c["material"] for c in base["cases"] if "material" in c}
        for name in ("fibrous", "neo-Hookean"):
            d = {**base["base"], "material": materials[name], "name": name}
            d["geometry"] = {**d["geometry"], "H": base["grid"]["geometry.H"][0]}
            case = Case.from_dict(d)
            yield f"fig5 {name}, H = 2/3 R", runner(case, fig5_measures), gridconvergence.scaled(case.geometry, factor)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("which", nargs="*", choices=["fig3", "fig5", "shell"], help="default: fig3 and fig5")
    parser.add_argument("--scale", type=float, default=1.0, help="the family's finest member: the studies' full mesh "
                        "times this factor")
    args = parser.parse_args()
    if "shell" in args.which:
        shell()
    figures = [w for w in args.which if w != "shell"] if args.which else ["fig3", "fig5"]
    for title, run_case, geometry in cases(figures, args.scale):
        print(f"{title}: h_cell = {geometry.h_cell:g}, growth = {geometry.growth:g}, h_max = {geometry.h_max:g} "
              f"× {', '.join(f'{f:.4g}' for f in gridconvergence.FACTORS)}", flush=True)
        tic = time.perf_counter()
        records = gridconvergence.on_mesh_family(run_case, geometry, band=ByName(BANDS, LEVEL_SET[1]),
                                                 formal=ByName(FORMAL, LEVEL_SET[0]))
        report(f"  ({time.perf_counter() - tic:.0f} s)", records)


if __name__ == "__main__":
    main()
