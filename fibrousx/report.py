"""The reproduction report: the paper's headline numbers beside ours.

``fibrousx report DIR`` reads ``DIR/fig*/results.json`` (written by
``fibrousx reproduce``) and writes ``DIR/report.md`` and ``DIR/report.html``
(figures embedded).  Each row states the paper's claim, our figure, and
where they differ, by how much.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

from fibrousx.results import atomic_write_text, provenance


def _load(d: Path, study):
    f = d / study / "results.json"
    return json.loads(f.read_text()) if f.exists() else None


def _fmt(x, digits=3):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "beyond the domain"
    return f"{x:.{digits}g}"


def _reached(x):
    return "not reached" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def _differs(ours, paper):
    """'+12 % against the paper' (empty where ours is undefined)."""
    if ours is None or (isinstance(ours, float) and math.isnan(ours)):
        return ""
    return f"{100 * (ours / paper - 1):+.0f} % against the paper"


def _row(figure, claim, paper, ours, note=""):
    return {"figure": figure, "claim": claim, "paper": paper, "fibrousx": ours, "note": note}


def headline_rows(d: Path) -> list[dict]:
    """[{figure, claim, paper, fibrousx, note}] for the studies found in ``d``."""
    rows = []
    net = _load(d, "networks")
    if net:
        ab, fd, conc = net["fig1ab"], net["fig1d"], net["concentration"]["mean"]
        b, a = ab["before"], ab["after"]
        rows.append(
            _row(
                "1a–b",
                "under 50 % shear the orientation distribution peaks near the tensile direction",
                "peak close to 45°",
                f"histogram peak {b['peak_deg']:.0f}° → {a['peak_deg']:.0f}°; fibres > 1 % strain along "
                f"{_fmt(a.get('aligned_fibre_angle_deg'), 2)}° ({100 * a['aligned_length_fraction']:.0f} % of "
                f"the length); order {b['order_parameter']:.2f} → {a['order_parameter']:.2f}",
                f"the principal stretch of γ = 0.5 lies at {ab['imposed_principal_stretch_angle_deg']:.0f}° "
                "(45° only as γ → 0)",
            )
        )
        fit, paper = fd["fitted"], fd["paper"]

        def params(p):
            return f"λc {p['lambda_c']:.3g}, χ {p['chi']:.3g}, m {p['m']:.3g}, E_b {p['E_b']:.3g} kPa, ν {p['nu']:.3g}"

        rows.append(
            _row(
                "1d",
                "FibrousWang fitted to network uniaxial + shear curves",
                params(paper),
                f"{params(fit)}; fibre phase E_f {fd['fibre_modulus_E_f_kPa']:.3g} kPa (paper's "
                f"{fd['paper_fibre_modulus_E_f_kPa']:.3g})",
                f"λc {_differs(fit['lambda_c'], paper['lambda_c'])}, m {_differs(fit['m'], paper['m'])}; our "
                "slender fibres (r = 0.25 µm, mesh size 15 µm) make a bending-dominated "
                "network that stiffens ~10³×, so E_b is only bounded above (χ and E_b trade off, E_f is fixed) "
                "and stresses depend on the unstated 3D → 2D conversion (layer thickness = fibre spacing)",
            )
        )
        rows.append(
            _row(
                "App. A",
                "denser gels: higher initial stiffness, smaller knee strain",
                "qualitative (2–5 mg/ml)",
                "; ".join(f"{k} mg/ml: G0 {v['initial_modulus_kPa']:.2g} kPa, knee (stretching stores half the "
                          f"energy) {_reached(v['stretching_dominated_strain'])}" for k, v in conc.items()),
                "seed-averaged curves; the tangent reaches 10× its initial value at "
                + ", ".join(_reached(v["knee_strain"]) for v in conc.values()),
            )
        )
    f2 = _load(d, "fig2")
    if f2:
        c = f2["cases"]
        rows.append(
            _row(
                "2a",
                "fibrous range of the displacement (decay to 1 %)",
                "> 20 R",
                f"{_fmt(c['fibrous m=0']['range_1_percent_over_R'])} R (m = 0), "
                f"{_fmt(c['fibrous m=30']['range_1_percent_over_R'])} R (m = 30); linear "
                f"{_fmt(c['linear']['range_1_percent_over_R'])} R",
                "decay to 10 %: fibrous m = 0 "
                f"{_fmt(c['fibrous m=0']['range_10_percent_over_R'])} R, linear "
                f"{_fmt(c['linear']['range_10_percent_over_R'])} R; fixed vs roller boundaries at "
                f"50R: u/u0 = {_fmt(c['fibrous m=0, fixed']['u_over_u0_at']['50R'])} vs "
                f"{_fmt(c['fibrous m=0']['u_over_u0_at']['50R'])} (the paper's periodic-image effect)",
            )
        )
    f3 = _load(d, "fig3")
    if f3:
        lo, hi = f3["range"]
        corner = f3["X_t_over_R_corners"].get("α = 0.67, β = 1")
        rows.append(
            _row(
                "3e",
                "X_t/R over the α × β phase diagram",
                "4 – 20",
                f"{_fmt(lo)} – {_fmt(hi)}",
                "X_t beyond L = 20R means the aligned " "region reaches the outer boundary (box corners lie at 28R)",
            )
        )
        rows.append(_row("3e", "X_t/R at α = 2/3, β = 1", "≈ 20", _fmt(corner), _differs(corner, 20.0)))
    f4 = _load(d, "fig4")
    if f4:
        r = f4["X_t_over_R_at_55_percent"]
        rows.append(
            _row(
                "4",
                "X_t grows with χ and m, falls with λc",
                "qualitative",
                ", ".join(f"{k}: {_fmt(v)}" for k, v in r.items()),
                "",
            )
        )
    f5 = _load(d, "fig5")
    if f5:
        xc = f5["X_c_over_R"]
        H = f5["H_over_R"]
        rows.append(
            _row(
                "5g",
                "sensing distance X_c/R on fibrous vs strain-hardening substrates",
                "up to 8 vs 1.8",
                f"fibrous {', '.join(_fmt(v) for v in xc['fibrous'])}; neo-Hookean "
                f"{', '.join(_fmt(v) for v in xc['neo-Hookean'])} (H/R = "
                f"{', '.join(_fmt(h) for h in H)})",
                "on thick fibrous gels u/u0 stays above 0.1 out to the free edge r = 10R, so "
                "X_c exceeds the disc; the paper's 8R may reflect a different lateral condition, "
                "patch condition (we leave u_z free) or λt reading (we use 0.25(λc − 1)); "
                f"neo-Hookean at the thickest gel: {_differs(xc['neo-Hookean'][-1], 1.8)}",
            )
        )
        rows.append(
            _row(
                "5h",
                "thickness sensing, fibrous vs strain-hardening (thinnest gel)",
                "3.5 vs 1.8",
                f"{_fmt(xc['fibrous'][0])} vs {_fmt(xc['neo-Hookean'][0])}",
                f"H = 2/3 R; fibrous {_differs(xc['fibrous'][0], 3.5)}, "
                f"neo-Hookean {_differs(xc['neo-Hookean'][0], 1.8)}",
            )
        )
    f6 = _load(d, "fig6")
    if f6:
        c = f6["cases"]
        rows.append(
            _row(
                "6",
                "strain fields of two cells 10 sizes apart overlap (fibrous only)",
                "overlap and a fibre line",
                f"largest strain midway {_fmt(c['matrix, fibrous']['strain_midway'])} vs "
                f"{_fmt(c['matrix, neo-Hookean']['strain_midway'])} (matrix), "
                f"{_fmt(c['substrate, fibrous']['strain_midway'])} vs "
                f"{_fmt(c['substrate, neo-Hookean']['strain_midway'])} (substrate); aligned "
                f"along {100 * c['matrix, fibrous']['aligned_fraction']:.0f} % of the line",
                "",
            )
        )
    f7 = _load(d, "fig7")
    if f7:
        rows.append(
            _row(
                "7",
                "the exponential principal-stretch law also transmits far",
                "similar to Fig. 2f / 5f",
                f"decay to 10 % at {_fmt(f7['matrix_range_10_percent_over_R'])} R in the matrix; "
                f"substrate X_c {_fmt(f7['substrate_X_c_over_R'])}",
                "χ = 0.25 as in the caption (App. D says 0.2)",
            )
        )
    return rows


def _figures(d: Path):
    return sorted(p for p in [*d.glob("fig*/*.png"), *d.glob("networks/*.png")])


def write(d) -> Path:
    d = Path(d)
    rows = headline_rows(d)
    if not rows:
        raise FileNotFoundError(f"no study results under {d} (run fibrousx reproduce first)")
    prov = provenance()
    quick = any((_load(d, s) or {}).get("quick") for s in ("fig2", "fig3", "fig5"))
    md = [
        "# fibrousx reproduction of Wang et al. (Biophys. J. 2014)",
        "",
        f"fibrousx {prov['fibrousx']}, DOLFINx {prov.get('dolfinx', '?')}, {prov['time']}"
        + (" — quick meshes and coarse grids (`--quick`)" if quick else " — full resolution"),
        "",
        "| Fig. | claim | paper | fibrousx | note |",
        "| --- | --- | --- | --- | --- |",
    ]
    md += [f"| {r['figure']} | {r['claim']} | {r['paper']} | {r['fibrousx']} | {r['note']} |" for r in rows]
    md += ["", "## Figures", ""] + [f"![{p.stem}]({p.relative_to(d)})" for p in _figures(d)]
    atomic_write_text(d / "report.md", "\n".join(md) + "\n")
    cells = "".join(
        "<tr>"
        + "".join(f"<td>{html.escape(str(r[k]))}</td>" for k in ("figure", "claim", "paper", "fibrousx", "note"))
        + "</tr>"
        for r in rows
    )
    imgs = "".join(
        f"<h3>{html.escape(p.stem)}</h3><img src='data:image/png;base64,"
        f"{base64.b64encode(p.read_bytes()).decode()}' style='max-width:100%'>"
        for p in _figures(d)
    )
    page = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>fibrousx report</title>"
        f"<style>body{{font-family:sans-serif;max-width:1100px;margin:auto}}td,th{{border:1px solid #ccc;"
        f"padding:4px;vertical-align:top}}table{{border-collapse:collapse}}</style></head><body>"
        f"<h1>fibrousx reproduction of Wang et al. (Biophys. J. 2014)</h1><p>{html.escape(md[2])}</p>"
        f"<table><tr><th>Fig.</th><th>claim</th><th>paper</th><th>fibrousx</th><th>note</th></tr>{cells}"
        f"</table><h2>Figures</h2>{imgs}</body></html>"
    )
    atomic_write_text(d / "report.html", page)
    return d / "report.md"
