"""The reproduction report: the paper's claims beside ours, with verdicts.

``fibrousx report DIR`` loads the typed result of every study found in
``DIR/<study>/`` (written by ``fibrousx reproduce``), evaluates the claims
table (:mod:`fibrousx.claims`, ``fibrousx/studies/claims.toml``) on them and
writes ``DIR/report.md`` and ``DIR/report.html`` (figures embedded).  It only
renders claims: every number, verdict and explanation comes from the results
and the claims table.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

from fibrousx import studies
from fibrousx.claims import DIFFERS, NOT_COMPARABLE, REPRODUCED, Claim, claims, error_of
from fibrousx.errors import UserError
from fibrousx.gridconvergence import SAFETY, SAFETY_UNVERIFIED, GridConvergence
from fibrousx.results import Censored, Failed, atomic_write_text, provenance

TITLE = "fibrousx reproduction of Wang et al. (Biophys. J. 2014)"
ERROR_BARS = ("Error bars of mesh-dependent numbers: three meshes of one family (the whole size field × 1, √2, 2; "
              "fibrousx.gridconvergence), the verdict reproduced where |ours − paper| ≤ error bar + the paper's "
              "precision; with")


def load_results(d: Path) -> dict:
    """{study: typed result} of the studies found in ``d``; a result file that
    is truncated, corrupt or of another format is refused with one sentence."""
    return {s: studies.load(s, d / s) for s in studies.STUDIES if (d / s / "results.json").exists()}


def fmt(x, units="", digits=3) -> str:
    """A value as the report shows it, with its units; never a number for a
    failed, missing or NaN measure."""
    units = f" {units}" if units else ""
    if isinstance(x, Failed):
        return f"FAILED ({x.failed})"
    if isinstance(x, Censored):
        return f"{x.bound} {x.value:.{digits}g}{units} (beyond the domain)"
    if x is None:
        return "missing"
    if isinstance(x, float) and math.isnan(x):
        return "NaN (no value)"
    return f"{x:.{digits}g}{units}"


def ours_with_error(c: Claim) -> str:
    """Our value ± our error bar ("± 0 (not estimated)" where there is none
    but the policy counts 0)."""
    if c.paper is None:
        return "; ".join(f"{k} {with_error(v, c.value_errors.get(k))}" for k, v in c.values.items())
    return with_error(c.ours, c.error, c.units)


def with_error(x, bar, units="") -> str:
    """``x`` ± its error bar (a record's or a number; none for a bound or a failure)."""
    error = error_of(bar)
    if not isinstance(x, float) or error is None:
        return fmt(x, units)
    return f"{fmt(x)} ± {error:.2g}" + (f" {units}" if units else "")


def brief(g) -> str:
    """A value's error bar in a qualitative claim's row, in a few words."""
    if not isinstance(g, GridConvergence):
        return "not from a mesh family"
    if g.bound:
        return "censored, no error bar"
    return f"order {g.order:.2g} (GCI)" if g.asymptotic else "not asymptotic (Roache)"


def convergence(c: Claim) -> str:
    """How the error bar was found: the observed order of the mesh family,
    or why it has none, or another kind of error bar, or none."""
    g = c.convergence
    if c.paper is None:
        return "; ".join(f"{k}: {brief(b)}" for k, b in c.value_errors.items()) or "—"
    if g is None:
        return "no error bar (counts as 0)" if c.error is None else "error bar: not from a mesh family"
    values = f"values {', '.join(f'{v:.4g}' for v in g.values)} (fine to coarse, r = {g.ratios[0]:.3g})"
    if g.bound:
        return f"no error bar: {g.reason}; {values}"
    if g.asymptotic:
        return f"order {g.order:.2g}; error: GCI (safety {SAFETY:g}); extrapolated {g.extrapolated:.4g}; {values}"
    return (f"{g.reason}; error: Roache's conservative one (safety {SAFETY_UNVERIFIED:g} at the formal order "
            f"{g.formal:g}); {values}")


def cells(c: Claim) -> dict[str, str]:
    """The texts of one claim's row."""
    note = "; ".join([*(f"FAILED {case}: {e}" for case, e in c.failed.items()), *c.notes])
    paper = (c.paper_text + ("" if c.paper is None or c.precision == 0 else f" (± {c.precision:g})")
             + (", a lower bound" if c.paper_bound == ">" and not c.paper_text.startswith(">") else ""))
    return {"figure": c.figure, "claim": c.statement, "paper": paper, "ours ± error": ours_with_error(c),
            "order": convergence(c), "verdict": c.verdict, "note": note}


COLUMNS = ("figure", "claim", "paper", "ours ± error", "order", "verdict", "note")


def summary(found: list[Claim]) -> str:
    count = {v: sum(c.verdict == v for c in found) for v in (REPRODUCED, DIFFERS, NOT_COMPARABLE)}
    return (f"{count[REPRODUCED]} of {len(found)} claims reproduced ({count[DIFFERS]} differ, "
            f"{count[NOT_COMPARABLE]} not comparable)")


def _figures(d: Path, study: str) -> list[Path]:
    return sorted((d / study).glob("*.png"))


def _markdown(d, header, found, results):
    md = [f"# {TITLE}", "", header, "", f"**{summary(found)}**", "",
          "| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    md += ["| " + " | ".join(cells(c)[k].replace("|", "\\|") for k in COLUMNS) + " |" for c in found]
    md += ["", "## Figures", ""]
    for study in results:
        md += [f"![{p.stem}]({p.relative_to(d)})" for p in _figures(d, study)]
    return "\n".join(md) + "\n"


STYLE = ("body{font-family:sans-serif;max-width:1300px;margin:auto;padding:0 1em}"
         "td,th{border:1px solid #ccc;padding:4px;vertical-align:top;font-size:90%}table{border-collapse:collapse}"
         ".reproduced{background:#d8f0d8}.differs{background:#f6d5d5}.not-comparable{background:#e8e8e8}"
         ".figures{display:flex;flex-wrap:wrap;gap:12px}.figures figure{margin:0;flex:1 1 45%;min-width:420px}"
         ".figures img{max-width:100%}figcaption{font-size:85%;color:#444}")


def _html(d, header, found, results):
    rows = "".join(
        f"<tr class='claim {c.verdict.replace(' ', '-')}'>"
        + "".join(f"<td>{html.escape(cells(c)[k])}</td>" for k in COLUMNS) + "</tr>" for c in found)
    sections = []
    for study in results:
        figs = "".join(
            f"<figure><img alt='{html.escape(p.stem)}' src='data:image/png;base64,"
            f"{base64.b64encode(p.read_bytes()).decode()}'><figcaption>{html.escape(p.stem)}</figcaption></figure>"
            for p in _figures(d, study))
        if figs:
            sections.append(f"<h3>{html.escape(study)}</h3><div class='figures'>{figs}</div>")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>fibrousx report</title>"
            f"<style>{STYLE}</style></head><body><h1>{html.escape(TITLE)}</h1><p>{html.escape(header)}</p>"
            f"<p id='summary'><b>{html.escape(summary(found))}</b></p>"
            f"<table id='claims'><tr>{''.join(f'<th>{k}</th>' for k in COLUMNS)}</tr>{rows}</table>"
            f"<h2>Figures</h2>{''.join(sections)}</body></html>")


def write(d) -> tuple[Path, dict]:
    """Write ``d/report.md`` and ``d/report.html``; returns the Markdown
    path and the failed cases the report shows ({"study: case": error})."""
    d = Path(d)
    if not d.is_dir():
        raise UserError(f"{d}: no such folder (give the folder of a reproduction)")
    results = load_results(d)
    if not results:
        raise UserError(f"no study results under {d} (run fibrousx reproduce first)")
    found = claims(results)
    prov = provenance()
    quick = any(getattr(r, "quick", False) for r in results.values())
    finest = "the quick meshes (a coarser family than the full runs')" if quick else "the full meshes"
    header = (f"fibrousx {prov['fibrousx']}, DOLFINx {prov.get('dolfinx', '?')}, {prov['time']}"
              + (" — quick meshes and coarse grids (`--quick`)" if quick else " — full resolution")
              + f". {ERROR_BARS} {finest} as the finest.")
    atomic_write_text(d / "report.md", _markdown(d, header, found, results))
    atomic_write_text(d / "report.html", _html(d, header, found, results))
    failed = {f"{study}: {case}": e for study, r in results.items() for case, e in r.failed.items()}
    return d / "report.md", failed
