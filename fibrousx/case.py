"""A case: one validated configuration (geometry, material, loading,
boundaries, solver), read from TOML or a dict.

    [geometry]           type = "AxisymmetricCell" | "CellPairAxisymmetric" |
                         "OctantCell" | "FullBoxCell" | "Substrate" |
                         "SubstratePair" | "ImportedCell", and its fields;
                         for the four spheroidal cells also R and alpha
                         (prolate spheroid); an ImportedCell's surface file
                         is relative to the case file
    [material]           type = "FibrousWang" | "NeoHookean" | ..., parameters
    [loading]            type = "contraction" (default): strain (sphere,
                         u0/R) | epsilon_a, epsilon_b | volume_contraction,
                         beta, along z, or with axes = "principal" along the
                         cell's principal axes (also epsilons = [e1, e2, e3],
                         axis = [x, y, z]); type = "surface_displacement" |
                         "traction": file (CSV, relative to the case file),
                         unit, smoothing, max_distance; type = "pressure":
                         value (:mod:`fibrousx.loading`)
    [boundaries]         boundary name = "fixed" | "roller" | "free"
    [solver]             degree, initial_increment, min_increment,
                         max_increment, max_elements (the estimated
                         element count allowed, default 10⁶), nested
                         (true: P1 load stepping, then one P2 Newton
                         solve; the default for a fibre law that switches
                         on, :meth:`fibrousx.problem.CellProblem.nests`),
                         [solver.petsc] options
    [measures]           lambda_c (aligned region; default the material's),
                         error_estimate ("coarser" or "finer": one more solve)
    name                 names the output folder: letters, digits, spaces
                         and _.,=+()- only (default the file's name)
    schema               2: the case-file schema (:mod:`fibrousx.schema`);
                         required in a TOML case file, and a schema-1 case
                         (CellInMatrix) is refused with the geometry to use

Every unknown key is reported with the keys allowed in its place, every bad
value with its section, key and what it must be; nothing needs DOLFINx or
gmsh, and nothing is built before the whole case is valid.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from fibrousx import error_estimate as estimates
from fibrousx import loading, validation
from fibrousx.errors import UserError
from fibrousx.geometry import GEOMETRIES, Geometry, SpheroidalCell, boundary_conditions
from fibrousx.loading import Load
from fibrousx.materials import MATERIALS, Material
from fibrousx.results import read_document
from fibrousx.schema import OLD_TYPE, SCHEMA, refusal


class CaseError(UserError):
    """An invalid case configuration."""


SECTIONS = ("schema", "name", "geometry", "material", "loading", "boundaries", "solver", "measures")
SOLVER_KEYS = ("degree", "initial_increment", "min_increment", "max_increment", "max_elements", "nested", "petsc")
MEASURES_KEYS = ("lambda_c", "error_estimate")

#: Default limit on the estimated element count (``[solver] max_elements``):
#: 400 times the largest mesh of the paper's studies (Fig. 3e, about 2.4e3
#: triangles); P2 on 10⁶ elements is about 4·10⁶ unknowns in 2D and in 3D.
MAX_ELEMENTS = 1_000_000


def _unknown(where, keys, allowed):
    bad = sorted(set(keys) - set(allowed), key=str)
    if bad:
        raise CaseError(f"[{where}]: unknown key{'s' if len(bad) > 1 else ''} {', '.join(map(repr, bad))}; "
                        f"allowed: {', '.join(allowed)}")


def _table(d, key, default=None) -> dict:
    return dict(validation.table(f"[{key}]", d.get(key, default), CaseError))


def _typed(where, table, registry):
    kind = table.get("type")
    if not isinstance(kind, str) or kind not in registry:
        raise CaseError(f"[{where}] type = {validation.show(kind)}: "
                        f"choose one of {', '.join(registry)}")
    return registry[kind], {k: v for k, v in table.items() if k != "type"}


def section_keys(section, table) -> tuple | None:
    """The keys allowed in ``[section]`` (of a geometry or material of the
    table's type); None where any name may appear ([boundaries], [solver.petsc])."""
    registries: dict[str, Mapping[str, type]] = {"geometry": GEOMETRIES, "material": MATERIALS}
    registry = registries.get(section)
    if registry is not None:
        cls = registry.get(table.get("type", "")) if isinstance(table, dict) else None
        fields = [f.name for f in dataclasses.fields(cls)] if cls else []
        return ("type", *fields, *(("R", "alpha") if cls and issubclass(cls, SpheroidalCell) else ()))
    if section == "loading":
        return loading.keys(table)
    return {"solver": SOLVER_KEYS, "measures": MEASURES_KEYS}.get(section)


def _geometry(table):
    if table.get("type") == OLD_TYPE:
        raise CaseError(refusal(table))
    cls, kw = _typed("geometry", table, GEOMETRIES)
    allowed = section_keys("geometry", table)[1:]
    if issubclass(cls, SpheroidalCell):  # semi-axes a, b or size R and shape alpha, not both
        spheroid = "alpha" in kw or "R" in kw
        _unknown("geometry", kw, [k for k in allowed if k not in (("a", "b") if spheroid else ("R", "alpha"))])
        return cls.spheroid(**kw) if spheroid else cls(**kw)
    _unknown("geometry", kw, allowed)
    return cls(**kw)


def _material(table):
    cls, kw = _typed("material", table, MATERIALS)
    _unknown("material", kw, section_keys("material", table)[1:])
    return cls(**kw)


def _section(where, build, table):
    """``build(table)``, its input errors named by their section."""
    try:
        return build(table)
    except CaseError:
        raise
    except UserError as exc:
        raise CaseError(f"[{where}] {exc}") from None


def _petsc(options) -> dict:
    """PETSc options: names to strings, finite numbers or booleans."""
    for key, value in options.items():
        if not (isinstance(value, str | bool) or (isinstance(value, int | float) and math.isfinite(value))):
            raise CaseError(f"[solver] petsc {key} = {validation.show(value)}: "
                            "must be a string, a finite number or true/false")
    return options


def _stepping(solver) -> dict:
    steps = {"initial_increment": 0.25, "min_increment": 1e-3, "max_increment": 0.5, **solver}
    for key, value in steps.items():
        validation.check("[solver]", key, value, lo=0, hi=1, lo_open=True, error=CaseError)
    if not steps["min_increment"] <= steps["initial_increment"]:
        raise CaseError(f"[solver] min_increment = {steps['min_increment']!r} exceeds "
                        f"initial_increment = {steps['initial_increment']!r}")
    return solver


@functools.lru_cache(maxsize=256)
def _estimated_elements(geometry) -> float:
    return geometry.estimated_elements()


def _element_guard(geometry, limit):
    """Refuse a mesh whose estimated element count exceeds ``limit``."""
    n = _estimated_elements(geometry)
    if not n <= limit:  # nan (an overflowing domain) too
        sizes = ", ".join(f"{k} = {getattr(geometry, k):g}" for k in ("h_cell", "growth", "h_max", *geometry.EXTENT))
        count = f"about {n:.2g}" if math.isfinite(n) else "too many"
        raise CaseError(f"[geometry] {sizes}: the mesh would have {count} elements, more than "
                        f"[solver] max_elements = {limit}; coarsen the mesh or raise max_elements")


@dataclass
class Case:
    name: str
    geometry: Geometry
    material: Material
    contraction: Load
    boundaries: dict = field(default_factory=dict)
    degree: int = 2
    #: nested iteration: P1 load stepping, then one Newton solve at ``degree``
    #: (None: where the step control applies, :meth:`fibrousx.problem.CellProblem.nests`)
    nested: bool | None = None
    stepping: dict = field(default_factory=dict)
    petsc_options: dict = field(default_factory=dict)
    lambda_c: float | None = None
    #: "coarser" / "finer": one more solve for an error estimate (:mod:`fibrousx.error_estimate`)
    error_estimate: str | None = None
    source: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_dict(cls, d: dict, name="case", base=".") -> Case:
        """A case from its sections (its files relative to the folder
        ``base``); every input error is one CaseError naming the section and
        key, raised before anything is built."""
        validation.table("a case", d, CaseError)
        _unknown("case", d, SECTIONS)
        if "schema" in d and (d["schema"] is True or d["schema"] != SCHEMA):
            raise CaseError(f"schema = {validation.show(d['schema'])}: this fibrousx reads schema {SCHEMA} case files; "
                            "convert a schema-1 file with `fibrousx migrate OLD.toml > NEW.toml`")
        name = validation.file_name("name", d.get("name", name), CaseError)
        for key in ("geometry", "material", "loading"):
            if key not in d:
                raise CaseError(f"missing section [{key}]")
        geometry = _section("geometry", _geometry, _table(d, "geometry"))
        material = _section("material", _material, _table(d, "material"))
        contraction = _section("loading", lambda t: loading.from_table(t, base), _table(d, "loading"))
        solver = _table(d, "solver", {})
        _unknown("solver", solver, SOLVER_KEYS)
        degree = validation.check("[solver]", "degree", solver.pop("degree", 2), int, choices=(1, 2),
                                  error=CaseError)
        petsc = _petsc(dict(validation.table("[solver] petsc", solver.pop("petsc", {}), CaseError)))
        limit = validation.check("[solver]", "max_elements", solver.pop("max_elements", MAX_ELEMENTS), int, lo=1,
                                 error=CaseError)
        nested = validation.check("[solver]", "nested", solver.pop("nested", None), bool, optional=True,
                                  error=CaseError)
        if nested and degree == 1:
            raise CaseError("[solver] nested = true needs degree = 2 (it starts P2 Newton from P1 load stepping)")
        stepping = _stepping(solver)
        measures = _table(d, "measures", {})
        _unknown("measures", measures, MEASURES_KEYS)
        lambda_c = measures.get("lambda_c", getattr(material, "lambda_c", None))
        if "lambda_c" in measures:
            validation.check("[measures]", "lambda_c", lambda_c, lo=1, error=CaseError)
        error_estimate = validation.check("[measures]", "error_estimate", measures.get("error_estimate"), str,
                                          choices=("coarser", "finer"), optional=True, error=CaseError)
        boundaries = _table(d, "boundaries", {})
        _section("boundaries", lambda b: boundary_conditions(geometry, b), boundaries)
        _section("loading", lambda b: contraction.check_case(geometry, b), boundaries)
        if degree == 2 and geometry.order == 1:
            geometry = dataclasses.replace(geometry, order=2)  # curved cell boundary for P2
        _element_guard(geometry, limit)
        if error_estimate:
            _element_guard(estimates.other_geometry(geometry, error_estimate, CaseError), limit)
        return cls(name=name, geometry=geometry, material=material, contraction=contraction,
                   boundaries=boundaries, degree=degree, nested=nested, stepping=stepping, petsc_options=petsc,
                   lambda_c=lambda_c, error_estimate=error_estimate, source=d)

    @classmethod
    def load(cls, path) -> Case:
        """From a TOML file (or the JSON a sweep writes for each case)."""
        path = Path(path)
        d = read_document(path, json.loads if path.suffix == ".json" else tomllib.loads, CaseError)
        if not isinstance(d, dict) or not d:
            raise CaseError(f"{path}: {'empty' if d == {} else 'not a'} case file (a case has sections "
                            "[geometry], [material] and [loading])")
        geometry = d.get("geometry")
        if path.suffix != ".json" and "schema" not in d and not (isinstance(geometry, dict)
                                                                 and geometry.get("type") == OLD_TYPE):
            raise CaseError(f"{path}: no schema = {SCHEMA} line: a case file states its schema at its top "
                            f"(a schema-1 file is converted by `fibrousx migrate {path.name} > NEW.toml`)")
        if "name" not in d:
            validation.file_name(f"name (from the file name {path.name})", path.stem, CaseError)
        if isinstance(geometry, dict) and isinstance(geometry.get("surface"), str):  # relative to the case file
            d["geometry"] = {**geometry, "surface": str(path.parent / Path(geometry["surface"]).expanduser())}
        return cls.from_dict(d, name=path.stem, base=path.parent)

    def hash(self) -> str:
        """A digest of every parameter: a sweep reuses a result only for the same case."""
        import hashlib

        text = json.dumps({k: v for k, v in self.parameters().items() if k != "name"}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def parameters(self) -> dict:
        return {
            "schema": SCHEMA,
            "name": self.name,
            "geometry": self.geometry.parameters(),
            "material": {"type": type(self.material).__name__, **self.material.parameters()},
            "contraction": self.contraction.parameters(),
            "boundaries": self.boundaries,
            "degree": self.degree,
            **({"nested": self.nested} if self.nested is not None else {}),  # given: older hashes kept
            "stepping": self.stepping,
            "petsc_options": self.petsc_options,
            "lambda_c": self.lambda_c,
            **({"error_estimate": self.error_estimate} if self.error_estimate else {}),  # older hashes kept
        }
