"""The reproduction report: the paper's headline numbers beside ours.

``fibrousx report DIR`` reads ``DIR/fig*/results.json`` (written by
``fibrousx reproduce``) and writes ``DIR/report.md`` and ``DIR/report.html``
(figures embedded).  Each row states the paper's claim, our figure, and
where they differ, by how much.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

from fibrousx.errors import UserError
from fibrousx.results import atomic_write_text, is_censored, is_failure, provenance, read_results
from fibrousx.studies import failed_cases

STUDIES = ("networks", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7")


def _load(d: Path, study):
    """A study's results.json (None if the study was not run); a truncated
    or corrupt file is refused with one sentence naming it."""
    f = d / study / "results.json"
    return read_results(f, UserError) if f.exists() else None


def _at(data, *keys):
    """``data[k0][k1]...``; a failure record met on the way is returned as
    such, a missing key gives None."""
    for k in keys:
        if is_failure(data) or data is None:
            return data
        data = data.get(k) if isinstance(data, dict) else None
    return data


class _Row:
    """One row of the table; every value goes through :meth:`fmt`, which
    never renders a failed, missing or NaN measure as a number, and the
    note of a row lists the failed cases that feed it, with their errors."""

    def __init__(self, figure, claim, paper):
        self.figure, self.claim, self.paper, self.failed = figure, claim, paper, {}

    def fmt(self, x, digits=3):
        if is_failure(x):
            self.failed[x["failed"]] = x["error"]
            return f"FAILED ({x['failed']})"
        if is_censored(x):  # measured: the profile stays above its level out to the boundary
            return f"{x['bound']} {x['value']:.{digits}g} (beyond the domain)"
        if x is None:
            return "missing"
        if isinstance(x, float) and math.isnan(x):
            return "NaN (no value)"
        return f"{x:.{digits}g}"

    def reached(self, x):
        """A crossing strain; None: the curve never crosses within the test."""
        return "not reached" if x is None else self.fmt(x)

    def differs(self, ours, paper):
        """'+12 % against the paper' ('no comparison' where ours is not a number)."""
        if not isinstance(ours, (int, float)) or math.isnan(ours):
            return "no comparison (no value)"
        return f"{100 * (ours / paper - 1):+.0f} % against the paper"

    def fail(self, failed: dict):
        """Failed cases that feed the row without a value of their own."""
        self.failed.update(failed or {})
        return self

    def done(self, ours, note=""):
        if self.failed:
            note = "; ".join([*(f"FAILED {n}: {e}" for n, e in self.failed.items()), *([note] if note else [])])
        return {"figure": self.figure, "claim": self.claim, "paper": self.paper, "fibrousx": ours, "note": note,
                "failed": dict(self.failed)}


def _study_failed(rows, name, res):
    """A study that stopped before its measures: one row saying so."""
    if res.get("status") != "failed":
        return False
    rows.append(_Row(name, "the study could not finish", "").fail(res.get("failed")).done("FAILED"))
    return True


def headline_rows(d: Path) -> list[dict]:
    """[{figure, claim, paper, fibrousx, note, failed}] for the studies found in ``d``."""
    rows = []
    net = _load(d, "networks")
    if net and not _study_failed(rows, "networks", net):
        ab, fd, conc = net["fig1ab"], net["fig1d"], net["concentration"]["mean"]
        b, a = ab["before"], ab["after"]
        r = _Row("1a–b", "under 50 % shear the orientation distribution peaks near the tensile direction",
                 "peak close to 45°")
        rows.append(r.done(
            f"histogram peak {b['peak_deg']:.0f}° → {a['peak_deg']:.0f}°; fibres > 1 % strain along "
            f"{r.fmt(a.get('aligned_fibre_angle_deg'), 2)}° ({100 * a['aligned_length_fraction']:.0f} % of "
            f"the length); order {b['order_parameter']:.2f} → {a['order_parameter']:.2f}",
            f"the principal stretch of γ = 0.5 lies at {ab['imposed_principal_stretch_angle_deg']:.0f}° "
            "(45° only as γ → 0)"))
        fit, paper = fd["fitted"], fd["paper"]

        def params(p):
            return f"λc {p['lambda_c']:.3g}, χ {p['chi']:.3g}, m {p['m']:.3g}, E_b {p['E_b']:.3g} kPa, ν {p['nu']:.3g}"

        r = _Row("1d", "FibrousWang fitted to network uniaxial + shear curves", params(paper))
        rows.append(r.done(
            f"{params(fit)}; fibre phase E_f {fd['fibre_modulus_E_f_kPa']:.3g} kPa (paper's "
            f"{fd['paper_fibre_modulus_E_f_kPa']:.3g})",
            f"λc {r.differs(fit['lambda_c'], paper['lambda_c'])}, m {r.differs(fit['m'], paper['m'])}; our "
            "slender fibres (r = 0.25 µm, mesh size 15 µm) make a bending-dominated "
            "network that stiffens ~10³×, so E_b is only bounded above (χ and E_b trade off, E_f is fixed) "
            "and stresses depend on the unstated 3D → 2D conversion (layer thickness = fibre spacing)"))
        r = _Row("App. A", "denser gels: higher initial stiffness, smaller knee strain", "qualitative (2–5 mg/ml)")
        rows.append(r.done(
            "; ".join(f"{k} mg/ml: G0 {v['initial_modulus_kPa']:.2g} kPa, knee (stretching stores half the "
                      f"energy) {r.reached(v['stretching_dominated_strain'])}" for k, v in conc.items()),
            "seed-averaged curves; the tangent reaches 10× its initial value at "
            + ", ".join(r.reached(v["knee_strain"]) for v in conc.values())))
    f2 = _load(d, "fig2")
    if f2 and not _study_failed(rows, "fig2", f2):
        c = f2["cases"]
        r = _Row("2a", "fibrous range of the displacement (decay to 1 %)", "> 20 R")
        rows.append(r.done(
            f"{r.fmt(_at(c, 'fibrous m=0', 'range_1_percent_over_R'))} R (m = 0), "
            f"{r.fmt(_at(c, 'fibrous m=30', 'range_1_percent_over_R'))} R (m = 30); linear "
            f"{r.fmt(_at(c, 'linear', 'range_1_percent_over_R'))} R",
            "decay to 10 %: fibrous m = 0 "
            f"{r.fmt(_at(c, 'fibrous m=0', 'range_10_percent_over_R'))} R, linear "
            f"{r.fmt(_at(c, 'linear', 'range_10_percent_over_R'))} R; fixed vs roller boundaries at "
            f"50R: u/u0 = {r.fmt(_at(c, 'fibrous m=0, fixed', 'u_over_u0_at', '50R'))} vs "
            f"{r.fmt(_at(c, 'fibrous m=0', 'u_over_u0_at', '50R'))} (the paper's periodic-image effect)"))
    f3 = _load(d, "fig3")
    if f3 and not _study_failed(rows, "fig3", f3):
        lo, hi = f3["range"] or (None, None)
        r = _Row("3e", "X_t/R over the α × β phase diagram", "4 – 20").fail(f3["failed"].get("fig3e"))
        rows.append(r.done(f"{r.fmt(lo)} – {r.fmt(hi)}" + (" (converged cases only)" if r.failed else ""),
                           "X_t beyond L = 20R means the aligned region reaches the outer boundary "
                           "(box corners lie at 28R)"))
        corner = _at(f3, "X_t_over_R_corners", "α = 0.67, β = 1")
        r = _Row("3e", "X_t/R at α = 2/3, β = 1", "≈ 20")
        rows.append(r.done(r.fmt(corner), r.differs(corner, 20.0)))
    f4 = _load(d, "fig4")
    if f4 and not _study_failed(rows, "fig4", f4):
        r = _Row("4", "X_t grows with χ and m, falls with λc", "qualitative")
        rows.append(r.done(", ".join(f"{k}: {r.fmt(v)}" for k, v in f4["X_t_over_R_at_55_percent"].items())))
    f5 = _load(d, "fig5")
    if f5 and not _study_failed(rows, "fig5", f5):
        xc, H = f5["X_c_over_R"], f5["H_over_R"]
        r = _Row("5g", "sensing distance X_c/R on fibrous vs strain-hardening substrates", "up to 8 vs 1.8")
        rows.append(r.done(
            f"fibrous {', '.join(r.fmt(v) for v in xc['fibrous'])}; neo-Hookean "
            f"{', '.join(r.fmt(v) for v in xc['neo-Hookean'])} (H/R = {', '.join(r.fmt(h) for h in H)})",
            ("where u/u0 stays above 0.1 out to the free edge r = 10R (thick fibrous gels), "
             "X_c exceeds the disc; the paper's 8R may reflect a different lateral condition, "
             "patch condition (we leave u_z free) or λt reading (we use 0.25(λc − 1)); "
             if any(map(is_censored, xc["fibrous"])) else "")
            + f"neo-Hookean at the thickest gel: {r.differs(xc['neo-Hookean'][-1], 1.8)}"))
        r = _Row("5h", "thickness sensing, fibrous vs strain-hardening (thinnest gel)", "3.5 vs 1.8")
        rows.append(r.done(f"{r.fmt(xc['fibrous'][0])} vs {r.fmt(xc['neo-Hookean'][0])}",
                           f"H = 2/3 R; fibrous {r.differs(xc['fibrous'][0], 3.5)}, "
                           f"neo-Hookean {r.differs(xc['neo-Hookean'][0], 1.8)}"))
    f6 = _load(d, "fig6")
    if f6 and not _study_failed(rows, "fig6", f6):
        c = f6["cases"]
        r = _Row("6", "strain fields of two cells 10 sizes apart overlap (fibrous only)", "overlap and a fibre line")
        aligned = _at(c, "matrix, fibrous", "aligned_fraction")
        rows.append(r.done(
            f"largest strain midway {r.fmt(_at(c, 'matrix, fibrous', 'strain_midway'))} vs "
            f"{r.fmt(_at(c, 'matrix, neo-Hookean', 'strain_midway'))} (matrix), "
            f"{r.fmt(_at(c, 'substrate, fibrous', 'strain_midway'))} vs "
            f"{r.fmt(_at(c, 'substrate, neo-Hookean', 'strain_midway'))} (substrate); aligned along "
            + (f"{100 * aligned:.0f} %" if isinstance(aligned, float) else r.fmt(aligned)) + " of the line"))
    f7 = _load(d, "fig7")
    if f7 and not _study_failed(rows, "fig7", f7):
        r = _Row("7", "the exponential principal-stretch law also transmits far", "similar to Fig. 2f / 5f")
        rows.append(r.done(
            f"decay to 10 % at {r.fmt(f7['matrix_range_10_percent_over_R'])} R in the matrix; "
            f"substrate X_c {r.fmt(f7['substrate_X_c_over_R'])}",
            "χ = 0.25 as in the caption (App. D says 0.2)"))
    return rows


def _figures(d: Path):
    return sorted(p for p in [*d.glob("fig*/*.png"), *d.glob("networks/*.png")])


def write(d) -> tuple[Path, dict]:
    """Write ``d/report.md`` and ``d/report.html``; returns the Markdown
    path and the failed cases the report shows ({"study: case": error})."""
    d = Path(d)
    if not d.is_dir():
        raise UserError(f"{d}: no such folder (give the folder of a reproduction)")
    rows = headline_rows(d)
    if not rows:
        raise UserError(f"no study results under {d} (run fibrousx reproduce first)")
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
    failed = {}
    for study in STUDIES:
        failed.update({f"{study}: {case}": e for case, e in failed_cases((_load(d, study) or {}).get("failed")).items()})
    return d / "report.md", failed
