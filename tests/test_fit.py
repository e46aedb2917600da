"""Fitting (λc, χ, m) to stress–strain data; bad data files.  The data come
from the independent numpy law of App. B (tests/conftest.py), not from the
curves the fit evaluates."""

import numpy as np
import pytest
from conftest import appendix_b_curve

from fibrousx import fit
from fibrousx.materials import FibrousWang


def synthetic(mat, mode, rng, noise, n=40, max_strain=0.3):
    """App. B data with relative Gaussian noise; also returns the noise's rms."""
    strain = np.linspace(0.005, max_strain, n)
    clean = appendix_b_curve(mat, mode, strain)[1]
    noisy = clean * (1 + noise * rng.standard_normal(n))
    return fit.Dataset(mode, strain, noisy), float(np.sqrt(np.mean((noisy - clean) ** 2)))


def test_recovers_known_parameters_from_noisy_data(rng):
    """Fig. 1c's law with 1 % noise.  Measured |fitted − true| / standard
    error: 0.11, 0.17, 0.06 (λc, χ, m), asserted < 3 (a 3σ bound); λc
    7.6e-5 from 1.1 (asserted 2.5e-4); rms residual / noise rms 0.941
    against the expected √(37/40) = 0.962 (asserted within 0.06)."""
    true = FibrousWang.fig1c()
    data, noise_rms = synthetic(true, "uniaxial", rng, noise=0.01)
    result = fit.fit([data], fixed={"E_b": 2.0, "nu": 0.3}, initial={"lambda_c": 1.05, "chi": 3.0, "m": 3.0})
    z = {key: abs(result.values[key] - getattr(true, key)) / result.errors[key] for key in ("lambda_c", "chi", "m")}
    print(f"fitted {result.values}, errors {result.errors}, z {z}, rms {result.rms:.4g} vs noise {noise_rms:.4g}")
    assert max(z.values()) < 3
    assert result.values["lambda_c"] == pytest.approx(1.1, abs=2.5e-4)
    assert abs(result.rms / noise_rms - np.sqrt(37 / 40)) < 0.06


def test_joint_uniaxial_and_shear_fit(rng):
    """Fig. 1d's law, uniaxial and shear data (0.5 % noise), E_b free too.
    Measured: λc 4.4e-4 from 1.05 (asserted 1.3e-3), E_b 2.0 % from 10
    (asserted 6 %); |fitted − true| / standard error 0.7, 0.7, 0.24, 0.8
    (λc, χ, m, E_b), asserted < 3."""
    true = FibrousWang.fig1d()
    data = [synthetic(true, mode, rng, noise=0.005, max_strain=0.5)[0] for mode in ("uniaxial", "shear")]
    result = fit.fit(data, free=("lambda_c", "chi", "m", "E_b"), fixed={"nu": 0.49},
                     initial={"lambda_c": 1.1, "chi": 1.0, "m": 1.0, "E_b": 5.0})
    z = {key: abs(result.values[key] - getattr(true, key)) / result.errors[key] for key in result.values}
    print(f"joint fit {result.values}, errors {result.errors}, z {z}")
    assert result.values["lambda_c"] == pytest.approx(1.05, abs=1.3e-3)
    assert result.values["E_b"] == pytest.approx(10.0, rel=0.06)
    assert max(z.values()) < 3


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
