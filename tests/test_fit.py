"""Fitting (λc, χ, m) to stress–strain data; bad data files."""

import numpy as np
import pytest

from fibrousx import curves, fit
from fibrousx.materials import FibrousWang


def synthetic(mat, mode, rng, noise=0.01, n=40, max_strain=0.3):
    strain = np.linspace(0.005, max_strain, n)
    clean = curves.curve(mat, mode, strain).nominal
    return fit.Dataset(mode, strain, clean * (1 + noise * rng.standard_normal(n)))


def test_recovers_known_parameters_from_noisy_data(rng):
    true = FibrousWang.fig1c()
    data = [synthetic(true, "uniaxial", rng)]
    result = fit.fit(data, fixed={"E_b": 2.0, "nu": 0.3}, initial={"lambda_c": 1.05, "chi": 3.0, "m": 3.0})
    for key in ("lambda_c", "chi", "m"):
        got, err = result.values[key], result.errors[key]
        assert err > 0
        assert abs(got - getattr(true, key)) < 4 * err + 1e-3 * abs(getattr(true, key)), (key, got, err)
    assert result.values["lambda_c"] == pytest.approx(1.1, abs=0.01)
    assert result.rms < 0.05 * np.abs(data[0].stress).max()


def test_joint_uniaxial_and_shear_fit(rng):
    true = FibrousWang.fig1d()
    data = [synthetic(true, "uniaxial", rng, noise=0.005, max_strain=0.5),
            synthetic(true, "shear", rng, noise=0.005, max_strain=0.5)]
    result = fit.fit(data, free=("lambda_c", "chi", "m", "E_b"), fixed={"nu": 0.49},
                     initial={"lambda_c": 1.1, "chi": 1.0, "m": 1.0, "E_b": 5.0})
    assert result.values["lambda_c"] == pytest.approx(1.05, abs=0.01)
    assert result.values["E_b"] == pytest.approx(10.0, rel=0.05)


def test_csv_round_trip_and_errors(tmp_path):
    good = tmp_path / "good.csv"
    fit.write_csv(good, [0.0, 0.1, 0.2], [0.0, 1.0, 3.0])
    d = fit.read_csv(good, "uniaxial")
    assert np.allclose(d.stress, [0, 1, 3])

    bad = tmp_path / "bad.csv"
    bad.write_text("strain,force\n0,1\n")
    with pytest.raises(fit.DataError, match="missing column 'stress'"):
        fit.read_csv(bad, "uniaxial")
    bad.write_text("strain,stress\n0,1\n0.1,abc\n")
    with pytest.raises(fit.DataError, match="row 3: non-numeric"):
        fit.read_csv(bad, "uniaxial")
    bad.write_text("")
    with pytest.raises(fit.DataError, match="empty"):
        fit.read_csv(bad, "uniaxial")
    with pytest.raises(fit.DataError, match="no such file"):
        fit.read_csv(tmp_path / "none.csv", "uniaxial")
    with pytest.raises(fit.DataError, match="mode = .torsion.: must be one of .uniaxial., .shear."):
        fit.read_csv(good, "torsion")


def test_too_few_points():
    data = [fit.Dataset("uniaxial", np.array([0.1, 0.2]), np.array([1.0, 2.0]))]
    with pytest.raises(fit.DataError, match="2 data points cannot determine 3 parameters"):
        fit.fit(data, fixed={"E_b": 1.0, "nu": 0.3})


def test_unknown_free_parameter_and_missing_fixed():
    data = [fit.Dataset("uniaxial", np.linspace(0, 0.2, 10), np.linspace(0, 1, 10))]
    with pytest.raises(ValueError, match="cannot fit 'k'"):
        fit.fit(data, free=("k",), fixed={"E_b": 1.0, "nu": 0.3})
    with pytest.raises(ValueError, match="fixed values for nu"):
        fit.fit(data, fixed={"E_b": 1.0})
