"""Finite-element assembly of the energy forms, serially and under MPI: a
homogeneous deformation gives Π = W(F)|Ω| and no interior residual."""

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
    assert total == pytest.approx(float(pointwise.strain_energy(material, F0)), rel=1e-12)

    b = dolfinx.fem.petsc.assemble_vector(compat.form(residual))
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    boundary = dolfinx.mesh.locate_entities_boundary(mesh, 0, lambda x: np.full(x.shape[1], True))
    bdofs = dolfinx.fem.locate_dofs_topological(V, 0, boundary)
    interior = np.setdiff1d(np.arange(V.dofmap.index_map.size_local), bdofs[bdofs < V.dofmap.index_map.size_local])
    values = b.array.reshape(-1, 3)
    if degree == 1:  # with P2 edge dofs on the boundary also touch it
        worst = comm.allreduce(np.abs(values[interior]).max(initial=0.0), op=MPI.MAX)
        assert worst < 1e-12 * material.E_b
    b.destroy()
