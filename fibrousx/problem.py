"""A contracting cell in (or on) a matrix: function space, boundary
conditions, forms and the load-stepped solve.

Boundary kinds (NOTES 9): ``fixed`` (u = 0), ``roller`` (zero normal
displacement, zero tangential traction: the paper's "symmetry (or periodic)"),
``free`` (traction-free).  The symmetry axis r = 0 of axisymmetric models
always has u_r = 0; symmetry planes of quarter/octant models are rollers.
The cell interface moves affinely (:mod:`fibrousx.loading`) or as the
displacement data given on it (:mod:`fibrousx.surface_loads`), scaled by the
load factor; on a substrate only its radial displacement is prescribed (the
cell pulls the gel surface tangentially; NOTES 13).  A traction or pressure
load (``load.neumann``) leaves the interface free and adds the dead load's
work, scaled by the load factor, to the energy.

A problem is nondimensional: it meshes and solves the geometry in units of
the cell size R (:meth:`fibrousx.geometry.Geometry.nondimensional`) and
measures stresses in units of the material's reference modulus
(:func:`fibrousx.stress.reference_modulus`), so that neither OpenCASCADE's
and DOLFINx's absolute geometric tolerances nor PETSc's absolute ones depend
on the user's units.  Its mesh, ``u``, ``geometry`` and stresses are in those
units; :attr:`CellProblem.units` converts results back.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import dolfinx
import dolfinx.fem
import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from fibrousx import compat, meshing
from fibrousx.forms import hyperelastic_forms, volume_element
from fibrousx.geometry import boundary_conditions
from fibrousx.kinematics import Kinematics, deformation_gradient
from fibrousx.solver import ConvergenceError, NewtonSolver, Step, continuation
from fibrousx.stress import InUnits, reference_modulus, with_constants
from fibrousx.surface_loads import surface_cells

log = logging.getLogger(__name__)

#: The growth of the increment after each converged step, and the largest
#: increment, under the step control on the largest stretch (measured on the
#: sphere and spheroid of benchmarks/bench_newton.py, a step that would leave
#: less than half of itself stretched to the full load: growth 4, 5, 6, 8,
#: 10 took 19, 20, 21, 17, 17 and 30, 32, 28, 27, 28 Newton iterations;
#: without that rule growth 3, 4, 5, 6, 8, 12 took 19, 19, 21, 21, 21, 17
#: and 38, 30, 33, 33, 27, 29).
STEP_CONTROL = {"growth": 8.0, "max_increment": 1.0}


def interpolate_on_cells(g, values, cells):
    """``g.interpolate(values, cells0=cells)`` with every rank agreeing: a
    DOF of ``cells`` (this rank's cells on the cell surface) may be owned by
    a rank that holds none of them (DOFs are owned by one of the ranks that
    share them, without ghost cells), which then kept 0 while the ranks
    that hold the cells had the value; the owners take the mean of the
    values written (all equal), then the ghosts are updated."""
    import dolfinx.la

    g.interpolate(values, cells0=cells)
    V = g.function_space
    bs = V.dofmap.index_map_bs
    written = dolfinx.fem.Function(V)
    blocks = np.unique(V.dofmap.list[cells].ravel())
    written.x.array.reshape(-1, bs)[blocks] = 1.0
    g.x.array[written.x.array == 0] = 0.0
    for f in (g, written):
        f.x.scatter_reverse(dolfinx.la.InsertMode.add)
    n = V.dofmap.index_map.size_local * bs
    held = written.x.array[:n] > 0
    g.x.array[:n][held] /= written.x.array[:n][held]
    g.x.scatter_forward()


@dataclass(frozen=True)
class Units:
    """A problem's units in the user's: ``length`` (R) and ``stress`` (the
    reference modulus); a force (a stress times an area) is in ``force``."""

    length: float
    stress: float

    @property
    def force(self) -> float:
        return self.stress * self.length**2


class CellProblem:
    """The finite-element model of one case (geometry, material, contraction:
    the load, any of :mod:`fibrousx.loading`), in the units of the module
    docstring; ``load_report`` holds what the load found on the mesh (the
    cell's principal axes, the data's distance to the surface)."""

    def __init__(self, geometry, material, contraction, *, degree=2, boundaries=None, comm=MPI.COMM_WORLD,
                 petsc_options=None, mesh=None):
        """``mesh``: the :class:`fibrousx.meshing.Mesh` of ``geometry`` if
        one is at hand (another problem's, e.g. the P1 problem of a nested
        solve), else it is read (or generated) by :func:`fibrousx.meshing.mesh`."""
        contraction.check_case(geometry, boundaries)
        self._arguments = dict(geometry=geometry, material=material, contraction=contraction,
                               boundaries=boundaries, comm=comm, petsc_options=petsc_options)
        self.units = Units(length=geometry.R, stress=reference_modulus(material))
        self.geometry, self.material, self.contraction = geometry.nondimensional(), material, contraction
        self.boundaries = boundary_conditions(geometry, boundaries)
        self.mesh = mesh if mesh is not None else meshing.mesh(self.geometry, comm)
        domain = self.mesh.mesh
        gdim = domain.geometry.dim
        self.axisymmetric = geometry.axisymmetric
        self.V = dolfinx.fem.functionspace(domain, ("Lagrange", degree, (gdim,)))
        self.u = dolfinx.fem.Function(self.V, name="displacement")
        self.degree = degree
        symbolic, self.constants = with_constants(material, domain)
        self.symbolic = InUnits(symbolic, dolfinx.fem.Constant(domain, PETSc.ScalarType(self.units.stress)))
        energy, residual, jacobian = hyperelastic_forms(self.symbolic, self.u, self.axisymmetric)
        self.load_factor = dolfinx.fem.Constant(domain, PETSc.ScalarType(0.0))
        self.load_report = {}
        if contraction.neumann:  # the dead load's work; J = ∂²Π/∂u² has no load term
            traction, self.load_report = contraction.traction(self)
            ds = ufl.Measure("ds", domain=domain, subdomain_data=self.mesh.facet_tags)(self.mesh.tag("cell"))
            work = self.load_factor * ufl.dot(traction, self.u) * volume_element(domain, self.axisymmetric) * ds
            energy, residual = energy - work, residual - ufl.derivative(work, self.u, ufl.TestFunction(self.V))
        self.energy = energy
        self._loaded = []  # (Function, its values at full load)
        self._C = None  # C at the cell midpoints, compiled when the step control first asks
        self.bcs = self._dirichlet()
        self.solver = NewtonSolver(residual, jacobian, self.u, self.bcs,
                                   linear=getattr(material, "linear", False), options=petsc_options,
                                   energy=energy)

    @property
    def cell_centre(self):
        return self.geometry.cell_centre

    def _interface_bc(self, fdim, facets):
        """Dirichlet conditions of the cell interface (all components, or
        only the radial one on a substrate)."""
        components = self.geometry.interface_components
        values, self.load_report = self.contraction.interface_displacement(self)
        cells = surface_cells(self.mesh)
        if components is None:
            g = dolfinx.fem.Function(self.V)
            interpolate_on_cells(g, values, cells)
            self._loaded.append((g, g.x.array.copy()))
            return [dolfinx.fem.dirichletbc(g, dolfinx.fem.locate_dofs_topological(self.V, fdim, facets))]
        bcs = []
        for i in components:
            Vi, _ = self.V.sub(i).collapse()
            g = dolfinx.fem.Function(Vi)
            interpolate_on_cells(g, lambda x, i=i: values(x)[i], cells)
            self._loaded.append((g, g.x.array.copy()))
            dofs = dolfinx.fem.locate_dofs_topological((self.V.sub(i), Vi), fdim, facets)
            bcs.append(dolfinx.fem.dirichletbc(g, dofs, self.V.sub(i)))
        return bcs

    def _dirichlet(self):
        fdim = self.mesh.mesh.topology.dim - 1
        V = self.V
        bcs = [] if self.contraction.neumann else self._interface_bc(fdim, self.mesh.facets("cell"))
        zero = PETSc.ScalarType(0.0)
        for name, kind in self.boundaries.items():
            facets = self.mesh.facets(name)
            if kind == "fixed":
                zero_vec = np.zeros(V.mesh.geometry.dim, dtype=PETSc.ScalarType)
                bcs.append(dolfinx.fem.dirichletbc(zero_vec, dolfinx.fem.locate_dofs_topological(V, fdim, facets), V))
            elif kind == "roller":
                i = self.geometry.boundary(name).normal
                dofs = dolfinx.fem.locate_dofs_topological(V.sub(i), fdim, facets)
                bcs.append(dolfinx.fem.dirichletbc(zero, dofs, V.sub(i)))
        return bcs

    @property
    def interface_data(self):
        """The Functions that hold the cell interface's Dirichlet data (one,
        or one per prescribed component on a substrate), e.g. for an inverse
        problem that sets them itself (:mod:`fibrousx.inverse`)."""
        return [g for g, _ in self._loaded]

    def set_load(self, t):
        """Interface displacement or surface load at load factor t ∈ [0, 1]."""
        self.load_factor.value = t
        for g, full in self._loaded:
            g.x.array[:] = t * full

    def largest_stretch(self):
        """The largest principal stretch λ1 (Eq. 2) of ``u`` at the midpoint
        of each cell this rank owns (the load stepping's step control)."""
        mesh = self.mesh.mesh
        tdim = mesh.topology.dim
        if self._C is None:
            C = Kinematics(deformation_gradient(self.u, self.axisymmetric), self.axisymmetric).C
            self._C = compat.expression(C, np.full((1, tdim), 1.0 / (tdim + 1)))
        cells = np.arange(mesh.topology.index_map(tdim).size_local, dtype=np.int32)
        C = np.asarray(self._C.eval(mesh, cells)).reshape(-1, 3, 3)
        return np.sqrt(np.maximum(np.linalg.eigvalsh(C)[:, -1], 0.0))

    def switch_on(self) -> float | None:
        """The stretch λ1 = λc − λt/2 > 1 at which this problem's fibres
        switch on (:class:`fibrousx.fibre_laws.SmoothedPiecewise`), where
        the load stepping's step control applies; None otherwise (another
        law, or ``snes_type = ksponly``: one linear solve per step)."""
        onset = getattr(getattr(self.material, "fibre_law", None), "lambda_1", None)
        if onset is None or float(onset) <= 1 or self.solver.kind == "ksponly":
            return None
        return float(onset)

    def nests(self, nested=None) -> bool:
        """Whether :meth:`solve` with ``nested`` uses nested iteration: as
        asked, or (None) at degree 2 where the step control applies."""
        return self.degree > 1 and self.switch_on() is not None if nested is None else bool(nested)

    def solve(self, report=None, *, nested=None, **stepping):
        """Load-stepped solve to the full contraction; returns the steps.

        A material whose fibres switch on at a stretch λ1 = λc − λt/2 > 1
        (:class:`fibrousx.fibre_laws.SmoothedPiecewise`) gets the step
        control on the largest stretch of :func:`fibrousx.solver.continuation`
        with the bound Δ = λ1 − 1: the first step keeps the linearised
        largest stretch below the switch-on, and the increments after it
        grow by :data:`STEP_CONTROL` up to the full load (benchmarks/
        bench_newton.py: 17 instead of 30 Newton iterations on the sphere,
        27 instead of 40 on the α = 2/3 spheroid).  ``stepping`` overrides
        any of these.  Not with ``snes_type = ksponly``, one linear solve per
        step, which the linearised first step would make two.

        ``nested`` (nested iteration, for degree > 1; None: :meth:`nests`
        decides, by default where the step control applies): the load stepping
        runs on P1 elements on the same mesh, and its displacement,
        interpolated, starts one Newton solve at the full load at this
        degree (the last step returned; the P1 steps before it have
        ``degree`` 1).  Should that solve fail, the load stepping runs at
        this degree from the start, its steps after the failed one.
        (benchmarks/bench_newton.py against --no-nested: 5 and 7 P2 Newton
        iterations on the sphere and spheroid after 17 and 26 P1 ones on a
        quarter of the DOFs, against 17 and 27 P2 ones; CPU time 0.42 and
        0.70 s against 0.74 and 1.38 s; the fields within 5.6e-12 and
        2.1e-10; the 318 k-DOF octant on 2 ranks 95 s against 191 s.)
        At degree 1 there is nothing to nest: ``nested = True`` is refused."""
        if nested and self.degree == 1:
            raise ValueError("nested iteration needs degree 2 (P1 load stepping, then P2 Newton)")
        if self.nests(nested):
            return self._nested_solve(report, stepping)
        onset = self.switch_on()
        if onset is not None:
            stepping = {"max_stretch_change": onset - 1, **STEP_CONTROL, **stepping}
        return continuation(self.solver, self.set_load, report=report, stretch=self.largest_stretch, **stepping)

    def _nested_solve(self, report, stepping):
        """:meth:`solve` with ``nested``: P1 load stepping on this mesh, then
        Newton at the full load from its interpolated displacement."""
        start = self.u.x.array.copy()
        coarse = CellProblem(**self._arguments, degree=1, mesh=self.mesh)
        steps = []

        def coarse_report(step):
            steps.append(replace(step, degree=1))
            if report:
                report(steps[-1])

        try:
            coarse.solve(coarse_report, nested=False, **stepping)
            self.u.interpolate(coarse.u)
            self.u.x.scatter_forward()
        except ConvergenceError as exc:  # the stepping below, at this degree, from the start
            self.u.x.array[:] = start
            self._falling_back(f"the P1 load stepping failed ({exc})")
        finally:
            coarse.solver.destroy()
        if steps and steps[-1].converged:
            tic = time.perf_counter()
            self.set_load(1.0)
            res = self.solver.solve()
            steps.append(Step.of(1.0, 1.0, res, time.perf_counter() - tic))
            if report:
                report(steps[-1])
            if res.converged:
                return steps
            self.u.x.array[:] = start
            self._falling_back(f"the P{self.degree} Newton solve at the full load from the P1 displacement failed "
                               f"({res.message or res.reason} after {res.iterations} iterations)")
        self.set_load(0.0)
        return steps + self.solve(report, nested=False, **stepping)

    def _falling_back(self, why):
        """Say (once, on rank 0) that the nested solve falls back to load
        stepping at this degree from the start, and ``why``."""
        if self.mesh.mesh.comm.rank == 0:
            log.warning("nested iteration: %s; load stepping at degree %d from load 0 instead", why, self.degree)

    def dofs(self) -> int:
        return self.V.dofmap.index_map.size_global * self.V.dofmap.index_map_bs

