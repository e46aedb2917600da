"""results.json names the unit of its dimensional numbers (issue 11 §4:
µm, kPa, nN when the user gives them)."""

from pathlib import Path

import pytest

from fibrousx.case import Case
from fibrousx.run import units_of

EXAMPLES = Path(__file__).resolve().parent.parent / "meshes" / "examples"


@pytest.mark.parametrize("unit, name, R", [("um", "µm", 5.0), ("R", "R", 1.0)])
def test_an_imported_cell_states_its_length_unit(unit, name, R):
    """The shipped sphere STL is a polyhedron on the sphere of radius 5 µm
    (make_examples.py): in µm the case's R is 5 (measured −8.0e-4 relative:
    the facets cut inside the sphere; tolerance 2e-3), in cell sizes 1."""
    case = Case.from_dict({
        "geometry": {"type": "ImportedCell", "surface": str(EXAMPLES / "sphere.stl"), "unit": unit,
                     "h_cell": 0.4 * R, "h_max": R},
        "material": {"type": "NeoHookean", "E_b": 1.0, "nu": 0.3},
        "loading": {"epsilon_a": 0.1, "epsilon_b": 0.1}})
    record = units_of(case)
    assert record["length"] == name and record["R_unit"] == name
    assert record["R"] == pytest.approx(R, rel=2e-3)
    assert "nN" in record["force"] and "moduli" in record["stress"]
