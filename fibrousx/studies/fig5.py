"""Fig. 5: how deep a cell on a gel senses, on linear, neo-Hookean and
fibrous substrates of thickness H.

A circular cell of radius R on the top of a gel disc (radius L = 10R,
thickness H from 2/3 R to 10/3 R) pulls its contact patch radially inwards,
u_r = −0.2 r (NOTES 13); the bottom is clamped to glass, all other surfaces
are free.  (g) u(X)/u0 on the surface; (h) the sensing distance X_c/R where
it has decayed to 10 % (NOTES 11), against H/R.  The fibrous gel has
λc = 1.02, χ = 50, m = 30; E_b = 1, ν = 0.3 for all.  Where u/u0 stays above
0.1 out to the free edge r = L, X_c is reported as "> L" (nan in the table).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fibrousx import plotting, sweep
from fibrousx.case import Case
from fibrousx.results import write_json
from fibrousx.run import run as run_case
from fibrousx.studies.fig2 import radial_displacement_field

MATERIALS = ("linear", "neo-Hookean", "fibrous")


def study(quick):
    """The shipped study file ``fig5.toml``."""
    return sweep.load(Path(__file__).with_name("fig5.toml"), quick=quick)


def contour_panels(out, s):
    """(a–f): u_r/u0 in the (r, z) section, thinnest and thickest gel."""
    panels = []
    H = s["grid"]["geometry.H"]
    for thickness in (H[0], H[-1]):
        for name, _, d in sweep.expand({**s, "grid": {"geometry.H": [thickness]}}):
            d = {**d, "name": f"contour_{name}"}
            got = {}
            run_case(Case.from_dict(d), out / d["name"], quiet=True, fields=False, on_converged=lambda p, r: got.update(
                f=radial_displacement_field(p, u0=-d["loading"]["epsilon_a"] * d["geometry"]["R"], radial_only=True)))
            panels.append((f"{name.split('_H=')[0]}, H = {thickness:.2g}R", *got["f"]))
    plotting.contours(out / "fig5af_contours.png", panels[:3], extent=6.0, ylim=(-H[0], 0), label="u(X) / u0")
    plotting.contours(out / "fig5df_contours.png", panels[3:], extent=6.0, ylim=(-H[-1], 0), label="u(X) / u0")


def run(out, quick=False) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    s = study(quick)
    contour_panels(out, s)
    rows = sweep.run(s, out / "cases")
    thickness = s["grid"]["geometry.H"]

    Xc = {name: [] for name in MATERIALS}
    profiles = []
    for r in rows:
        name, H = r["case"].split("_H=", 1)
        res = json.loads((out / "cases" / r["case"] / "results.json").read_text())
        xc = res.get("measures", {}).get("X_c_over_R", float("nan"))
        Xc[name].append(float("nan") if xc is None else xc)
        if np.isclose(float(H), [thickness[0], thickness[-1]], atol=5e-3).any():
            p = res["measures"]["profile_surface"]
            style = {"linear": "k", "neo-Hookean": "b", "fibrous": "r"}[name] + ("--" if float(H) < 1 else "-")
            profiles.append((f"{name}, H = {float(H):.2g}R", np.array(p["X_over_R"]), np.array(p["u_over_u0"]), style))
    plotting.stress_strain(out / "fig5g_surface_profiles.png", profiles, title="Fig. 5g", xlabel="X / R",
                           ylabel="u(X) / u0")
    plotting.stress_strain(out / "fig5h_sensing_distance.png",
                           [(n, np.array(thickness), np.array(v), s + "o-")
                            for (n, v), s in zip(Xc.items(), ("k", "b", "r"))],
                           title="Fig. 5h (nan: beyond the disc edge)", xlabel="H / R", ylabel="X_c / R")
    summary = {"H_over_R": thickness, "X_c_over_R": Xc,
               "failed": [r["case"] for r in rows if r["status"] != "converged"]}
    write_json(out / "results.json", {"study": "fig5", "quick": quick, **summary})
    return summary
