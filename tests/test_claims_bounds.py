"""The paper-vs-bound policy (fibrousx.claims' docstring): a bound of ours
differs from the paper only where it excludes the paper's value, admits it
unconfirmed otherwise (not comparable), and reproduces a bound of the
paper's that it implies; the paper's value at the edge of its own domain
is such a bound, in every claim of the shipped table; in a qualitative
claim a bound "> v" is judged at v and at ∞."""

import pytest

from fibrousx import claims, report
from fibrousx.case import Case
from fibrousx.claims import DIFFERS, NOT_COMPARABLE, REPRODUCED, judge, verdict
from fibrousx.results import Censored

#: the study file whose base case holds each cell study's domain
FILES = {"fig2": "fig2", "fig3": "fig3e", "fig4": "fig4e", "fig5": "fig5", "fig6": "fig6", "fig7": "fig7"}


@pytest.mark.parametrize("ours, paper, precision, error, bound, expected", [
    (Censored(">", 20.54), 20.0, 0.5, None, None, DIFFERS),           # [20.54, ∞) excludes 20 ± 0.5
    (Censored(">", 20.5), 20.0, 0.5, None, None, NOT_COMPARABLE),     # admits 20.5: consistent, unconfirmed
    (Censored(">", 20.3), 20.0, 0.5, 0.1, None, NOT_COMPARABLE),
    (Censored(">", 20.54), 20.0, 0.5, None, ">", REPRODUCED),         # ours implies the paper's "> 20"
    (Censored(">", 19.6), 20.0, 0.5, None, ">", REPRODUCED),          # ... within the paper's precision
    (Censored(">", 19.4), 20.0, 0.5, None, ">", NOT_COMPARABLE),      # a bound below the paper's: undecided
    (20.54, 20.0, 0.5, None, ">", REPRODUCED),                        # a value above the paper's bound
    (19.4, 20.0, 0.5, None, ">", DIFFERS),                            # a value below it
])
def test_a_bound_differs_only_where_it_excludes_the_papers_value(ours, paper, precision, error, bound, expected):
    assert verdict(ours, paper, precision, error, bound) == expected


def domain(study: str) -> float:
    """L/R of the study's base case."""
    from fibrousx import studies

    _, _, _, d = studies.cases(studies.study_file(FILES[study], False))[0]
    g = Case.from_dict(d).geometry
    return g.L / g.R


def test_every_shipped_claim_at_the_edge_of_its_domain_is_a_bound_of_the_papers():
    """The rule of the table, checked on every numeric claim of the cell
    studies: paper_bound = ">" exactly where the paper says "more than"
    (its text starts with ">") or its value is its domain's L/R."""
    numeric = [e for e in claims.table() if e["study"] in FILES and "ours" in e]
    assert len(numeric) == 8
    for e in numeric:
        edge = e["paper"] == domain(e["study"]) or e["paper_text"].startswith(">")
        assert (e.get("paper_bound") == ">") == edge, e["statement"]
    assert sum(e.get("paper_bound") == ">" for e in numeric) == 3  # Fig. 2a's "> 20 R", Fig. 3e's two 20s


def test_the_phase_diagrams_bound_reproduces_the_papers_edge_and_says_so():
    """Fig. 3e's upper end with our X_t censored at 20.54R (the region
    reaches the boundary on every mesh) against the paper's 20 at its
    domain's edge: reproduced (it was "differs" while the paper's 20 was
    read as a value); the paper column says that the paper's value is a bound."""
    entry = next(e for e in claims.table() if e["figure"] == "3e" and e["ours"] == "X_t_max")
    c = claims.evaluate(entry, {"fig3": {"X_t_max": Censored(">", 20.54), "X_t_max_error": None}})
    assert c.verdict == REPRODUCED
    assert verdict(c.ours, c.paper, c.precision, c.error, None) == DIFFERS  # the former reading
    assert report.cells(c)["paper"] == "20 (colour scale 4 – 20) (± 0.5), a lower bound"


@pytest.mark.parametrize("expect, values, errors, expected", [
    ("a > b", {"a": Censored(">", 22.4), "b": Censored(">", 20.5)}, {}, NOT_COMPARABLE),  # b may reach beyond a
    ("a > b", {"a": Censored(">", 20.5), "b": 8.3}, {}, REPRODUCED),                     # holds at 20.5 and ∞
    ("a < b", {"a": Censored(">", 20.5), "b": 8.3}, {}, DIFFERS),
    ("a > 2 * b", {"a": Censored(">", 14.4), "b": 2.68}, {"b": 1.0}, REPRODUCED),
    ("a > 2 * b", {"a": Censored(">", 14.4), "b": 2.68}, {"b": 5.0}, NOT_COMPARABLE),    # 2 (b + 5) > 14.4
])
def test_a_bound_in_a_qualitative_claim_is_judged_at_its_value_and_at_infinity(expect, values, errors, expected):
    assert judge(expect, values, errors) == expected
