"""Every member of the studies' mesh families resolves its geometry: the
coarsening (×√2, ×2 of the study's mesh, fibrousx.gridconvergence) never
makes an element larger than the domain's thinnest extent (a gel's
thickness H, a matrix's L).  Fig. 6's quick substrate pair had h_max 4 in a
gel 2 thick, and its Fig. 6 verdicts came out "not comparable".  No solve."""

import math

import pytest

from fibrousx import gridconvergence, studies
from fibrousx.case import Case

#: the studies whose numbers carry mesh-family error bars
MESH_STUDIES = ("fig2", "fig3e", "fig3f", "fig4e", "fig5", "fig6", "fig7")


@pytest.mark.parametrize("quick", [False, True], ids=["full", "quick"])
@pytest.mark.parametrize("name", MESH_STUDIES)
def test_no_member_of_a_shipped_family_is_coarser_than_its_domain_is_thick(name, quick):
    for case, _, _, d in studies.cases(studies.study_file(name, quick)):
        finest = Case.from_dict(d).geometry
        for factor in gridconvergence.FACTORS:
            member = Case.from_dict(gridconvergence.scaled_case(d, factor)).geometry  # its own checks (h_cell) too
            assert member.h_max == pytest.approx(factor * finest.h_max, rel=1e-12)
            assert member.h_max <= gridconvergence.thinnest(member), (case, factor, member.h_max)


def test_thinnest_extent_is_the_gel_thickness_on_a_substrate_and_the_size_in_a_matrix():
    from fibrousx.geometry import AxisymmetricCell, Substrate, SubstratePair

    assert gridconvergence.thinnest(SubstratePair(R=1.0, d=10.0, H=2.0, Lx=12.0, Ly=6.0, h_max=1.0)) == 2.0
    assert gridconvergence.thinnest(Substrate(R=1.0, H=2 / 3, L=10.0)) == pytest.approx(2 / 3)
    assert gridconvergence.thinnest(AxisymmetricCell(L=20.0)) == 20.0


SESSION6_QUICK_PAIR = {"schema": 2, "name": "substrate_fibrous",
                       "geometry": {"type": "SubstratePair", "R": 1.0, "d": 10.0, "H": 2.0, "Lx": 12.0, "Ly": 6.0,
                                    "h_cell": 0.2, "growth": 0.3, "h_max": 2.0},
                       "material": {"type": "NeoHookean", "E_b": 1.0, "nu": 0.3},
                       "loading": {"epsilon_a": 0.2, "epsilon_b": 0.0}, "solver": {"degree": 1}}


def test_a_member_coarser_than_the_gel_is_refused_in_one_sentence():
    """Session 6's quick substrate pair (h_max = H = 2): its √2 member
    (h_max 2.83) is refused, naming the case, the member and the bound."""
    with pytest.raises(ValueError,
                       match=r"substrate_fibrous: .* size × 1.41 has h_max = 2.83 > H = 2, .* h_max <= 1.41"):
        gridconvergence.scaled_case(SESSION6_QUICK_PAIR, math.sqrt(2.0))
    fixed = {**SESSION6_QUICK_PAIR, "geometry": {**SESSION6_QUICK_PAIR["geometry"], "h_max": 1.0}}
    assert gridconvergence.scaled_case(fixed, 2.0)["geometry"]["h_max"] == 2.0


def test_the_family_is_refused_before_any_member_runs(tmp_path):
    """studies.family_members builds every member before the sweep: a family
    coarser than its gel stops with nothing written to the store."""
    finest = studies.Solved("substrate_fibrous", "", {}, SESSION6_QUICK_PAIR, {"status": "converged"})
    with pytest.raises(ValueError, match="coarser than the domain is thick"):
        studies.family_members({"substrate_fibrous": finest}, tmp_path / "fig6")
    assert not studies.family_store(tmp_path / "fig6").exists()
