"""Fig. 4: the fibrous matrix's parameters set the reach X_t.

An elongated (α = 2/3), fully polarised (β = 1) cell contracting by 55 % of
its volume, L = 20R, rollers on all boundaries, in four matrices: the
reference λc = 1.04, χ = 50, m = 30 and one parameter changed at a time
(λc = 1.02; χ = 10; m = 0).  (a–d) aligned regions; (e) X_t/R against the
volume contraction.
"""

from __future__ import annotations

from pathlib import Path

from fibrousx import sweep
from fibrousx.results import write_json
from fibrousx.studies.fig3 import GRID, _plot_curves, aligned_contours, base

VARIANTS = {
    "λc = 1.04, χ = 50, m = 30": {},
    "λc = 1.02": {"material.lambda_c": 1.02},
    "χ = 10": {"material.chi": 10.0},
    "m = 0": {"material.m": 0.0},
}


def _case(quick, overrides, **kw):
    d = base(quick, beta=1.0, alpha=2 / 3, **kw)
    for key, value in overrides.items():
        section, name = key.split(".")
        d[section][name] = value
    return d


def run(out, quick=False) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    panels = [(label, {**_case(quick, ov), "name": f"contour_{i}"}) for i, (label, ov) in enumerate(VARIANTS.items())]
    reach = aligned_contours(out, panels, out / "fig4ad_aligned_regions.png")
    contraction = GRID["quick" if quick else "full"]["contraction"]
    rows = sweep.run({"name": "fig4e", "base": base(quick, beta=1.0, alpha=2 / 3),
                      "cases": [{"name": f"variant={i}_c={c:g}", **ov, "loading.volume_contraction": c}
                                for i, ov in enumerate(VARIANTS.values()) for c in contraction]}, out / "fig4e")
    groups = {label: (lambda r, i=i: r["case"].startswith(f"variant={i}_")) for i, label in enumerate(VARIANTS)}
    _plot_curves(out / "fig4e_contraction.png", rows, groups, title="Fig. 4e (α = 2/3, β = 1)")
    summary = {"X_t_over_R_at_55_percent": reach, "failed": [r["case"] for r in rows if r["status"] != "converged"]}
    write_json(out / "results.json", {"study": "fig4", "quick": quick, **summary})
    return summary
