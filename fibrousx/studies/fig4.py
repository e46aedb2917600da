"""Fig. 4: the fibrous matrix's parameters set the reach X_t.

An elongated (α = 2/3), fully polarised (β = 1) cell contracting by 55 % of
its volume, L = 20R, rollers on all boundaries, in four matrices: the
reference λc = 1.04, χ = 50, m = 30 and one parameter changed at a time
(λc = 1.02; χ = 10; m = 0).  (a–d) aligned regions at 55 % (cases of the
sweep, solved first here to keep their fields); (e) X_t/R against the
volume contraction.  The cases: the shipped study file ``fig4e.toml``;
each panel's X_t with its error bar on the case's mesh family.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from fibrousx.results import StudyResult
from fibrousx.studies import failures, near, study_file, sweep_cases
from fibrousx.studies.fig3 import (
    Panel,
    Reach,
    X_t_error_bars,
    contour_panels,
    plot_panels,
    plot_reach,
    reaches,
    with_error_bars,
)

#: the volume contraction of the panels a–d
PANEL_CONTRACTION = 0.55


def _title(entry: str, case: dict) -> str:
    m = case["material"]
    return f"{entry}: λc = {m['lambda_c']:g}, χ = {m['chi']:g}, m = {m['m']:g}"


@dataclasses.dataclass
class Result(StudyResult):
    study = "fig4"
    quick: bool
    panels: dict[str, Panel]       # by the [[cases]] entry of fig4e.toml
    contraction: dict[str, Reach]  # the same
    failed: dict[str, str]


def compute(out, quick=False) -> Result:
    out = Path(out)
    s = study_file("fig4e", quick)
    at_panel = contour_panels(s, out / "fig4e", lambda ov: near(ov["loading.volume_contraction"], PANEL_CONTRACTION),
                              lambda c: _title(c.entry, c.case))
    done = sweep_cases(s, out / "fig4e")
    entries = [e["name"] for e in s["cases"]]
    at_panel = with_error_bars(at_panel, X_t_error_bars(done, at_panel, out))
    panels = {done[name].entry: p for name, p in at_panel.items()}
    curves = reaches({e: [c for c in done.values() if c.entry == e] for e in entries}, out)
    return Result(quick=quick, panels=panels, contraction=curves, failed=failures(done))


def plot(result: Result, out) -> None:
    out = Path(out)
    plot_panels(out / "fig4ad_aligned_regions.png", result.panels)
    plot_reach(out / "fig4e_contraction.png", result.contraction, "Fig. 4e (α = 2/3, β = 1)")
