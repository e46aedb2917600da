"""The validation helper: one rule set for types and ranges, and the
element-count estimate that guards gmsh; validating a case needs neither
DOLFINx nor gmsh."""

import math
import subprocess
import sys
from dataclasses import dataclass

import pytest

from fibrousx import validation
from fibrousx.errors import UserError

NAN, INF = math.nan, math.inf


@pytest.mark.parametrize("spec, good, bad", [
    (dict(), [0, -3.5, 1e300], [NAN, INF, -INF, True, False, "1", None, [1.0]]),
    (dict(lo=0, lo_open=True), [1e-300, 2], [0, 0.0, -1e-300]),
    (dict(lo=0), [0, 0.0], [-1e-300]),
    (dict(lo=-1, hi=0.5, lo_open=True, hi_open=True), [-0.999, 0.0, 0.499], [-1, 0.5]),
    (dict(hi=1, hi_open=True), [0.999, -5], [1, 1.0]),
    (dict(kind=int, lo=1), [1, 10**9], [0, 1.0, 2.0, True, "2", NAN]),
    (dict(kind=int, choices=(1, 2)), [1, 2], [3, 0, True, 1.0, "2"]),
    (dict(kind=bool), [True, False], ["false", "true", 0, 1, None]),
    (dict(kind=str, choices=("box", "sphere")), ["box"], ["cube", 5, None, True]),
    (dict(optional=True, lo=0), [None, 0.5], [-1, NAN]),
])
def test_check_accepts_and_refuses(spec, good, bad):
    kind = spec.pop("kind", float)
    for value in good:
        assert validation.check("[s]", "k", value, kind, **spec) is value
    for value in bad:
        with pytest.raises(UserError) as info:
            validation.check("[s]", "k", value, kind, **spec)
        message = str(info.value)
        assert message.startswith("[s] k = ") and ": must be " in message and "\n" not in message


@pytest.mark.parametrize("spec, text", [
    (dict(lo=0), "a finite number ≥ 0"),
    (dict(lo=0, lo_open=True), "a finite number > 0"),
    (dict(lo=-1, hi=0.5, lo_open=True, hi_open=True), "a finite number in (-1, 0.5)"),
    (dict(lo=0, hi=1, hi_open=True), "a finite number in [0, 1)"),
    (dict(hi=1, hi_open=True), "a finite number < 1"),
    (dict(kind=int, lo=1), "an integer ≥ 1"),
    (dict(kind=bool), "true or false"),
    (dict(kind=int, choices=(1, 2)), "one of 1, 2"),
])
def test_requirement_reads_as_a_sentence(spec, text):
    kind = spec.pop("kind", float)
    assert validation.Check(kind, **spec).requirement() == text


def test_message_spells_values_as_toml():
    """"[material] chi = nan: must be a finite number ≥ 0"; booleans as true/false."""
    with pytest.raises(UserError, match=r"^\[material\] chi = nan: must be a finite number ≥ 0$"):
        validation.check("[material]", "chi", NAN, lo=0)
    with pytest.raises(UserError, match=r"^\[solver\] degree = true: must be one of 1, 2$"):
        validation.check("[solver]", "degree", True, int, choices=(1, 2))


def test_validate_reads_the_fields():
    class Bad(UserError):
        pass

    @dataclass(frozen=True)
    class Thing:
        size: float = validation.param(float, 0, lo_open=True, default=1.0)
        count: int = validation.param(int, lo=1, default=1)
        label: str = "free"  # no check declared: not validated

        def __post_init__(self):
            validation.validate(self, Bad)

    Thing(label=5)
    with pytest.raises(Bad, match=r"^Thing: size = -1.0: must be a finite number > 0$"):
        Thing(size=-1.0)
    with pytest.raises(Bad, match=r"^Thing: count = 2.0: must be an integer ≥ 1$"):
        Thing(count=2.0)


@pytest.mark.parametrize("name", ["fig3e", "alpha=0.4_beta=1", "neo-Hookean", "lambda_c=1.02", "a b (2), c+d"])
def test_file_names_accepted(name):
    assert validation.file_name("name", name) == name


@pytest.mark.parametrize("name", ["a/b", "..", ".", "", "/abs", "a\\b", "a*b", "a\nb", ".hidden", "-x", " x", "x ",
                                  "x" * 201, "é", 5, None, True])
def test_file_names_refused(name):
    with pytest.raises(UserError, match="^name = "):
        validation.file_name("name", name)


def test_output_path(tmp_path):
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir").mkdir()
    assert validation.output_path("--out", tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert validation.output_path("--json", tmp_path / "dir" / "fit.json", folder=False)
    for path, folder, fragment in ((tmp_path / "file", True, "is a file"), (tmp_path / "dir", False, "is a directory"),
                                   (tmp_path / "file" / "sub", True, "is a file, not a folder")):
        with pytest.raises(UserError, match=fragment):
            validation.output_path("--out", path, folder)


# -- the element-count estimate, beside gmsh ---------------------------------
def _gmsh_count(geometry):
    gmsh = pytest.importorskip("gmsh")
    gmsh.initialize(["-noenv"], readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("count")
        geometry.build(gmsh)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.model.mesh.generate(geometry.dim)
        return sum(len(tags) for tags in gmsh.model.mesh.getElements(geometry.dim)[1])
    finally:
        gmsh.finalize()


def _geometries():
    from fibrousx.geometry import AxisymmetricCell, CellPairAxisymmetric, OctantCell, Substrate, SubstratePair

    return {"cell 2D": AxisymmetricCell(L=20.0, h_cell=0.1),
            "spheroid 2D": AxisymmetricCell.spheroid(alpha=0.6, L=20.0, h_cell=0.05, growth=0.1),
            "cell pair 2D": CellPairAxisymmetric(L=20.0, d=6.0, h_cell=0.05),
            "spherical shell 2D": AxisymmetricCell(L=10.0, outer="sphere", h_cell=0.05, growth=0.3),
            "octant 3D": OctantCell(L=8.0, h_cell=0.2, growth=0.3),
            "substrate": Substrate(h_cell=0.05),
            "substrate pair 3D": SubstratePair(h_cell=0.3, growth=0.3)}


@pytest.mark.parametrize("name", list(_geometries()))
def test_element_estimate_is_within_a_factor_of_gmsh(name):
    """Measured ratios estimate/gmsh on these: 0.81 (shell) ... 1.25 (octant);
    tolerance: within a factor 1.6 either way."""
    geometry = _geometries()[name]
    ratio = geometry.estimated_elements() / _gmsh_count(geometry)
    assert 1 / 1.6 < ratio < 1.6, ratio


def test_element_estimate_scales_and_guards():
    """In 2D, halving a uniform size quadruples the count (the estimate is an
    integral of 1/h²); h_cell = 1e-9 is refused in well under a second."""
    import time

    from fibrousx.case import MAX_ELEMENTS, Case, CaseError
    from fibrousx.geometry import AxisymmetricCell

    coarse = AxisymmetricCell(L=5.0, h_cell=0.2, growth=1e-9, h_max=0.2).estimated_elements()
    fine = AxisymmetricCell(L=5.0, h_cell=0.1, growth=1e-9, h_max=0.1).estimated_elements()
    assert fine / coarse == pytest.approx(4.0, rel=0.02)  # measured 4.00
    case = {"geometry": {"type": "AxisymmetricCell", "L": 20.0, "h_cell": 1e-9},
            "material": {"type": "NeoHookean", "E_b": 1.0, "nu": 0.3}, "loading": {"strain": 0.1}}
    tic = time.perf_counter()
    with pytest.raises(CaseError, match=f"max_elements = {MAX_ELEMENTS}"):
        Case.from_dict(case)
    assert time.perf_counter() - tic < 5
    big = {**case, "geometry": {**case["geometry"], "h_cell": 0.005}, "solver": {"max_elements": 10**8}}
    assert Case.from_dict(big).geometry.h_cell == 0.005  # allowed when asked


def test_case_validates_without_dolfinx_or_gmsh(tmp_path):
    """case.py imports and validates with DOLFINx, gmsh, PETSc and basix
    blocked (UFL stays: the materials are UFL energies)."""
    code = """
import sys
for name in ("dolfinx", "gmsh", "petsc4py", "basix"):
    sys.modules[name] = None
from fibrousx.case import Case, CaseError
case = Case.from_dict({"geometry": {"type": "AxisymmetricCell", "L": 10.0}, "loading": {"strain": 0.1},
                       "material": {"type": "NeoHookean", "E_b": 1.0, "nu": 0.3}, "boundaries": {"outer_r": "fixed"}})
try:
    Case.from_dict({"geometry": {"type": "AxisymmetricCell", "L": 10.0}, "loading": {"strain": 0.1},
                    "material": {"type": "NeoHookean", "E_b": 1.0, "nu": 0.3}, "measures": {"lambda_c": 0.5}})
except CaseError as exc:
    print(exc)
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[measures] lambda_c = 0.5: must be a finite number ≥ 1"


def test_an_integer_for_a_real_becomes_a_float_and_a_huge_one_is_refused():
    """(before: L = 10**20 passed and crashed numpy with dtype object; 10**400
    raised OverflowError)"""
    from fibrousx.geometry import AxisymmetricCell

    assert type(AxisymmetricCell(a=1, b=1, L=10).L) is float
    with pytest.raises(UserError, match="L = 1000.*must be a finite number"):
        AxisymmetricCell(a=1.0, b=1.0, L=10**400)
