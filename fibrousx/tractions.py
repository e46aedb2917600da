"""The forces a cell exerts on the gel: consistent nodal reactions on the
cell surface, the surface traction, the contractility and the force dipole
(issue 12).

Reactions.  The residual of the unconstrained equations at the solution,
R_i(u) = ∂Π/∂u_i (the internal nodal forces of the energy of Eq. 1; in the
axisymmetric model Π carries 2π r, :func:`fibrousx.forms.volume_element`,
so a node's force is the total force on its ring), vanishes at the free
DOFs; at the Dirichlet DOFs of the cell interface it is the force that must
be applied to the gel there to hold it: the force the cell exerts on the
gel.  These nodal forces are the work-consistent ones, f · δu = δΠ, not an
interpolation of a stress.  For a traction-loaded cell (``load.neumann``)
the interface is free and the same residual is taken without the load's
work: the strain energy's own nodal forces, which equal the applied ones.
The forces are in the case's units: its stress unit times its length
unit squared (kPa and µm: nN).

Traction.  The nominal (first Piola–Kirchhoff) traction t per reference
area is the L² projection of the reactions onto the trace of the
displacement space: ∫_Γ t · v dΓ = f(v) for every v of the trace, solved
with the consistent surface mass matrix (2π r dΓ in the axisymmetric
model).  A lumped mass is not used: the row sums of the P2 mass of a
triangle vanish at its vertices.  Where the gel's stress is in the trace
space, t = P N exactly.

Symmetry.  A node of the interface that also lies on a symmetry plane or
axis of the model holds, in the component normal to it, the reaction of
the symmetry condition (the pull of the mirror image across the plane),
not the cell's: by the symmetry that component of the cell's force
vanishes there, and it is set to zero.

Whole cell.  The points and forces of :class:`SurfaceForces` are those of
the whole surface: a model that is a symmetric part of the cell (an octant;
the half z ≥ 0 of an axisymmetric model) is unfolded across each imposed
mirror plane through the cell's centre (a node on the plane becomes one
node of the whole surface, with twice its in-plane force and no normal
force: its mirror image's cancels it), so that their sums are the whole
cell's.  In the axisymmetric model each point is a ring (r, z) carrying the
ring's total force (F_r, F_z): the net force of the cell is along z only
(the radial ring forces cancel), and :func:`contractility` and
:func:`force_dipole` sum over the rings in closed form.

MPI: every rank's owned interface DOFs are gathered, so the arrays and
every quantity computed from them are the same on every rank.
"""

from __future__ import annotations

from dataclasses import dataclass

import dolfinx
import dolfinx.fem
import dolfinx.fem.petsc
import numpy as np
import ufl
from petsc4py import PETSc

from fibrousx import compat
from fibrousx.forms import hyperelastic_forms, volume_element
from fibrousx.sampling import mirror_planes

#: A node within this fraction of the cell size R of a mirror plane lies on it.
ON_PLANE = 1e-9


@dataclass
class SurfaceForces:
    """The cell's forces on the gel on the boundary ``tag`` of a solved
    problem (module docstring).

    ``reaction``: the nodal forces as a Function on the displacement space
    (zero off the boundary; the model's part of the cell); ``traction``: the
    traction per reference area on the same space (zero off the boundary);
    ``points`` (n, gdim) and ``forces`` (n, gdim): the nodes and nodal forces
    of the whole surface, on every rank; ``total``: their sum as a 3-vector
    (x, y, z; (0, 0, F_z) in the axisymmetric model); ``centre``: the cell
    centre, about which :meth:`summary` takes the dipole."""

    reaction: dolfinx.fem.Function
    traction: dolfinx.fem.Function
    points: np.ndarray
    forces: np.ndarray
    total: np.ndarray
    centre: np.ndarray
    tag: str  # the boundary's name (names joined by "+")

    def summary(self) -> dict:
        """Contractility, epicentre, net force and dipole, for results.json."""
        centre = force_epicentre(self.points, self.forces)
        dipole, eigenvalues = force_dipole(self.points - self.centre, self.forces)
        return {"boundary": self.tag, "nodes": len(self.points),
                "contractility": contractility(self.points, self.forces, centre),
                "force_epicentre": centre.tolist(), "net_force": self.total.tolist(),
                "sum_of_force_magnitudes": float(_magnitudes(self.points, self.forces).sum()),
                "force_dipole": dipole.tolist(), "force_dipole_eigenvalues": eigenvalues.tolist(),
                "units": "forces: the case's stress unit × length unit² (kPa, µm: nN); dipole: × length unit"}


def _magnitudes(points, forces):
    """|f| of each node (of each ring: the sum of its nodes' |f| over the ring)."""
    if points.shape[1] == 2:  # a ring: its radial forces point along e_r all round
        return np.hypot(forces[:, 0], forces[:, 1])
    return np.linalg.norm(forces, axis=1)


def _internal_residual(problem):
    """The compiled residual of the strain energy alone (the solver's own,
    unless a dead load's work is part of the problem's energy)."""
    if not problem.contraction.neumann:
        return problem.solver.R
    return compat.form(hyperelastic_forms(problem.symbolic, problem.u, problem.axisymmetric)[1])


def _project(problem, names, on, values):
    """The L² projection onto the trace (module docstring) of the nodal
    forces ``values`` (a DOF array, zero off the boundaries ``names``,
    whose DOF blocks are ``on``): the Function t with ∫ t · v dΓ = values(v)."""
    V = problem.V
    domain = V.mesh
    ds = ufl.Measure("ds", domain=domain, subdomain_data=problem.mesh.facet_tags)
    ds = ds(tuple(problem.mesh.tag(name) for name in names))
    t, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    # the volume term (zero) puts every DOF's diagonal in the sparsity (the 1 set off the boundary)
    nothing = dolfinx.fem.Constant(domain, PETSc.ScalarType(0.0))
    mass = compat.form(ufl.inner(t, v) * volume_element(domain, problem.axisymmetric) * ds
                       + nothing * ufl.inner(t, v) * ufl.dx(domain=domain, degree=1))
    blocks = V.dofmap.index_map.size_local + V.dofmap.index_map.num_ghosts
    off = np.setdiff1d(np.arange(blocks, dtype=np.int32), on)
    elsewhere = dolfinx.fem.dirichletbc(np.zeros(domain.geometry.dim, dtype=PETSc.ScalarType), off, V)
    A = dolfinx.fem.petsc.assemble_matrix(mass, bcs=[elsewhere])  # 1 on the constrained diagonal
    A.assemble()
    traction = dolfinx.fem.Function(V, name="traction")
    rhs = dolfinx.fem.Function(V)
    rhs.x.array[:] = values
    b = rhs.x.petsc_vec
    compat.set_bc(b, [elsewhere], None, 1.0)
    ksp = PETSc.KSP().create(domain.comm)
    ksp.setOperators(A)
    ksp.setType("cg")
    ksp.getPC().setType("jacobi")
    ksp.setTolerances(rtol=1e-12, atol=1e-30, max_it=10000)
    ksp.solve(b, traction.x.petsc_vec)
    reason = ksp.getConvergedReason()
    ksp.destroy()
    A.destroy()
    if reason <= 0:
        raise RuntimeError(f"the traction's surface-mass solve did not converge (KSP reason {reason})")
    traction.x.scatter_forward()
    return traction


def whole_surface(points, forces, planes, tolerance):
    """``points`` and ``forces`` (n, gdim) of a symmetric part unfolded
    across the mirror planes x_k = 0, k in ``planes`` (module docstring);
    a point within ``tolerance`` of a plane lies on it."""
    for k in planes:
        on = np.abs(points[:, k]) <= tolerance
        doubled = 2.0 * forces[on]
        doubled[:, k] = 0.0
        flip = np.ones(points.shape[1])
        flip[k] = -1.0
        points = np.concatenate([points[~on], points[on], points[~on] * flip])
        forces = np.concatenate([forces[~on], doubled, forces[~on] * flip])
    return points, forces


def _boundary(problem, tag):
    """(names, local DOF blocks, owned ones) of the boundary ``tag``."""
    names = (tag,) if isinstance(tag, str) else tuple(tag or ("cell",))
    V = problem.V
    facets = np.unique(np.concatenate([problem.mesh.facets(name) for name in names]))
    on = dolfinx.fem.locate_dofs_topological(V, V.mesh.topology.dim - 1, facets)
    return names, on, on[on < V.dofmap.index_map.size_local]


def _model_forces(problem, names, nodes):
    """The nodal forces (len(nodes), gdim) at the owned DOF blocks ``nodes``
    of the boundaries ``names``, in the problem's units (the reference
    modulus × R²), a symmetry condition's own reaction taken out."""
    V = problem.V
    residual = _internal_residual(problem)
    b = compat.create_vector(residual)
    with b.localForm() as local:
        local.set(0.0)
    dolfinx.fem.petsc.assemble_vector(b, residual)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    nodal = b.array_r.reshape(-1, V.dofmap.index_map_bs)[nodes].copy()
    b.destroy()
    for other in problem.geometry.boundaries:  # module docstring, "Symmetry"
        if other.imposed and other.normal is not None and other.name not in names:
            held = dolfinx.fem.locate_dofs_topological(V, V.mesh.topology.dim - 1, problem.mesh.facets(other.name))
            nodal[np.isin(nodes, held), other.normal] = 0.0
    return nodal


def _whole(problem, nodes, nodal):
    """Points and forces of the whole surface (module docstring), gathered
    from every rank, in the case's units."""
    V, units, geometry = problem.V, problem.units, problem.geometry
    comm = V.mesh.comm
    centre = np.asarray(geometry.cell_centre, dtype=float)
    planes = [k for k in mirror_planes(geometry) if abs(centre[k]) <= ON_PLANE * geometry.R]
    x = V.tabulate_dof_coordinates()[nodes, : V.mesh.geometry.dim]
    x, f = whole_surface(x, nodal, planes, ON_PLANE * geometry.R)
    if comm.size > 1:
        x, f = np.concatenate(comm.allgather(x)), np.concatenate(comm.allgather(f))
    return x * units.length, f * units.force


def nodal_forces(problem, tag=None) -> tuple[np.ndarray, np.ndarray]:
    """(points, forces) of the whole surface ``tag`` (:func:`surface_forces`)
    without the Functions: what :func:`contractility` and
    :func:`force_dipole` take."""
    names, _, nodes = _boundary(problem, tag)
    return _whole(problem, nodes, _model_forces(problem, names, nodes))


def surface_forces(problem, tag=None) -> SurfaceForces:
    """The forces on the gel at the boundary ``tag`` (default the cell
    interface, "cell"; or a sequence of boundary names: their union, each
    node once) of the solved ``problem`` (a
    :class:`fibrousx.problem.CellProblem` holding its converged state), in the
    case's units (module docstring)."""
    names, on, nodes = _boundary(problem, tag)
    nodal = _model_forces(problem, names, nodes)
    V, units = problem.V, problem.units
    values = np.zeros_like(problem.u.x.array)
    values.reshape(-1, V.dofmap.index_map_bs)[nodes] = nodal
    reaction = dolfinx.fem.Function(V, name="reaction")
    reaction.x.array[:] = values * units.force
    reaction.x.scatter_forward()
    traction = _project(problem, names, on, values)
    traction.x.array[:] *= units.stress
    points, forces = _whole(problem, nodes, nodal)
    total = np.zeros(3)
    total[-1] = forces[:, -1].sum()
    if V.mesh.geometry.dim == 3:
        total[:2] = forces[:, :2].sum(axis=0)
    centre = np.asarray(problem.geometry.cell_centre, dtype=float) * units.length
    return SurfaceForces(reaction, traction, points, forces, total, centre, "+".join(names))


def _rings(points):
    """Whether ``points`` (n, 2) are the rings (r, z) of an axisymmetric
    model (n, 2) rather than 3D points (n, 3)."""
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"points must be (n, 3), or (n, 2) rings (r, z); got shape {points.shape}")
    return points.shape[1] == 2


def force_epicentre(points, forces) -> np.ndarray:
    """The force epicentre c as saenopy computes it (``Solver.getCenter(mode=
    "force")`` in rgerum/saenopy, saenopy/solver.py): the point that
    minimises Σ_k |f_k × (c − x_k)|², the squared distances to the forces'
    lines of action weighted by |f_k|², i.e. the solution of

        Σ_k (|f_k|² I − f_k ⊗ f_k) c = Σ_k (|f_k|² x_k − (f_k · x_k) f_k)

    (least squares if the forces are all parallel).  For rings (r, z) the
    epicentre lies on the axis, c = (0, c_z), each ring counting as one
    force: c_z = Σ F_r (F_r z − F_z r) / Σ F_r²."""
    x, f = np.asarray(points, dtype=float), np.asarray(forces, dtype=float)
    if _rings(x):
        w = f[:, 0] @ f[:, 0]
        cz = (f[:, 0] @ (f[:, 0] * x[:, 1] - f[:, 1] * x[:, 0])) / w if w > 0 else 0.0
        return np.array([0.0, cz])
    ff = np.einsum("ki,ki->k", f, f)
    A = ff.sum() * np.eye(3) - f.T @ f
    B = ff @ x - np.einsum("ki,ki->k", f, x) @ f
    return np.linalg.lstsq(A, B, rcond=None)[0]


def contractility(points, forces, epicentre=None) -> float:
    """The contractility as saenopy defines it (``Solver.getContractility``,
    rgerum/saenopy, saenopy/solver.py): the sum over the nodes of the force
    components towards the force epicentre c (:func:`force_epicentre`
    unless given), Σ_k f_k · (c − x_k) / |c − x_k|, with f the force the cell
    exerts on the gel (saenopy's nodal forces are the gel's on the cell,
    and it sums them along x_k − c: the same number).  Positive for a
    contracting cell.  For rings (r, z) each ring's sum in closed form:
    (−F_r r + F_z (c_z − z)) / √(r² + (c_z − z)²).  A node at the epicentre
    has no direction and is left out."""
    x, f = np.asarray(points, dtype=float), np.asarray(forces, dtype=float)
    c = force_epicentre(x, f) if epicentre is None else np.asarray(epicentre, dtype=float)
    d = c - x  # rings: from (r, z) to the axis point (0, c_z), −r e_r + (c_z − z) e_z
    length = np.linalg.norm(d, axis=1)
    keep = length > 0
    return float(np.einsum("ki,ki->k", f[keep], d[keep]) @ (1.0 / length[keep]))


def force_dipole(points, forces) -> tuple[np.ndarray, np.ndarray]:
    """The force dipole, the first moment M = Σ_k x_k ⊗ f_k (3, 3) about the
    origin of ``points``, and the eigenvalues (ascending) of its symmetric
    part (M itself is symmetric when the moment Σ x × f vanishes); trace
    M = Σ x · f (negative for a contracting cell).  For rings (r, z), a ring's
    x ⊗ f summed round it is diag(r F_r / 2, r F_r / 2, z F_z)."""
    x, f = np.asarray(points, dtype=float), np.asarray(forces, dtype=float)
    if _rings(x):
        radial = 0.5 * x[:, 0] @ f[:, 0]
        M = np.diag([radial, radial, x[:, 1] @ f[:, 1]])
    else:
        M = x.T @ f
    return M, np.linalg.eigvalsh(0.5 * (M + M.T))


