"""A case: one validated configuration (geometry, material, loading,
boundaries, solver), read from TOML or a dict.

    [geometry]           type = "CellInMatrix" | "Substrate", and its fields;
                         for CellInMatrix also R and alpha (prolate spheroid)
    [material]           type = "FibrousWang" | "NeoHookean" | ..., parameters
    [loading]            strain (sphere, u0/R) | epsilon_a, epsilon_b |
                         volume_contraction, beta
    [boundaries]         boundary name = "fixed" | "roller" | "free"
    [solver]             degree, initial_increment, min_increment,
                         max_increment, [solver.petsc] options
    [measures]           lambda_c (aligned region; default the material's)

Every unknown key is reported with the keys allowed in its place.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from fibrousx.geometry import GEOMETRIES, GeometryError
from fibrousx.loading import Contraction, LoadingError
from fibrousx.materials import MATERIALS
from fibrousx.results import read_document
from fibrousx.errors import UserError


class CaseError(UserError):
    """An invalid case configuration."""


SECTIONS = ("name", "geometry", "material", "loading", "boundaries", "solver", "measures")
SOLVER_KEYS = ("degree", "initial_increment", "min_increment", "max_increment", "petsc")
LOADING_FORMS = (("strain",), ("epsilon_a", "epsilon_b"), ("volume_contraction", "beta"))


def _unknown(where, keys, allowed):
    bad = sorted(set(keys) - set(allowed))
    if bad:
        raise CaseError(f"[{where}]: unknown key{'s' if len(bad) > 1 else ''} {', '.join(map(repr, bad))}; "
                        f"allowed: {', '.join(allowed)}")


def _typed(where, table, registry):
    if not isinstance(table, dict):
        raise CaseError(f"[{where}] must be a table")
    kind = table.get("type")
    if kind not in registry:
        raise CaseError(f"[{where}]: type = {kind!r}; choose one of {', '.join(registry)}")
    return registry[kind], {k: v for k, v in table.items() if k != "type"}


def _geometry(table):
    cls, kw = _typed("geometry", table, GEOMETRIES)
    allowed = [f.name for f in dataclasses.fields(cls)]
    if cls.__name__ == "CellInMatrix" and ("alpha" in kw or "R" in kw):
        _unknown("geometry", kw, [k for k in allowed if k not in ("a", "b")] + ["R", "alpha"])
        return cls.spheroid(**kw)
    _unknown("geometry", kw, allowed)
    return cls(**kw)


def _material(table):
    cls, kw = _typed("material", table, MATERIALS)
    _unknown("material", kw, [f.name for f in dataclasses.fields(cls)])
    return cls(**kw)


def _contraction(table):
    keys = tuple(sorted(table))
    for form in LOADING_FORMS:
        if keys == tuple(sorted(form)):
            if form == ("strain",):
                return Contraction.isotropic(table["strain"])
            if form == ("epsilon_a", "epsilon_b"):
                return Contraction(table["epsilon_a"], table["epsilon_b"])
            return Contraction.from_volume(table["volume_contraction"], table["beta"])
    raise CaseError(f"[loading]: give one of {' | '.join(', '.join(f) for f in LOADING_FORMS)}; got {', '.join(keys) or 'nothing'}")


@dataclass
class Case:
    name: str
    geometry: object
    material: object
    contraction: Contraction
    boundaries: dict = field(default_factory=dict)
    degree: int = 2
    stepping: dict = field(default_factory=dict)
    petsc_options: dict = field(default_factory=dict)
    lambda_c: float | None = None
    source: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_dict(cls, d: dict, name="case") -> "Case":
        _unknown("case", d, SECTIONS)
        for key in ("geometry", "material", "loading"):
            if key not in d:
                raise CaseError(f"missing section [{key}]")
        try:
            geometry = _geometry(d["geometry"])
            material = _material(d["material"])
            contraction = _contraction(d["loading"])
        except (GeometryError, LoadingError, TypeError, ValueError) as exc:
            if isinstance(exc, CaseError):
                raise
            raise CaseError(str(exc)) from None
        solver = dict(d.get("solver", {}))
        _unknown("solver", solver, SOLVER_KEYS)
        degree = solver.pop("degree", 2)
        petsc = solver.pop("petsc", {})
        steps = {"initial_increment": 0.25, "min_increment": 1e-3, "max_increment": 0.5, **solver}
        for key, value in steps.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1:
                raise CaseError(f"[solver]: {key} = {value!r} must be a number in (0, 1]")
        if not steps["min_increment"] <= steps["initial_increment"]:
            raise CaseError(f"[solver]: min_increment = {steps['min_increment']!r} exceeds "
                            f"initial_increment = {steps['initial_increment']!r}")
        if degree not in (1, 2):
            raise CaseError(f"[solver]: degree = {degree!r}; allowed: 1, 2")
        measures = dict(d.get("measures", {}))
        _unknown("measures", measures, ("lambda_c",))
        boundaries = d.get("boundaries", {})
        if not isinstance(boundaries, dict):
            raise CaseError("[boundaries] must be a table")
        from fibrousx.problem import BoundaryError, boundary_conditions

        try:
            boundary_conditions(geometry, boundaries)
        except BoundaryError as exc:
            raise CaseError(f"[boundaries]: {exc}") from None
        if degree == 2 and geometry.order == 1:
            geometry = dataclasses.replace(geometry, order=2)  # curved cell boundary for P2
        return cls(name=d.get("name", name), geometry=geometry, material=material, contraction=contraction,
                   boundaries=boundaries, degree=degree, stepping=solver, petsc_options=petsc,
                   lambda_c=measures.get("lambda_c", getattr(material, "lambda_c", None)), source=d)

    @classmethod
    def load(cls, path) -> "Case":
        """From a TOML file (or the JSON a sweep writes for each case)."""
        path = Path(path)
        d = read_document(path, json.loads if path.suffix == ".json" else tomllib.loads, CaseError)
        return cls.from_dict(d, name=d.get("name", path.stem) if isinstance(d, dict) else path.stem)

    def hash(self) -> str:
        """A digest of every parameter: a sweep reuses a result only for the same case."""
        import hashlib

        text = json.dumps({k: v for k, v in self.parameters().items() if k != "name"}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def parameters(self) -> dict:
        return {
            "name": self.name,
            "geometry": self.geometry.parameters(),
            "material": {"type": type(self.material).__name__, **self.material.parameters()},
            "contraction": {**dataclasses.asdict(self.contraction),
                            "volume_contraction": self.contraction.volume_contraction,
                            "beta": self.contraction.beta},
            "boundaries": self.boundaries,
            "degree": self.degree,
            "stepping": self.stepping,
            "petsc_options": self.petsc_options,
            "lambda_c": self.lambda_c,
        }
