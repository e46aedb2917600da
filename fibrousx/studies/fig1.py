"""Fig. 1c–d: constitutive curves of the fibrous law in uniaxial tension and
simple shear, with the knee at the critical stretch λc."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fibrousx import curves, plotting
from fibrousx.fit import write_csv
from fibrousx.materials import FibrousWang
from fibrousx.results import write_json

#: (panel, preset, modes, largest strain) of Fig. 1c–d.
PANELS = (
    ("fig1c", FibrousWang.fig1c, ("uniaxial",), 0.3),
    ("fig1d", FibrousWang.fig1d, ("uniaxial", "shear"), 0.5),
)


def critical_strain(mode: str, lambda_c: float) -> float:
    """Strain at which the largest principal stretch reaches λc: λc − 1 in
    uniaxial tension, γ = λc − 1/λc in simple shear (λmax = γ/2 + √(1 + γ²/4))."""
    return lambda_c - 1 if mode == "uniaxial" else lambda_c - 1 / lambda_c


def knee(c: curves.Curve, lambda_c: float) -> dict:
    """Tangent moduli at half and twice the critical strain, and their ratio."""
    slope = np.gradient(c.nominal, c.strain)
    eps_c = critical_strain(c.mode, lambda_c)
    below = float(np.interp(eps_c / 2, c.strain, slope))
    above = float(np.interp(min(eps_c * 2, c.strain[-1]), c.strain, slope))
    return {"critical_strain": eps_c, "slope_below": below, "slope_above": above, "stiffening": above / below}


def run(out, quick=False, points=101) -> dict:
    """Material-point curves are cheap: ``quick`` changes nothing."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {}
    for panel, preset, modes, max_strain in PANELS:
        mat = preset()
        strain = np.linspace(0, max_strain, points)
        series, entry = [], {"material": type(mat).__name__, "parameters": mat.parameters(), "curves": {}}
        for mode, style in zip(modes, ("r-", "b--")):
            c = curves.curve(mat, mode, strain)
            write_csv(out / f"{panel}_{mode}.csv", c.strain, c.nominal,
                      {"cauchy": c.cauchy, "lateral_stretch": c.lateral_stretch})
            series.append((f"{mode}, nominal", c.strain, c.nominal, style))
            entry["curves"][mode] = {"csv": f"{panel}_{mode}.csv", "knee": knee(c, mat.lambda_c),
                                     "stress_at_max_strain": float(c.nominal[-1])}
        plotting.stress_strain(
            out / f"{panel}.png", series,
            title=f"{panel}: λc={mat.lambda_c:g}, χ={mat.chi:g}, m={mat.m:g}, E_b={mat.E_b:g} kPa, ν={mat.nu:g}",
            xlabel="strain", ylabel="nominal stress (kPa)", marks=[(critical_strain(mode, mat.lambda_c), f"λmax = λc ({mode})") for mode in modes],
        )
        entry["plot"] = f"{panel}.png"
        summary[panel] = entry
    write_json(out / "results.json", {"study": "fig1", **summary})
    return summary
