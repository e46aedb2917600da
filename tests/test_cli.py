"""The fibrousx command: outputs written, bad input reported without a traceback."""

import csv
import json
import re
import subprocess
import sys

import numpy as np
import pytest


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "fibrousx.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_curve_writes_csv_and_png(tmp_path):
    p = run("curve", "--preset", "fig1d", "--mode", "shear", "--max-strain", "0.4", "--points", "21",
            "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader(open(tmp_path / "FibrousWang_shear.csv")))
    assert len(rows) == 21 and float(rows[-1]["strain"]) == pytest.approx(0.4)
    assert (tmp_path / "FibrousWang_shear.png").stat().st_size > 10_000


def test_curve_bad_parameter_is_reported(tmp_path):
    p = run("curve", "--set", "E_b=-2", "--set", "nu=0.3", "--set", "chi=1", "--set", "lambda_c=1.1", "--set", "m=1",
            "--out", str(tmp_path))
    assert p.returncode != 0
    assert p.returncode == 2 and "E_b = -2.0: must be a finite number > 0" in p.stderr
    assert "Traceback" not in p.stderr


def test_migrate_prints_the_schema_2_study(tmp_path):
    """A schema-1 study (the 3D octant of fig3e's base) migrates to one that
    sweeps; an old case that cannot be read is one sentence, exit 2."""
    from pathlib import Path

    old = (Path(__file__).parents[1] / "fibrousx" / "studies" / "fig3e.toml").read_text()
    old = old.replace('type = "AxisymmetricCell"', 'type = "CellInMatrix"\ndim = 3').replace("schema = 2\n", "")
    (tmp_path / "old.toml").write_text(old)
    p = run("migrate", str(tmp_path / "old.toml"))
    assert p.returncode == 0, p.stderr
    assert 'type = "OctantCell"' in p.stdout and "dim" not in p.stdout and "[base]\nschema = 2\n" in p.stdout
    p = run("migrate", str(tmp_path / "missing.toml"))
    assert p.returncode == 2 and "missing.toml: no such file" in p.stderr and "Traceback" not in p.stderr


def test_fit_from_csv(tmp_path):
    from fibrousx import curves
    from fibrousx.fit import write_csv
    from fibrousx.materials import FibrousWang

    strain = np.linspace(0.01, 0.3, 30)
    write_csv(tmp_path / "data.csv", strain, curves.uniaxial(FibrousWang.fig1c(), strain).nominal)
    p = run("fit", "--uniaxial", str(tmp_path / "data.csv"), "--fix", "E_b=2", "--fix", "nu=0.3",
            "--initial", "chi=2", "--json", str(tmp_path / "fit.json"))
    assert p.returncode == 0, p.stderr
    result = json.loads((tmp_path / "fit.json").read_text())
    assert result["values"]["lambda_c"] == pytest.approx(1.1, rel=1e-4)
    assert result["values"]["chi"] == pytest.approx(8.5, rel=1e-3)
    assert "dolfinx" in result["provenance"]


def test_fit_bad_csv_is_reported(tmp_path):
    (tmp_path / "bad.csv").write_text("strain,stress\n0.1,x\n")
    p = run("fit", "--uniaxial", str(tmp_path / "bad.csv"), "--fix", "E_b=2", "--fix", "nu=0.3")
    assert p.returncode != 0 and "row 2: non-numeric" in p.stderr and "Traceback" not in p.stderr


def test_reproduce_fig1_alone(tmp_path):
    from fibrousx import studies

    p = run("reproduce", "fig1", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    res = studies.load("fig1", tmp_path / "fig1")
    assert res.panels["fig1c"].parameters["chi"] == 8.5
    assert res.panels["fig1c"].curves["uniaxial"].stiffening > 10
    for name in ("fig1c.png", "fig1d.png", "fig1d_shear.csv", "fig1d_uniaxial.csv", "fig1c_uniaxial.csv"):
        assert (tmp_path / "fig1" / name).is_file()


@pytest.fixture(scope="module")
def quick_reproduction(tmp_path_factory):
    """`fibrousx reproduce all --quick` once: every study and the report."""
    out = tmp_path_factory.mktemp("reproduction")
    p = run("reproduce", "all", "--quick", "--out", str(out))
    assert p.returncode == 0, p.stderr[-3000:]
    return out


def load(out, study):
    from fibrousx import studies

    return studies.load(study, out / study)


def test_fig2_fibrous_matrix_carries_displacement_far(quick_reproduction):
    cases = load(quick_reproduction, "fig2").cases
    assert set(cases) == {"linear", "neo-Hookean", "fibrous_m0", "fibrous_m0_fixed", "fibrous_m30"}
    for name, c in cases.items():
        assert all(np.isfinite(v) for v in c.u_over_u0_at.values()), name
    assert cases["fibrous_m0"].range_10_percent > 2 * cases["linear"].range_10_percent
    assert cases["fibrous_m0"].range_1_percent > 20  # "more than 20x the radius"
    assert cases["linear"].u_over_u0_at["2R"] == pytest.approx(0.25, rel=0.02)  # u ∝ 1/X² (Lamé)
    for name in ("fig2a_displacement.png", "fig2b_force.png", "fig2cf_contours.png"):
        assert (quick_reproduction / "fig2" / name).stat().st_size > 10_000
    assert (quick_reproduction / "fig2" / "fibrous_m30" / "displacement.bp").exists()


def test_fig3_shape_and_polarisation_extend_the_aligned_region(quick_reproduction):
    res = load(quick_reproduction, "fig3")
    table = res.X_t
    assert table.shape == (3, 3) and np.all(np.isfinite(table)) and not res.failed
    assert table[0, 0] < table[0, -1] and table[0, 0] < table[-1, 0]  # each anisotropy helps
    assert table[-1, -1] > 3 * table[0, 0]  # and most when combined
    rows = list(csv.DictReader(open(quick_reproduction / "fig3" / "fig3e" / "table.csv")))
    assert len(rows) == 9 and all(r["status"] == "converged" for r in rows)
    for name in ("fig3ad_aligned_regions.png", "fig3e_phase_diagram.png", "fig3f_contraction.png"):
        assert (quick_reproduction / "fig3" / name).stat().st_size > 10_000


def test_fig4_matrix_parameters(quick_reproduction):
    """A lower λc, a stiffer and a more hardening matrix reach farther; the
    reference and the λc = 1.02 regions reach the box (X_t a bound), so
    their order is that of the bounds, which the region's rays give."""
    from fibrousx.studies.fig3 import lower

    r = {k: lower(p.X_t) for k, p in load(quick_reproduction, "fig4").panels.items()}
    ref = r["reference"]
    assert r["lambda_c=1.02"] > ref > r["chi=10"] and ref > r["m=0"]


def test_fig5_fibrous_substrates_sense_farther(quick_reproduction):
    """Sec. 3.4: cells sense farther into fibrous gels than into linear or
    strain-hardening ones, and deeper gels let them sense farther."""
    from fibrousx.results import Censored

    res = load(quick_reproduction, "fig5")
    assert not res.failed
    # a censored X_c (u/u0 > 0.1 out to the disc edge) counts as its bound
    Xc = {k: np.array([x.value if isinstance(x, Censored) else x for x in v]) for k, v in res.X_c.items()}
    assert not any(isinstance(x, Censored) for k in ("linear", "neo-Hookean") for x in res.X_c[k])
    assert np.all((Xc["linear"] > 1) & (Xc["linear"] < 3)) and np.all(Xc["neo-Hookean"] < Xc["linear"])
    fib = Xc["fibrous"]
    assert np.all(fib > 2 * Xc["linear"]) and np.all(np.diff(fib) >= 0)


def test_fig6_and_fig7(quick_reproduction):
    c = load(quick_reproduction, "fig6").pairs
    for where in ("matrix", "substrate"):
        fibrous, neo = c[f"{where}_fibrous"].line, c[f"{where}_neo-Hookean"].line
        assert fibrous.strain_midway > 5 * neo.strain_midway
        assert fibrous.aligned_fraction > 0.9
        assert fibrous.mean_abs_cos_fibre_line > 0.95  # a fibre line joins the cells
    assert load(quick_reproduction, "fig7").matrix_range_10_percent > 8


def test_networks_align_stiffen_and_fit(quick_reproduction):
    """Fig. 1a–b, 1d and App. A from the quick networks: shear orders the
    fibres, denser gels are stiffer and stretch earlier, the fit has a knee."""
    res = load(quick_reproduction, "networks")
    t = res.fig1ab.test
    assert t.after.order_parameter > t.before.order_parameter + 0.1
    assert t.dissipated_to_stored_energy < 0.01
    mean = res.concentration
    assert mean["5"].initial_modulus_kPa.mean > 3 * mean["2"].initial_modulus_kPa.mean
    assert mean["5"].stretching_dominated_strain.mean < mean["2"].stretching_dominated_strain.mean
    assert res.fig1d.success and 1.0 < res.fig1d.parameters["lambda_c"].mean < 1.3
    assert res.fig1d.parameters["lambda_c"].error > 0  # a statistical error bar over the seeds
    for name in ("fig1a.png", "fig1b.png", "fig1d_network.png", "concentration.png"):
        assert (quick_reproduction / "networks" / name).stat().st_size > 10_000


def test_report_table_is_complete_and_finite(quick_reproduction):
    from fibrousx import claims

    text = (quick_reproduction / "report.md").read_text()
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and not ln.startswith(("| figure", "| ---"))]
    assert len(rows) == len(claims.table())  # every claim of the table, once
    assert "nan" not in text.lower() and "FAILED" not in text
    # a value is missing only where the fit does not identify it, and says so
    assert all("not identified" in r for r in rows if "missing" in r)
    # "beyond the domain" only after a bound (the censored X_t of the cells whose region reaches the box)
    assert text.count("beyond the domain") == len(re.findall(r"> [0-9.]+( R)? \(beyond the domain\)", text)) > 0
    verdicts = [r.replace("\\|", "").split("|")[6].strip() for r in rows]
    assert set(verdicts) <= {"reproduced", "differs", "not comparable"}
    assert f"{verdicts.count('reproduced')} of {len(rows)} claims reproduced" in text
    html_page = (quick_reproduction / "report.html").read_text()
    assert html_page.count("data:image/png;base64") >= 10


def test_every_claim_carries_its_error_bar_and_the_policys_verdict(quick_reproduction):
    """On the quick reproduction: every numeric claim of the cell studies has
    a mesh family's record, with a finite error bar unless ours is a bound;
    every value a qualitative claim names an error bar for has a finite one
    or is a bound; and each numeric verdict is the one the policy of
    fibrousx.claims gives for its numbers, re-derived here (intervals: ours
    x ± e or [v, ∞), the paper's P ± p or [P − p, ∞))."""
    import math

    from fibrousx import claims, report
    from fibrousx.results import Censored

    found = claims.claims(report.load_results(quick_reproduction))
    cell = [c for c in found if c.study in ("fig2", "fig3", "fig4", "fig5", "fig6", "fig7")]
    for c in cell:
        if c.paper is not None:
            assert c.convergence is not None, c.statement
            assert isinstance(c.ours, Censored) or (c.error is not None and math.isfinite(c.error)), c.statement
        for name, bar in c.value_errors.items():
            assert isinstance(c.values[name], Censored) or math.isfinite(claims.error_of(bar)), (c.statement, name)
    for c in (c for c in found if c.paper is not None):
        x = c.ours.value if isinstance(c.ours, Censored) else c.ours
        tol = (c.error or 0.0) + c.precision
        if not isinstance(x, float) or not math.isfinite(x) or (c.error or 0.0) > abs(x):
            expected = "not comparable"  # missing, failed, or an error bar above the value (not identified)
        elif isinstance(c.ours, Censored):
            expected = ("reproduced" if x >= c.paper - tol else "not comparable") if c.paper_bound else \
                ("differs" if x > c.paper + tol else "not comparable")
        elif c.paper_bound:
            expected = "reproduced" if x >= c.paper - tol else "differs"
        else:
            expected = "reproduced" if abs(x - c.paper) <= tol else "differs"
        assert c.verdict == expected, c.statement
