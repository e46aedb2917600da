"""Error bars reach every claim through one structure (``errors``, by
value name): App. A's seed error bars judge its ordering at the corners of
the box, and its notes read them as ``<value>_error``."""

import pytest

from fibrousx import claims
from fibrousx.claims import DIFFERS, NOT_COMPARABLE, REPRODUCED

APP_A = next(e for e in claims.table() if e["figure"] == "App. A")


def concentrations(G, k, eG, ek):
    """A networks result holding App. A's paths: initial moduli G, knees k
    (stretching-dominated) and knees t (tangent) at 2–5 mg/ml, each a mean
    with its error bar."""
    def measure(mean, error):
        return {"mean": mean, "error": error}

    eG, ek = (e if isinstance(e, tuple) else (e,) * 4 for e in (eG, ek))
    return {"networks": {"concentration": {
        str(c): {"initial_modulus_kPa": measure(g, a), "stretching_dominated_strain": measure(kk, b),
                 "knee_strain": measure(0.3, 0.01)} for c, g, kk, a, b in zip((2, 3, 4, 5), G, k, eG, ek)}}}


@pytest.mark.parametrize("G, k, eG, ek, expected", [
    ((1e-3, 2e-3, 3e-3, 4e-3), (0.4, 0.3, 0.2, 0.1), 1e-4, 0.01, REPRODUCED),      # resolved at every corner
    ((1e-3, 2e-3, 3e-3, 4e-3), (0.4, 0.3, 0.2, 0.1), 6e-4, 0.01, NOT_COMPARABLE),  # G3 + e > G4 − e
    ((1e-3, 3e-3, 2e-3, 4e-3), (0.4, 0.3, 0.2, 0.1), 1e-4, 0.01, DIFFERS),         # 3 and 4 mg/ml swapped
    ((1e-3, 3e-3, 2.8e-3, 4e-3), (0.4, 0.3, 0.2, 0.1), 2e-4, 0.01, NOT_COMPARABLE),  # swapped within the bars
])
def test_app_a_is_judged_at_the_corners_of_the_seeds_error_bars(G, k, eG, ek, expected):
    c = claims.evaluate(APP_A, concentrations(G, k, eG, ek))
    assert c.verdict == expected
    assert set(c.value_errors) >= {"G2", "G5", "k2", "k5"} and "eG2" not in c.values  # error bars are not values


def test_app_a_notes_read_the_error_bars_by_name():
    """G5 − G2 = 3e-3 < 2 × 2e-3: the note says so with both error bars."""
    c = claims.evaluate(APP_A, concentrations((1e-3, 2e-3, 3e-3, 4e-3), (0.4, 0.3, 0.2, 0.1), 2e-3, 0.01))
    assert c.verdict == NOT_COMPARABLE
    assert any("(0.004 ± 0.002 kPa) is not resolved from 2 mg/ml's (0.001 ± 0.002 kPa)" in n for n in c.notes), c.notes


def test_a_chain_that_holds_only_inside_the_box_is_not_comparable():
    """The quick reproduction's App. A (3 seeds): G3 > G4 at the means, yet
    within the seeds' 95 % intervals the whole chain holds at the grid
    point (G2, G3, G4 + e, G5 + e; k2 + e, k3 + e, k4, k5): not comparable
    (at the corners alone it failed everywhere: "differs")."""
    G, eG = (0.000379, 0.0028, 0.00268, 0.0051), (0.0014, 0.008, 0.006, 0.0059)
    k, ek = (0.304, 0.168, 0.205, 0.125), (0.29, 0.4, 0.29, 0.19)
    assert claims.evaluate(APP_A, concentrations(G, k, eG, ek)).verdict == NOT_COMPARABLE
    narrow = concentrations(G, k, tuple(e / 100 for e in eG), tuple(e / 100 for e in ek))
    assert claims.evaluate(APP_A, narrow).verdict == DIFFERS  # the swap beyond the bars
