"""Fig. 4: the fibrous matrix's parameters set the reach X_t.

An elongated (α = 2/3), fully polarised (β = 1) cell contracting by 55 % of
its volume, L = 20R, rollers on all boundaries, in four matrices: the
reference λc = 1.04, χ = 50, m = 30 and one parameter changed at a time
(λc = 1.02; χ = 10; m = 0).  (a–d) aligned regions; (e) X_t/R against the
volume contraction (the shipped study file ``fig4e.toml``).
"""

from __future__ import annotations

import copy
from pathlib import Path

from fibrousx import sweep
from fibrousx.results import is_failure, write_json
from fibrousx.studies import failures
from fibrousx.studies.fig3 import _plot_curves, aligned_contours, study

LABELS = {"reference": "λc = 1.04, χ = 50, m = 30", "lambda_c=1.02": "λc = 1.02", "chi=10": "χ = 10", "m=0": "m = 0"}


def run(out, quick=False) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    s = study("fig4e", quick)
    panels = []
    for entry in s["cases"]:
        d = copy.deepcopy(s["base"])
        for key, value in entry.items():
            if key != "name":
                section, name = key.split(".")
                d[section][name] = value
        d["name"] = f"contour_{entry['name']}"
        panels.append((LABELS[entry["name"]], d))
    reach = aligned_contours(out, panels, out / "fig4ad_aligned_regions.png")
    rows = sweep.run(s, out / "fig4e")
    groups = {LABELS[e["name"]]: (lambda r, n=e["name"]: r["case"].startswith(n + "_")) for e in s["cases"]}
    _plot_curves(out / "fig4e_contraction.png", rows, groups, title="Fig. 4e (α = 2/3, β = 1)")
    failed = {v["failed"]: v["error"] for v in reach.values() if is_failure(v)}
    if failures(rows):
        failed["fig4e"] = failures(rows)
    summary = {"X_t_over_R_at_55_percent": reach, "failed": failed}
    write_json(out / "results.json", {"study": "fig4", "quick": quick, **summary})
    return summary
