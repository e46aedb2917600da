import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation


@pytest.fixture
def rng():
    return np.random.default_rng(20140101)


def random_deformations(rng, n, stretch_range=(0.6, 1.6), J_range=(0.5, 2.0), extra_stretches=()):
    """n random F = R Q diag(λ) Qᵀ with J in J_range; each λ is drawn from
    stretch_range, or (with probability 1/2) from one of the ``extra_stretches``
    intervals, so that narrow branches of a fibre law are sampled too."""
    out = []
    while len(out) < n:
        lam = rng.uniform(*stretch_range, 3)
        for k in range(3):
            if extra_stretches and rng.random() < 0.5:
                lam[k] = rng.uniform(*extra_stretches[rng.integers(len(extra_stretches))])
        if not J_range[0] <= lam.prod() <= J_range[1]:
            continue
        Q, R = Rotation.random(2, random_state=rng).as_matrix()
        out.append(R @ Q @ np.diag(lam) @ Q.T)
    return np.array(out)


@pytest.fixture(autouse=True)
def _no_stray_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        yield
