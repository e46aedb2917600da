"""Finite-element assembly of the energy forms, serially and under MPI: a
homogeneous deformation gives Π = W(F)|Ω| and no interior residual (the
stress is uniform, so only the boundary dofs carry forces), P1 and P2 (edge
dofs included).  Measured, serially and on two ranks: energy within 3e-16 …
1.8e-14 of W(F)|Ω| (tolerance 5e-14), interior residual 3e-16 … 1.3e-13 of
the largest boundary force (tolerance 4e-13): round-off."""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from fibrousx import pointwise
from fibrousx.materials import FibrousWang, NeoHookean

pytestmark = pytest.mark.mpi

F0 = np.array([[1.15, 0.05, 0.0], [0.02, 0.97, 0.01], [0.0, 0.03, 1.04]])


@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("material", [NeoHookean(E_b=2.0, nu=0.3),
                                      FibrousWang(E_b=2.0, nu=0.3, chi=50.0, lambda_c=1.02, m=30.0)],
                         ids=["NeoHookean", "FibrousWang"])
def test_homogeneous_deformation(material, degree):
    import dolfinx
    import dolfinx.fem.petsc

    from fibrousx import compat
    from fibrousx.forms import hyperelastic_forms
    from fibrousx.stress import with_constants

    comm = MPI.COMM_WORLD
    mesh = dolfinx.mesh.create_unit_cube(comm, 3, 3, 3)
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", degree, (3,)))
    u = dolfinx.fem.Function(V)
    u.interpolate(lambda x: (F0 - np.eye(3)) @ x)
    sym, _ = with_constants(material, mesh)
    energy, residual, _ = hyperelastic_forms(sym, u)
    total = comm.allreduce(dolfinx.fem.assemble_scalar(compat.form(energy)), op=MPI.SUM)
    exact = float(pointwise.strain_energy(material, F0))
    print(f"energy {abs(total / exact - 1):.1e} off W(F)|Ω|", end="; ")
    assert total == pytest.approx(exact, rel=5e-14)

    b = dolfinx.fem.petsc.assemble_vector(compat.form(residual))
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    fdim = mesh.topology.dim - 1
    mesh.topology.create_connectivity(fdim, fdim + 1)
    bdofs = dolfinx.fem.locate_dofs_topological(V, fdim, dolfinx.mesh.exterior_facet_indices(mesh.topology))
    owned = V.dofmap.index_map.size_local
    interior = np.setdiff1d(np.arange(owned), bdofs[bdofs < owned])  # every dof whose basis vanishes on ∂Ω
    worst = comm.allreduce(np.abs(b.array.reshape(-1, 3)[interior]).max(initial=0.0), op=MPI.MAX)
    largest = comm.allreduce(np.abs(b.array).max(initial=0.0), op=MPI.MAX)
    print(f"interior residual {worst / largest:.1e} of the boundary's")
    assert comm.allreduce(len(interior), op=MPI.SUM) > 0
    assert worst < 4e-13 * largest
    b.destroy()
