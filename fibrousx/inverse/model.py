"""The forward model of a parametric inversion: bead displacements as a
function of the cell's contraction (ε_a, ε_b; Sec. 3.2), optionally of
material parameters, and of a rigid drift of the bead stage, with their
sensitivities by tangent-linear solves.

The contraction enters as Dirichlet data on the cell interface,
g(p) = ε_a G_a + ε_b G_b (:mod:`fibrousx.loading`: G_a = −(x − x_c, y − y_c, 0),
G_b = −(0, 0, z − z_c); for an imported cell the same about its centroid
with the long axis its longest principal axis, :func:`long_axis`).  At a converged state u(p), R(u(p), p) = 0, so
the sensitivity w = ∂u/∂p solves the linear system with the Jacobian
K = ∂R/∂u at u(p):

    K w = −∂R/∂p on the free DOFs,   w = ∂g/∂p on the constrained ones,

one solve per parameter with the solver's own KSP (the Jacobian assembled
once at the converged state: its factorisation, or preconditioner, serves
every parameter).  For ε_a, ε_b the right-hand side is the lifting of G_a,
G_b; for a material parameter q it is −∂R/∂q assembled from the residual
with every Constant that depends on q (e.g. λt = 0.25 (λc − 1) when λt was
not given) differentiated, each through a piecewise-constant stand-in
(UFL does not differentiate with respect to a Constant).  The drift adds
t + ω × X to every bead (no PDE solve; ω a small rotation, optional).

Each forward solve starts from the last converged state moved by the
sensitivities (the tangent predictor u + w Δp); if Newton fails from there,
load stepping (:func:`fibrousx.solver.continuation`) goes along the straight
path from the last converged parameters to the new ones; the first solve
steps from rest.  :attr:`BeadModel.counts` counts the cost in PDE work:
Jacobian assemblies and linear solves (Newton iterations, the solver's
convergence check, the sensitivities).
"""

from __future__ import annotations

import dataclasses

import dolfinx
import dolfinx.fem
import dolfinx.fem.petsc
import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from fibrousx import compat
from fibrousx.errors import UserError
from fibrousx.geometry import ImportedCell, SpheroidalCell
from fibrousx.loading import Contraction, PrincipalContraction
from fibrousx.materials import MATERIALS
from fibrousx.sampling import Sampler, SymmetryMap, mirror_planes
from fibrousx.solver import ConvergenceError, continuation
from fibrousx.stress import update_constants

STRAINS = ("epsilon_a", "epsilon_b")
DRIFT = ("t_x", "t_y", "t_z")
ROTATION = ("w_x", "w_y", "w_z")


class InverseError(UserError):
    """An inversion that cannot be set up (geometry, parameters)."""


class ForwardFailure(RuntimeError):
    """A forward solve that failed, with the parameters it failed at."""


def _unit_strain(V, centre, axis, along_axis):
    """G_a (``along_axis`` False) or G_b on V: the interface displacement of a
    unit contractile strain across or along the long axis ``axis`` (a unit
    vector), −P (x − c) with P = n nᵀ along it, I − n nᵀ across."""
    n = np.asarray(axis, dtype=float)
    P = np.outer(n, n) if along_axis else np.eye(len(n)) - np.outer(n, n)
    G = dolfinx.fem.Function(V)
    G.interpolate(lambda x: -P @ (x[: len(n)] - np.asarray(centre, dtype=float)[:, None]))
    return G.x.array.copy()


def long_axis(problem):
    """(centre, long axis) of the contraction's ε_a, ε_b: the model's z about
    the cell centre, or, for a contraction along the cell's principal axes
    (:class:`fibrousx.loading.PrincipalContraction`: an imported cell), its
    given axis or the cell's longest principal axis, about its centroid."""
    from fibrousx.cell_shape import cell_shape

    contraction = problem.contraction
    if isinstance(contraction, PrincipalContraction):
        shape = cell_shape(problem.mesh)
        axis = shape.principal[1][:, 0] if contraction.axis is None else contraction.axis
        return shape.centroid, np.asarray(axis, dtype=float)
    return np.asarray(problem.cell_centre, dtype=float), np.eye(problem.mesh.mesh.geometry.dim)[-1]


def rigid_motion(x, t, w=None):
    """The stage drift t + ω × x at the points ``x`` (n, 3): a translation and
    a small rotation (``w`` None: none)."""
    return np.asarray(t, dtype=float) + (0.0 if w is None else np.cross(w, x))


def rigid_jacobian(x, rotation=False):
    """∂(t + ω × x)/∂(t, ω) at the points ``x`` (n, 3): shape (n, 3, 3 or 6)."""
    n = len(x)
    J = np.zeros((n, 3, 6 if rotation else 3))
    J[:, :, :3] = np.eye(3)
    for k in range(3 if rotation else 0):  # ∂(ω × x)/∂ω_k = e_k × x
        J[:, :, 3 + k] = np.cross(np.eye(3)[k], x)
    return J


def parameter_names(case, material=(), rotation=False) -> tuple:
    """The parameters of an inversion of ``case``: ε_a, ε_b, the material
    parameters named in ``material``, the drift t (and ω); refuses a case
    that is not a cell in a matrix and a parameter the material lacks."""
    geometry = case.geometry
    if not isinstance(geometry, SpheroidalCell | ImportedCell):
        raise InverseError(f"[geometry] type = {type(geometry).__name__}: inversion needs a cell in a matrix "
                           "(AxisymmetricCell, CellPairAxisymmetric, OctantCell, FullBoxCell, ImportedCell)")
    fields = [f.name for f in dataclasses.fields(case.material)]
    for name in material:
        if name not in fields or name == "E_b":
            raise InverseError(f"material parameter {name!r}: choose from "
                               f"{', '.join(f for f in fields if f != 'E_b')} (not E_b: under displacement "
                               "control the beads cannot tell it)")
    if len(set(material)) != len(material):
        raise InverseError(f"material parameters {', '.join(material)}: one is named twice")
    return (*STRAINS, *material, *DRIFT, *(ROTATION if rotation else ()))


class BeadModel:
    """u_bead(p) for the beads at reference positions ``x`` (n, 3), in the
    case's length unit; ``material`` names the material parameters to free,
    ``rotation`` adds a small stage rotation to the drift."""

    def __init__(self, case, x, material=(), rotation=False, comm=MPI.COMM_WORLD):
        from fibrousx.problem import CellProblem

        self.names = parameter_names(case, material, rotation)
        given = dict(case.source.get("material", {})) or {"type": type(case.material).__name__,
                                                          **case.material.parameters()}
        geometry = case.geometry
        self.case, self.material_names, self.rotation = case, tuple(material), rotation
        self._given = given
        # SNES's own tight tests (snes_rtol 1e-10) and exact linear solves, not the 3D default's inexact
        # Newton stopped at the convergence check's 1e-8: the forward states the optimiser sees are then
        # the same on any number of ranks to round-off (with the default, 2 ranks drifted from 1 by 2 % of
        # the fitted surface field over a field inversion's 200 L-BFGS iterations)
        tight = {"snes_ksp_ew": "false", "snes_rtol": 1e-10}
        self.problem = problem = CellProblem(geometry, case.material, case.contraction, degree=case.degree,
                                             boundaries=case.boundaries, comm=comm,
                                             petsc_options={**tight, **case.petsc_options})
        self.R = problem.units.length
        self.x = np.asarray(x, dtype=float)
        self.map = SymmetryMap(self.x / self.R, geometry.axisymmetric, mirror_planes(geometry))
        self.sampler = Sampler(problem.V, self.map.model_points)
        data = problem.interface_data
        if len(data) != 1:
            raise InverseError("inversion needs the whole interface displacement prescribed")
        self.g = data[0]
        centre, axis = long_axis(problem)
        self.G = {"epsilon_a": _unit_strain(problem.V, centre, axis, False),
                  "epsilon_b": _unit_strain(problem.V, centre, axis, True)}
        self.counts = {"forward_solves": 0, "newton_iterations": 0, "jacobian_assemblies": 0, "linear_solves": 0,
                       "failed_attempts": 0}
        self._p = None  # the parameters (dict) of the converged state held in u
        self._u = None
        self._w = None  # the sensitivities at _p
        self._forms = {}
        #: whether a forward solve whose Newton fails from the last converged
        #: state steps the load there (else it fails at once: a line search's trial point)
        self.load_stepping = True

    def restrict(self, keep):
        """Only the beads ``keep`` (a boolean array) from now on."""
        self.x = self.x[keep]
        self.map = SymmetryMap(self.x / self.R, self.case.geometry.axisymmetric, mirror_planes(self.case.geometry))
        self.sampler = Sampler(self.problem.V, self.map.model_points)

    def reset(self):
        """Forget the converged state: the next solve steps from rest."""
        self._p = self._u = self._w = None

    # -- parameters -----------------------------------------------------
    def split(self, values):
        """{name: value} of a parameter vector in the order of :attr:`names`."""
        return dict(zip(self.names, map(float, values)))

    def initial(self):
        """The case's contraction and material, zero drift."""
        c = self.case.contraction
        if isinstance(c, PrincipalContraction):  # (ε_b, ε_a, ε_a) along the principal axes
            c = Contraction(c.epsilons[1], c.epsilons[0])
        p = {"epsilon_a": c.epsilon_a, "epsilon_b": c.epsilon_b}
        p.update({k: float(getattr(self.case.material, k)) for k in self.material_names})
        return np.array([p.get(k, 0.0) for k in self.names])

    def material(self, p):
        """The material with the free parameters of ``p`` (derived ones,
        e.g. a default λt, follow)."""
        kw = {k: v for k, v in self._given.items() if k != "type"}
        kw.update({k: p[k] for k in self.material_names})
        return MATERIALS[self._given["type"]](**kw)

    def _apply(self, p):
        self.g.x.array[:] = p["epsilon_a"] * self.G["epsilon_a"] + p["epsilon_b"] * self.G["epsilon_b"]
        if self.material_names:
            update_constants(self.problem.constants, self.material(p))

    # -- forward --------------------------------------------------------
    def _count(self, iterations, converged):
        c = self.counts
        c["newton_iterations"] += iterations
        c["jacobian_assemblies"] += iterations + (1 if converged and iterations == 0 else 0)
        c["linear_solves"] += iterations + (1 if converged else 0)  # the convergence check's solve
        c["failed_attempts"] += 0 if converged else 1

    def solve(self, values):
        """The converged state at the parameter vector ``values``; raises
        :class:`ForwardFailure` naming the parameters if load stepping fails."""
        self.reach({k: v for k, v in self.split(values).items() if k in (*STRAINS, *self.material_names)})

    def _rest(self, p):
        """``p`` with the Dirichlet data at rest (the start of a first solve)."""
        return {**p, **dict.fromkeys(STRAINS, 0.0)}

    def _describe(self, p):
        return ", ".join(f"{k} = {v:.6g}" for k, v in p.items())

    def reach(self, p):
        """The converged state at the model parameters ``p`` (a dict of what
        :meth:`_apply` sets), from the last one (module docstring)."""
        same = self._p is not None and all(np.array_equal(p[k], self._p[k]) for k in p)
        if self.problem.mesh.mesh.comm.allreduce(same, op=MPI.LAND):  # field data differ on some ranks only
            return
        u = self.problem.u
        solver = self.problem.solver
        self.counts["forward_solves"] += 1
        if self._p is not None:
            self._predict(p)
            self._apply(p)
            res = solver.solve()
            self._count(res.iterations, res.converged)
            if res.converged:
                return self._accept(p)
            u.x.array[:] = self._u
            if not self.load_stepping:
                self._apply(self._p)
                raise ForwardFailure(f"Newton from the last converged state failed at {self._describe(p)} "
                                     "(no load stepping for a trial point)")
            start = self._p
        else:
            u.x.array[:] = 0.0
            start = self._rest(p)
        try:
            continuation(solver, lambda t: self._apply({k: start[k] + t * (p[k] - start[k]) for k in p}),
                         report=lambda step: self._count(step.iterations, step.converged), **self.case.stepping)
        except ConvergenceError as exc:
            if self._u is not None:
                u.x.array[:] = self._u
                self._apply(self._p)
            raise ForwardFailure(f"the forward solve failed at {self._describe(p)}: {exc}") from None
        return self._accept(p)

    def _predict(self, p):
        """u ← the tangent predictor u + w Δp, if the sensitivities w are known."""
        if self._w is not None:
            self.problem.u.x.array[:] = self._u + sum((p[k] - self._p[k]) * self._w[k] for k in p)

    def _accept(self, p):
        self._p, self._u, self._w = dict(p), self.problem.u.x.array.copy(), None

    # -- sensitivities ---------------------------------------------------
    def _material_form(self, name):
        """Σ_c (dc/dq) ∂R/∂c for the material parameter q = ``name``: the
        Constants c of the material that move with q (found once, at the
        first state: the materials' relations between parameters are
        linear), each replaced by a piecewise-constant Function to
        differentiate; compiled once, dc/dq in Constants."""
        if name in self._forms:
            return self._forms[name]
        problem = self.problem
        moving = [key for key, rate in self._rates(name).items() if rate != 0.0]
        residual = ufl.derivative(problem.energy, problem.u, ufl.TestFunction(problem.V))
        DG0 = dolfinx.fem.functionspace(problem.mesh.mesh, ("DG", 0))
        one = dolfinx.fem.Function(DG0)
        one.x.array[:] = 1.0
        stand_ins = {key: dolfinx.fem.Function(DG0) for key in moving}
        weights = {key: dolfinx.fem.Constant(problem.mesh.mesh, PETSc.ScalarType(0.0)) for key in moving}
        replaced = ufl.replace(residual, {problem.constants[key]: f for key, f in stand_ins.items()})
        form = sum(weights[key] * ufl.derivative(replaced, f, one) for key, f in stand_ins.items())
        self._forms[name] = (compat.form(form), stand_ins, weights)
        return self._forms[name]

    def _rates(self, name):
        """{Constant's name: dc/dq} at the current state (central differences,
        exact for the linear relations of the materials)."""
        q = self._p[name]
        h = 1e-6 * max(abs(q), 1.0)
        hi, lo = self.material({**self._p, name: q + h}), self.material({**self._p, name: q - h})
        return {key: (float(getattr(hi, key)) - float(getattr(lo, key))) / (2 * h) for key in self.problem.constants}

    def _material_rhs(self, name, b):
        """b ← −∂R/∂q at the current state (q = ``name``)."""
        form, stand_ins, weights = self._material_form(name)
        rates = self._rates(name)
        for key, f in stand_ins.items():
            weights[key].value = rates[key]
            f.x.array[:] = self.problem.constants[key].value
        with b.localForm() as local:
            local.set(0.0)
        dolfinx.fem.petsc.assemble_vector(b, form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        b.scale(-1.0)
        compat.set_bc(b, self.problem.bcs, None, 0.0)

    def _strain_rhs(self, name, b):
        """b ← the lifting of ∂g/∂p = G."""
        self._lifting(self.G[name], b)

    def _lifting(self, data, b):
        """b ← −K_{·c} data with b_c = data (zero data on the other
        constraints): the right-hand side of K w = 0 with w = data on Γ."""
        solver = self.problem.solver
        saved = self.g.x.array.copy()
        self.g.x.array[:] = data
        with b.localForm() as local:
            local.set(0.0)
        dolfinx.fem.petsc.apply_lifting(b, [solver.J], bcs=[self.problem.bcs])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        compat.set_bc(b, self.problem.bcs, None, 1.0)
        self.g.x.array[:] = saved

    def sensitivities(self):
        """{name: ∂u/∂p (DOF array)} at the last converged state, for the
        contraction and material parameters (the module docstring)."""
        if self._w is not None:
            return self._w
        solver = self.problem.solver
        A = solver.A
        A.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix(A, solver.J, bcs=self.problem.bcs)
        A.assemble()
        self.counts["jacobian_assemblies"] += 1
        ksp = solver.snes.getKSP()
        b, w = solver.b.duplicate(), solver.b.duplicate()
        out = {}
        for name in (*STRAINS, *self.material_names):
            (self._strain_rhs if name in STRAINS else self._material_rhs)(name, b)
            ksp.solve(b, w)
            self.counts["linear_solves"] += 1
            if ksp.getConvergedReason() <= 0:
                raise ForwardFailure(f"the sensitivity solve for {name} did not converge (KSP reason "
                                     f"{ksp.getConvergedReason()})")
            f = dolfinx.fem.Function(self.problem.V)
            w.copy(f.x.petsc_vec)
            f.x.scatter_forward()
            out[name] = f.x.array.copy()
        b.destroy()
        w.destroy()
        self._w = out
        return out

    # -- beads -------------------------------------------------------------
    def _field_at_beads(self, array):
        f = dolfinx.fem.Function(self.problem.V)
        f.x.array[:] = array
        return self.map.displacement(self.sampler.values(f)) * self.R

    def displacements(self, values):
        """Bead displacements (n, 3) at the parameter vector ``values``."""
        p = self.split(values)
        self.solve(values)
        u = self.map.displacement(self.sampler.values(self.problem.u)) * self.R
        return u + rigid_motion(self.x, [p[k] for k in DRIFT], [p.get(k, 0.0) for k in ROTATION])

    def jacobian(self, values):
        """∂(bead displacements)/∂p, shape (n, 3, len(names))."""
        self.solve(values)
        w = self.sensitivities()
        rigid = rigid_jacobian(self.x, self.rotation)
        nuisance = (*DRIFT, *ROTATION)
        J = np.zeros((len(self.x), 3, len(self.names)))
        for j, name in enumerate(self.names):
            J[:, :, j] = self._field_at_beads(w[name]) if name in w else rigid[:, :, nuisance.index(name)]
        return J

    def destroy(self):
        self.problem.solver.destroy()
