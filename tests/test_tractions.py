"""Cell-surface forces (fibrousx.tractions): equilibrium of the reactions
(3D box; axisymmetric substrate), the Lamé sphere in closed form, the ring
formulas of the axisymmetric model against 3D rings of points, and the same
numbers on two ranks."""

import math

import numpy as np
import pytest
from mpi4py import MPI

E, NU, U0 = 1.0, 0.3, 0.01
PETSC_LU = {"ksp_type": "preonly", "pc_type": "lu"}


def problem(geometry, comm=MPI.COMM_WORLD, degree=2, boundaries=None):
    from fibrousx.case import Case
    from fibrousx.problem import CellProblem

    d = {"geometry": geometry, "material": {"type": "LinearElastic", "E_b": E, "nu": NU},
         "loading": {"strain": U0}, "solver": {"degree": degree, "petsc": PETSC_LU}}
    if boundaries:
        d["boundaries"] = boundaries
    case = Case.from_dict(d)
    return CellProblem(case.geometry, case.material, case.contraction, degree=case.degree,
                       boundaries=case.boundaries, comm=comm, petsc_options=case.petsc_options)


def lame_sigma_rr(R, L):
    """σ_rr at the cavity r = R of the shell R < r < L, u(R) = −U0 R, u(L) = 0
    (u = A r + B / r²): the gel's radial stress, the traction the cell pulls
    with (→ 4 μ U0 as L → ∞)."""
    mu, lam = E / (2 * (1 + NU)), E * NU / ((1 + NU) * (1 - 2 * NU))
    B = -U0 * R**3 / (1 - R**3 / L**3)
    return -B * ((3 * lam + 2 * mu) / L**3 + 4 * mu / R**3)


def sphere_axisymmetric(comm=MPI.COMM_WORLD):
    return problem({"type": "AxisymmetricCell", "R": 1.0, "alpha": 0.0, "L": 5.0, "outer": "sphere",
                    "h_cell": 0.1, "growth": 0.3, "h_max": 0.5}, comm)


def radial_traction(p, sf):
    """t · e_ρ at the boundary's nodes."""
    x = p.V.tabulate_dof_coordinates()[:, : p.mesh.mesh.geometry.dim]
    t = sf.traction.x.array.reshape(len(x), -1)
    on = np.linalg.norm(t, axis=1) > 0
    e = x[on] / np.linalg.norm(x[on], axis=1)[:, None]
    return np.einsum("ki,ki->k", t[on], e)


def test_reactions_balance_the_outer_boundary():
    """A cell that contracts and moves by a translation in a clamped box:
    its net force on the gel is not zero, and the outer boundary's
    reactions are equal and opposite in total (all three components)."""
    from fibrousx.tractions import surface_forces

    p = problem({"type": "FullBoxCell", "R": 1.0, "alpha": 0.0, "L": 3.0, "h_cell": 0.3, "growth": 0.4,
                 "h_max": 1.0}, degree=1, boundaries={k: "fixed" for k in ("outer_x", "outer_y", "outer_z")})
    shift = np.array([0.003, -0.002, 0.005])
    p.interface_data[0].interpolate(lambda x: -U0 * x + shift[:, None])
    assert p.solver.solve().converged
    cell = surface_forces(p).total
    outer = surface_forces(p, ("outer_x", "outer_y", "outer_z")).total
    assert np.linalg.norm(cell) > 0.05  # measured 0.0715: the gel is pulled along the shift
    mismatch = np.linalg.norm(cell + outer) / np.linalg.norm(cell)
    assert mismatch < 3e-14, mismatch  # measured 1.2e-14 (round-off), tolerance 3e-14
    p.solver.destroy()


def test_lame_sphere_axisymmetric():
    """Sphere R = 1 in the fixed sphere L = 5, linear gel, u(R) = −U0 R:
    contractility = 4πR² σ_rr (the forces are radial), the traction is
    −σ_rr e_r node by node, the net force vanishes on the unfolded half
    (without the mirror image it would be the half's pull), and the dipole's
    trace is Σ x · f = −R × contractility, the dipole −(R/3) × contractility
    times the identity (Σ x ⊗ f of radial forces over a sphere)."""
    from fibrousx.tractions import contractility, force_dipole, surface_forces

    p = sphere_axisymmetric()
    p.solve()
    sf = surface_forces(p)
    closed = 4 * math.pi * lame_sigma_rr(1.0, 5.0)
    C = contractility(sf.points, sf.forces)
    assert abs(C / closed - 1) < 3e-4, C / closed - 1  # measured 9.7e-5, tolerance 3e-4
    # the net force against the rings spread over 64 points each in 3D (their x, y sums cancel to round-off)
    unfolded = rings_in_3d(sf.points, sf.forces, 64)[1].sum(axis=0)
    assert np.abs(sf.total - unfolded).max() < 2e-14 * C  # measured 5.9e-15 of C, tolerance 2e-14
    r = radial_traction(p, sf) / -lame_sigma_rr(1.0, 5.0)
    assert np.abs(r - 1).max() < 0.03, (r.min(), r.max())  # measured 0.9945-1.0103, tolerance 3 %
    M, eigenvalues = force_dipole(sf.points, sf.forces)
    assert abs(np.trace(M) / -closed - 1) < 3e-4  # measured 9.7e-5 (R = 1)
    assert np.abs(M / (-closed / 3) - np.eye(3)).max() < 4e-4  # measured 1.2e-4 (each entry), tolerance 4e-4
    assert np.ptp(eigenvalues) < 1e-4 * abs(eigenvalues).max()  # isotropic: measured 3.6e-5
    p.solver.destroy()


def test_lame_sphere_octant():
    """The same sphere in the 3D octant (L = 4, P2, h = R/4): unfolded across
    three mirror planes, its contractility, epicentre (the centre) and
    isotropic dipole."""
    from fibrousx.tractions import surface_forces

    p = problem({"type": "OctantCell", "R": 1.0, "alpha": 0.0, "L": 4.0, "outer": "sphere", "h_cell": 0.25,
                 "growth": 0.5, "h_max": 1.0})
    p.solve()
    s = surface_forces(p).summary()
    closed = 4 * math.pi * lame_sigma_rr(1.0, 4.0)
    assert abs(s["contractility"] / closed - 1) < 1e-2  # measured 3.1e-3 at h = R/4, tolerance 1e-2
    assert np.linalg.norm(s["force_epicentre"]) < 1e-12 and np.linalg.norm(s["net_force"]) < 1e-12 * closed
    eig = np.array(s["force_dipole_eigenvalues"])
    assert np.abs(eig / (-closed / 3) - 1).max() < 1e-2  # measured 2.9e-3-3.2e-3, tolerance 1e-2
    p.solver.destroy()


def test_axisymmetric_net_force_is_the_other_boundaries_reaction():
    """A contracting patch on a substrate (no mirror plane across the cell):
    the patch's net force on the gel is along the axis and not zero (the
    held vertical displacement pulls), and the clamped bottom and edge hold
    the gel with the opposite force; the radial ring forces cancel (64
    points per ring in 3D)."""
    from fibrousx.tractions import contractility, surface_forces

    p = problem({"type": "Substrate", "R": 1.0, "H": 2.0, "L": 5.0, "h_cell": 0.1, "growth": 0.3, "h_max": 1.0})
    p.solve()
    cell, held = surface_forces(p), surface_forces(p, ("bottom", "side"))
    C = contractility(cell.points, cell.forces)
    assert cell.total[2] > 0.05 * C  # measured F_z = 0.0049 = 0.13 C
    assert abs(cell.total[2] + held.total[2]) < 1.5e-12 * cell.total[2]  # measured 4.9e-13, tolerance 1.5e-12
    unfolded = rings_in_3d(cell.points, cell.forces, 64)[1].sum(axis=0)
    assert np.abs(unfolded - cell.total).max() < 1e-14 * C  # measured 5e-17 of C (x, y round-off)
    p.solver.destroy()


def rings_in_3d(points, forces, n):
    """n points round each ring (r, z), each with 1/n of its force."""
    theta = 2 * np.pi * np.arange(n) / n
    c, s = np.cos(theta), np.sin(theta)
    x = np.concatenate([np.column_stack([r * c, r * s, np.full(n, z)]) for r, z in points])
    f = np.concatenate([np.column_stack([fr * c, fr * s, np.full(n, fz)]) / n for fr, fz in forces])
    return x, f


def test_ring_formulas_equal_their_3d_rings(rng):
    """Contractility, epicentre and dipole of rings (r, z) equal those of the
    rings sampled by 64 points each (the same count per ring: saenopy's
    |f|²-weighted epicentre then weighs each ring as one force)."""
    from fibrousx.tractions import contractility, force_dipole, force_epicentre

    points = np.column_stack([rng.uniform(0.1, 2, 12), rng.uniform(-1, 2, 12)])
    forces = rng.standard_normal((12, 2))
    x, f = rings_in_3d(points, forces, 64)
    c2, c3 = force_epicentre(points, forces), force_epicentre(x, f)
    assert np.allclose([0.0, c2[0], c2[1]], c3, atol=1e-12)
    assert contractility(points, forces) == pytest.approx(contractility(x, f), rel=1e-12)
    assert np.allclose(force_dipole(points, forces)[0], force_dipole(x, f)[0], atol=1e-13)


def test_epicentre_and_contractility_of_forces_towards_a_point(rng):
    """Forces along the lines to a point c meet there: the epicentre is c and
    the contractility the sum of their sizes (negative if they point away);
    a net force or a moment is not contractility."""
    from fibrousx.tractions import contractility, force_dipole, force_epicentre

    c = np.array([0.3, -0.2, 0.5])
    x = rng.standard_normal((40, 3)) + c
    size = rng.uniform(0.5, 2, 40)
    f = (c - x) / np.linalg.norm(c - x, axis=1)[:, None] * size[:, None]
    assert np.allclose(force_epicentre(x, f), c, atol=1e-12)
    assert contractility(x, f) == pytest.approx(size.sum(), rel=1e-12)
    assert contractility(x, -f) == pytest.approx(-size.sum(), rel=1e-12)
    M, _ = force_dipole(x - c, f)
    assert np.trace(M) == pytest.approx(-(size * np.linalg.norm(x - c, axis=1)).sum(), rel=1e-12)


@pytest.mark.mpi
def test_parallel_equals_serial():
    """The sphere on every rank of the world and alone on one: the same
    contractility, dipole, net force and traction norm (the arrays are
    gathered, so every rank holds the whole surface)."""
    from fibrousx.tractions import surface_forces

    results = []
    for comm in (MPI.COMM_WORLD, MPI.COMM_SELF):
        p = sphere_axisymmetric(comm)
        p.solve()
        sf = surface_forces(p)
        s = sf.summary()
        t = sf.traction.x.array[: p.V.dofmap.index_map.size_local * 2]
        results.append((s["contractility"], np.array(s["force_dipole"]), s["nodes"],
                        math.sqrt(comm.allreduce(t @ t))))
        p.solver.destroy()
    (C1, M1, n1, t1), (C0, M0, n0, t0) = results
    assert n1 == n0
    # measured on 2 ranks: 2.2e-16 (C), 1.3e-15 (M), 2.9e-15 (traction); tolerances 1e-12 (round-off, and the
    # projection's CG to rtol 1e-12)
    assert abs(C1 / C0 - 1) < 1e-12 and np.abs(M1 - M0).max() < 1e-12 * abs(M0).max()
    assert abs(t1 / t0 - 1) < 1e-11


def test_run_records_the_cell_forces(tmp_path):
    """`fibrousx run` of the Lamé sphere in physical units (R = 10 µm,
    E = 2 kPa): results.json holds the contractility in kPa µm² = nN,
    4π R² σ_rr, and the net force and dipole."""
    import json

    from fibrousx.case import Case
    from fibrousx.run import run

    R, E_b = 10.0, 2.0
    case = Case.from_dict({"geometry": {"type": "AxisymmetricCell", "R": R, "alpha": 0.0, "L": 5 * R,
                                        "outer": "sphere", "h_cell": 0.1 * R, "growth": 0.3, "h_max": 0.5 * R},
                           "material": {"type": "LinearElastic", "E_b": E_b, "nu": NU},
                           "loading": {"strain": U0}}, name="lame")
    run(case, tmp_path / "out", fields=False, quiet=True)
    forces = json.loads((tmp_path / "out" / "results.json").read_text())["measures"]["tractions"]
    closed = 4 * math.pi * R**2 * E_b * lame_sigma_rr(1.0, 5.0)  # lame_sigma_rr is in units of E
    assert abs(forces["contractility"] / closed - 1) < 3e-4  # measured 9.7e-5 (the same mesh in units of R)
    assert abs(forces["net_force"][2]) < 1e-12 * closed
    assert np.trace(forces["force_dipole"]) == pytest.approx(-R * closed, rel=3e-4)


def test_a_pressure_is_its_own_reaction():
    """A dead pressure p on the cavity (the interface is free, no Dirichlet
    DOFs there): the nodal forces of the strain energy are the load's, the
    cell pushes, so contractility = −4πR² p, and the traction is p e_r."""
    from fibrousx.geometry import AxisymmetricCell
    from fibrousx.materials import LinearElastic
    from fibrousx.problem import CellProblem
    from fibrousx.surface_loads import Pressure
    from fibrousx.tractions import contractility, surface_forces

    p = 0.01
    pr = CellProblem(AxisymmetricCell(a=1.0, b=1.0, L=4.0, outer="sphere", h_cell=0.1, growth=0.3, h_max=1.0,
                                      order=2), LinearElastic(E_b=1.0, nu=0.3), Pressure(p), degree=2)
    pr.solve()
    sf = surface_forces(pr)
    C = contractility(sf.points, sf.forces)
    r = radial_traction(pr, sf) / p
    assert abs(C / (-4 * math.pi * p) - 1) < 9e-7  # measured −2.9e-7 (the P2 arc's area), tolerance 9e-7
    assert np.abs(r - 1).max() < 2.2e-3  # measured 0.99989-1.00073, tolerance 2.2e-3
    pr.solver.destroy()
