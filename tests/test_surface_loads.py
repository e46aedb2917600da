"""Loads on the cell surface: the contraction along the cell's principal
axes (moments of the cavity by the divergence theorem), a displacement
field given at points, a traction field and a pressure (dead loads), and
their case-file checks."""

import numpy as np
import pytest
from mpi4py import MPI
from scipy.spatial.transform import Rotation

from fibrousx.case import Case, CaseError

LU = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
ELASTIC = {"type": "LinearElastic", "E_b": 1.0, "nu": 0.3}
SPHEROID = dict(a=0.8, b=1.5, L=4.0, growth=0.5, h_max=2.0)
FIXED = {n: "fixed" for n in ("outer_x", "outer_y", "outer_z")}


def _spheroid_moments(a, b):
    """Volume and central second moments diag(a², a², b²) V/5 of a spheroid."""
    V = 4 / 3 * np.pi * a * a * b
    return V, V / 5 * np.diag([a * a, a * a, b * b])


@pytest.mark.parametrize("kind, volume_error, moment_error", [
    ("FullBoxCell", 2.2e-4, 7.1e-4),   # measured (order 2, h_cell = 0.3): 2.15e-4, 7.05e-4
    ("OctantCell", 1.8e-4, 6.9e-4),    # measured: 1.75e-4, 6.83e-4 (the octant completed by reflection)
])
def test_cell_shape_closed_form(kind, volume_error, moment_error):
    """V, centroid and second moments of a spheroid from its meshed surface
    against the closed forms, within the quadratic surface's error
    (tolerances 3x the measured)."""
    from fibrousx import meshing
    from fibrousx.cell_shape import cell_shape
    from fibrousx.geometry import GEOMETRIES

    a, b = SPHEROID["a"], SPHEROID["b"]
    shape = cell_shape(meshing.mesh(GEOMETRIES[kind](**SPHEROID, h_cell=0.3, order=2)))
    V, M = _spheroid_moments(a, b)
    assert abs(shape.volume / V - 1) < 3 * volume_error
    assert np.abs(shape.centroid).max() < 3 * 1.4e-5 * b  # measured 1.4e-5 (full box), 0 (octant: by symmetry)
    assert np.abs(shape.second_moment - M).max() / M.max() < 3 * moment_error
    moments, axes = shape.principal
    assert abs(axes[2, 0]) == pytest.approx(1, abs=3 * 6e-11)  # the long axis is z; measured 1 − |e1·z| 6e-11
    assert shape.inertia[2, 2] == pytest.approx(M[0, 0] + M[1, 1], rel=3 * moment_error)


def _problem(load, *, rotation=None, monkeypatch=None, boundaries=FIXED, degree=1, **geometry):
    """A solved linear-elastic FullBoxCell problem (its mesh rotated by ``rotation``)."""
    from fibrousx import meshing
    from fibrousx import problem as problem_module
    from fibrousx.geometry import FullBoxCell
    from fibrousx.materials import LinearElastic
    from fibrousx.problem import CellProblem

    if rotation is not None:
        build = meshing.mesh

        def rotated(geometry, comm):
            mesh = build(geometry, comm)
            mesh.mesh.geometry.x[:] = mesh.mesh.geometry.x @ rotation.T
            return mesh
        monkeypatch.setattr(problem_module.meshing, "mesh", rotated)
    p = CellProblem(FullBoxCell(**{**SPHEROID, "h_cell": 0.3, **geometry}), LinearElastic(E_b=1.0, nu=0.3), load,
                    degree=degree, boundaries=boundaries, petsc_options=LU)
    p.solve()
    return p


def test_rotated_spheroid_principal_contraction(monkeypatch):
    """A spheroid whose long axis is Q e_z (the mesh rotated by Q, outer
    faces fixed): the principal contraction finds the axis, and its solution
    is the unrotated one rotated, u'(Qx) = Q u(x), node by node."""
    from fibrousx.loading import Contraction, PrincipalContraction

    Q = Rotation.from_euler("xyz", [0.4, -0.7, 1.1]).as_matrix()
    contraction = Contraction(0.1, 0.3)
    along_z = _problem(contraction)
    principal = _problem(PrincipalContraction.prolate(contraction))
    rotated = _problem(PrincipalContraction.prolate(contraction), rotation=Q, monkeypatch=monkeypatch)
    u0, u1, u2 = (p.u.x.array.reshape(-1, 3) for p in (along_z, principal, rotated))
    scale = np.abs(u0).max()
    # the rotated problem is the same discrete problem: measured 7.3e-16 (LU), tolerance 1e-12 (round-off)
    assert np.abs(u2 - u1 @ Q.T).max() / scale < 1e-12
    # the principal frame differs from (0, z) by the mesh's centroid (8e-4) and axis (3.6e-4) errors:
    # measured 6.9e-4, tolerance 2e-3
    assert np.abs(u1 - u0).max() / scale < 2e-3
    shape = rotated.load_report["cell_shape"]
    axis = np.array(shape["principal_axes"][0])
    assert 1 - abs(axis @ Q[:, 2]) < 3e-7  # measured 9.0e-8
    reference = principal.load_report["cell_shape"]
    assert np.allclose(shape["centroid"], Q @ reference["centroid"], atol=1e-12)
    assert np.allclose(shape["inertia"], Q @ np.array(reference["inertia"]) @ Q.T, atol=1e-12)


def test_degenerate_axes_refused_or_isotropic():
    """A sphere's principal axes are degenerate: a prolate contraction
    without an axis is refused in one sentence; an isotropic one, or one
    with a given axis, is the contraction along that axis."""
    from fibrousx.loading import Contraction, LoadingError, PrincipalContraction

    sphere = dict(a=1.0, b=1.0)
    with pytest.raises(LoadingError, match=r"principal axes 1 and 2 are degenerate.*axis = \[x, y, z\]"):
        _problem(PrincipalContraction.prolate(Contraction(0.1, 0.3)), **sphere)
    given = _problem(PrincipalContraction.prolate(Contraction(0.1, 0.3), axis=(0, 0, 2)), **sphere)
    along_z = _problem(Contraction(0.1, 0.3), **sphere)
    scale = np.abs(along_z.u.x.array).max()
    # same frame but the mesh's centroid (measured offset 6.9e-4 of the solution), tolerance 2e-3
    assert np.abs(given.u.x.array - along_z.u.x.array).max() / scale < 2e-3
    isotropic = _problem(PrincipalContraction.prolate(Contraction(0.2, 0.2)), **sphere)
    assert isotropic.load_report["strain_tensor"] == pytest.approx(0.2 * np.eye(3), abs=1e-15)
    with pytest.raises(LoadingError, match=r"principal axes 2 and 3 are degenerate"):  # the spheroid's a = a
        _problem(PrincipalContraction((0.3, 0.1, 0.2)))


def _write_points(path, points, values, names=("ux", "uy", "uz"), comment="# unit = case"):
    rows = "\n".join(",".join(f"{v:.17g}" for v in row) for row in np.hstack([points, values]))
    path.write_text(f"{comment}\nx,y,z,{','.join(names)}\n{rows}\n")
    return path


def _spheroid_points(rng, n, a, b, jitter=0.0, octant=False):
    """n points on the spheroid (x/a)² + (y/a)² + (z/b)² = 1, moved along the
    radius by up to ± ``jitter``."""
    d = rng.normal(size=(n, 3))
    if octant:
        d = np.abs(d)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = d * [a, a, b]
    return p * (1 + jitter * rng.uniform(-1, 1, (n, 1)))


def test_surface_displacement_reproduces_contraction(tmp_path, rng):
    """Today's contraction given at 300 scattered points near the surface
    (±0.1 h_cell off it) is the contraction: the linear polynomial of the RBF
    reproduces an affine field, so the solutions agree to round-off.  A
    non-affine field is interpolated onto the surface within its measured
    interpolation error."""
    from fibrousx.loading import Contraction
    from fibrousx.surface_loads import SurfaceDisplacement, surface_nodes

    a, b, R = SPHEROID["a"], SPHEROID["b"], SPHEROID["a"] ** (2 / 3) * SPHEROID["b"] ** (1 / 3)
    contraction = Contraction(0.1, 0.3)
    points = _spheroid_points(rng, 300, a, b, jitter=0.03)
    affine = np.array(contraction.displacement(points.T, (0.0, 0.0, 0.0))).T
    given = _problem(SurfaceDisplacement(str(_write_points(tmp_path / "u.csv", points, affine))))
    along_z = _problem(contraction)
    scale = np.abs(along_z.u.x.array).max()
    # measured 4.9e-16 (LU), tolerance 1e-12 (round-off of the RBF solve)
    assert np.abs(given.u.x.array - along_z.u.x.array).max() / scale < 1e-12
    assert given.load_report["points"] == 300

    def smooth(x):  # a non-affine field, u ~ 0.1 R
        return 0.1 * np.column_stack([np.sin(x[:, 1]), np.cos(x[:, 2]) * x[:, 0], x[:, 0] * x[:, 1]])

    errors = []
    for n in (100, 400):
        file = _write_points(tmp_path / f"s{n}.csv", (p := _spheroid_points(rng, n, a, b)), smooth(p))
        values, _ = SurfaceDisplacement(str(file)).interface_displacement(given)
        nodes = surface_nodes(given.V, given.mesh)
        errors.append(np.abs(values(nodes.T).T - smooth(nodes * R) / R).max() / (0.1 / R))
    # measured (largest error at the surface nodes, of the field's size 0.1 R): 100 points 1.74e-2,
    # 400 points 6.3e-3 (random points: the largest gap sets it); tolerances 3x and a ratio > 2.75 / 1.5
    assert errors[1] < 3 * 6.3e-3 and errors[0] / errors[1] > 2.75 / 1.5


def test_point_files_refused(tmp_path, rng):
    """Far points with their count, bad rows with their line numbers, too
    few points, a wrong header and a unit the case does not have: each one
    sentence (the first after meshing, the others before)."""
    from fibrousx.loading import LoadingError
    from fibrousx.surface_loads import SurfaceDisplacement

    base = {"schema": 2, "geometry": {"type": "FullBoxCell", **SPHEROID, "h_cell": 0.3}, "material": ELASTIC}
    points = _spheroid_points(rng, 50, SPHEROID["a"], SPHEROID["b"])
    values = np.zeros_like(points)

    def case(text, **extra):
        (tmp_path / "u.csv").write_text(text)
        return Case.from_dict({**base, "loading": {"type": "surface_displacement", "file": "u.csv", **extra}},
                              base=tmp_path)

    good = _write_points(tmp_path / "u.csv", points, values).read_text()
    assert case(good).contraction.unit == "case"
    lines = good.splitlines()
    lines[4], lines[9] = "1.0,nan,0,0,0,0", "1.0,2.0,0,0,0"
    with pytest.raises(CaseError, match=r"u\.csv: 2 rows \(lines 5, 10\) are not 6 finite numbers"):
        case("\n".join(lines))
    with pytest.raises(CaseError, match="u.csv: 5 points; at least 10 are needed"):
        case("\n".join(good.splitlines()[:7]))
    with pytest.raises(CaseError, match="the header must name the columns x, y, z, ux, uy, uz"):
        case(good.replace("ux,uy,uz", "tx,ty,tz"))
    with pytest.raises(CaseError, match="must be one of 'case', 'R'"):
        case(good.replace("# unit = case", "# unit = um"))
    with pytest.raises(CaseError, match="unit = 'R' contradicts the file's # unit = 'case'"):
        case(good, unit="R")
    far = points.copy()
    far[:7] *= 3  # 7 points at 1.6–4.5 from the surface, beyond 3 h_cell = 0.9
    with pytest.raises(LoadingError, match=r"7 of 50 points are farther than max_distance = 0\.9"):
        _problem(SurfaceDisplacement(str(_write_points(tmp_path / "far.csv", far, values))))


def _lame(E, nu, p, a, b):
    """u_r(a) of a thick sphere a ≤ r ≤ b, pressure p inside, u(b) = 0:
    u = A r + B/r², σ_rr(a) = −p, A = −B/b³ (linear elasticity)."""
    mu, lam = E / (2 * (1 + nu)), E * nu / ((1 + nu) * (1 - 2 * nu))
    B = p / (4 * mu / a**3 + (3 * lam + 2 * mu) / b**3)
    return B * (1 / a**2 - a / b**3)


def test_pressure_matches_lame_thick_sphere():
    """Internal pressure on a spherical cavity (R = 1) in a sphere of radius
    4 fixed outside, linear elastic, axisymmetric P2: u_r at the cavity
    against Lamé's closed form, converging at the measured rate; the
    Jacobian of the dead load is symmetric to round-off (neo-Hookean, at the
    loaded state)."""
    from fibrousx.geometry import AxisymmetricCell
    from fibrousx.materials import LinearElastic, NeoHookean
    from fibrousx.problem import CellProblem
    from fibrousx.surface_loads import Pressure

    p, exact = 0.01, _lame(1.0, 0.3, 0.01, 1.0, 4.0)
    assert exact == pytest.approx(0.00624)  # p a/(4μ) = 0.0065 in an infinite medium
    errors = []
    for h in (0.1, 0.05):
        pr = CellProblem(AxisymmetricCell(a=1.0, b=1.0, L=4.0, outer="sphere", h_cell=h, growth=0.3, h_max=1.0,
                                          order=2), LinearElastic(E_b=1.0, nu=0.3), Pressure(p), degree=2)
        pr.solve()
        x, u = pr.V.tabulate_dof_coordinates()[:, :2], pr.u.x.array.reshape(-1, 2)
        r = np.linalg.norm(x, axis=1)
        on = np.abs(r - 1) < 1e-9
        errors.append(np.abs(np.einsum("ij,ij->i", u[on], x[on]) / exact - 1).max())
    # measured: 4.2e-4 (h = 0.1), 1.05e-4 (h = 0.05), order 2.0
    assert errors[1] < 3 * 1.05e-4
    assert np.log2(errors[0] / errors[1]) > 1.8
    pr = CellProblem(AxisymmetricCell(a=1.0, b=1.0, L=4.0, outer="sphere", h_cell=0.2, growth=0.3, h_max=1.0),
                     NeoHookean(E_b=1.0, nu=0.3), Pressure(0.2), degree=2)
    pr.solve()
    A = pr.solver.A
    asym = A.copy()
    asym.transpose()
    asym.axpy(-1.0, A)
    assert asym.norm() / A.norm() < 1e-15  # measured 1.05e-16 (round-off)


def test_traction_field_is_the_pressure(tmp_path, rng):
    """The radial traction t = p x/|x| given at points on a spherical cavity
    (an octant of a sphere, fixed outside) is the pressure p: the solutions
    agree within the interpolation of t onto the surface."""
    from fibrousx.geometry import OctantCell
    from fibrousx.materials import LinearElastic
    from fibrousx.problem import CellProblem
    from fibrousx.surface_loads import Pressure, SurfaceTraction

    points = _spheroid_points(rng, 200, 1.0, 1.0, octant=True)
    file = _write_points(tmp_path / "t.csv", points, 0.01 * points, names=("tx", "ty", "tz"))
    geometry = OctantCell(a=1.0, b=1.0, L=4.0, outer="sphere", h_cell=0.4, growth=0.3, h_max=1.0, order=2)
    u = []
    for load in (Pressure(0.01), SurfaceTraction(str(file))):
        pr = CellProblem(geometry, LinearElastic(E_b=1.0, nu=0.3), load, degree=2, petsc_options=LU)
        pr.solve()
        u.append(pr.u.x.array.copy())
    # measured 6.5e-4 (t interpolated at the P2 nodes, against the exact facet normal), tolerance 2e-3
    assert np.abs(u[1] - u[0]).max() / np.abs(u[0]).max() < 2e-3


@pytest.mark.mpi
def test_surface_displacement_and_moments_in_parallel(tmp_path, rng):
    """On any number of ranks: the octant's cell moments (reduced over the
    ranks) against the closed form, and affine data at points on the
    octant's surface (the surface nodes gathered from every rank): the
    interface moves as the contraction at every rank's surface nodes, and
    the solution's norm ∫ u·u dV is the contraction's (the two problems are
    partitioned independently, so nodes are not compared)."""
    import dolfinx.fem
    import ufl

    from fibrousx import meshing
    from fibrousx.cell_shape import cell_shape
    from fibrousx.geometry import OctantCell
    from fibrousx.loading import Contraction
    from fibrousx.materials import LinearElastic
    from fibrousx.problem import CellProblem
    from fibrousx.surface_loads import SurfaceDisplacement

    comm = MPI.COMM_WORLD
    a, b = SPHEROID["a"], SPHEROID["b"]
    geometry = OctantCell(**SPHEROID, h_cell=0.3, order=2)
    shape = cell_shape(meshing.mesh(geometry, comm))
    V, M = _spheroid_moments(a, b)
    assert abs(shape.volume / V - 1) < 3 * 1.75e-4  # as serially (measured 1.75e-4)
    contraction = Contraction(0.1, 0.3)
    points = comm.bcast(_spheroid_points(rng, 200, a, b, octant=True) if comm.rank == 0 else None)
    file = comm.bcast(str(_write_points(tmp_path / "u.csv", points, np.array(
        contraction.displacement(points.T, (0, 0, 0))).T)) if comm.rank == 0 else None)
    norms = []
    for load in (contraction, SurfaceDisplacement(file)):
        pr = CellProblem(geometry, LinearElastic(E_b=1.0, nu=0.3), load, degree=2, comm=comm,
                         petsc_options={"ksp_rtol": 1e-12})  # CG + GAMG, to below the 1e-8 residual check
        pr.solve()
        norms.append(comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(ufl.dot(pr.u, pr.u) * ufl.dx)),
                                    op=MPI.SUM))
    dofs = dolfinx.fem.locate_dofs_topological(pr.V, 2, pr.mesh.facets("cell"))
    x = pr.V.tabulate_dof_coordinates()[dofs]
    given = pr.u.x.array.reshape(-1, 3)[dofs]
    error = comm.allreduce(np.abs(given - np.array(contraction.displacement(x.T, (0, 0, 0))).T).max(initial=0),
                           op=MPI.MAX)
    assert error < 1e-12 * 0.3 * b  # measured 4.6e-16 on 1 and 2 ranks (round-off of the RBF)
    # measured 4.4e-16 (1 rank), 1.1e-15 (2 ranks); tolerance 1e-10, 100 x the CG tolerance 1e-12
    assert norms[1] == pytest.approx(norms[0], rel=1e-10)


BASE = {"schema": 2, "geometry": {"type": "FullBoxCell", **SPHEROID, "h_cell": 0.3}, "material": ELASTIC}


@pytest.mark.parametrize("change, fragment", [
    ({"loading": {"axes": "long", "strain": 0.1}}, r"\[loading\] axes = 'long': must be one of 'z', 'principal'"),
    ({"loading": {"strain": 0.1, "axis": [1, 0, 0]}}, r"\[loading\] axis: needs axes = 'principal'"),
    ({"loading": {"axes": "principal", "epsilons": [0.1, 0.2]}}, r"epsilons = \[0\.1, 0\.2\]: must be a list of three"),
    ({"loading": {"axes": "principal", "epsilons": [0.1, 0.2, 1.0]}}, r"epsilons = 1\.0: must be a finite number < 1"),
    ({"loading": {"axes": "principal", "epsilons": [0.3, 0.1, 0.2], "axis": [0, 0, 1]}},
     r"a given axis takes epsilon_a, epsilon_b"),
    ({"loading": {"axes": "principal", "strain": 0.1, "axis": [0, 0, 0]}}, r"must be a nonzero vector"),
    ({"geometry": {"type": "AxisymmetricCell", "h_cell": 0.3}, "loading": {"axes": "principal", "strain": 0.1}},
     r"applies to 3D geometries, not to AxisymmetricCell"),
    ({"geometry": {"type": "OctantCell", "h_cell": 0.3}, "loading": {"axes": "principal", "strain": 0.1,
                                                                       "axis": [1, 1, 0]}},
     r"OctantCell has the symmetry plane x = 0"),
    ({"geometry": {"type": "Substrate"}, "loading": {"type": "pressure", "value": 1.0}},
     r"applies to a cell in a matrix, not to Substrate"),
    ({"loading": {"type": "pressure", "value": 1.0}, "boundaries": {"outer_x": "free", "outer_y": "free",
                                                                    "outer_z": "free"}},
     r"every boundary of FullBoxCell is free, so nothing holds the gel"),
    ({"loading": {"type": "pressure", "value": float("nan")}}, r"Pressure: value = nan: must be a finite number"),
    ({"loading": {"type": "pressure", "value": 0.0}}, r"pressure value = 0: a zero load leaves the gel at rest"),
    ({"loading": {"type": "pressure", "file": "p.csv"}}, r"unknown key 'file' for type = 'pressure'; allowed: value"),
    ({"loading": {"type": "load"}}, r"type = 'load': choose one of contraction, surface_displacement"),
    ({"loading": {"type": "traction", "file": "missing.csv"}}, r"missing\.csv: no such file"),
])
def test_loading_keys_refused_before_meshing(change, fragment):
    """Each bad [loading] key is one sentence naming it, from the case alone
    (no mesh is made)."""
    with pytest.raises(CaseError, match=fragment):
        Case.from_dict({**BASE, **change})


def test_point_file_relative_to_case_and_study(tmp_path, rng):
    """A point file is found relative to the case file (and a study's), not
    to the working directory."""
    from fibrousx import sweep

    folder = tmp_path / "cases"
    folder.mkdir()
    points = _spheroid_points(rng, 20, SPHEROID["a"], SPHEROID["b"])
    _write_points(folder / "u.csv", points, np.zeros_like(points))
    geometry = "\n".join(f"{k} = {v}" for k, v in {**SPHEROID, "h_cell": 0.3}.items())
    text = (f'schema = 2\n[geometry]\ntype = "FullBoxCell"\n{geometry}\n[material]\ntype = "LinearElastic"\n'
            'E_b = 1.0\nnu = 0.3\n[loading]\ntype = "surface_displacement"\nfile = "u.csv"\n')
    (folder / "case.toml").write_text(text)
    case = Case.load(folder / "case.toml")
    assert case.contraction.file == str((folder / "u.csv").resolve())
    assert case.parameters()["contraction"]["points"] == 20
    study = text.replace("[geometry]", "[base.geometry]").replace("[material]", "[base.material]").replace(
        "[loading]", "[base.loading]").replace(
        "schema = 2\n", '[grid]\n"loading.smoothing" = [0.0, 0.1]\n[base]\nschema = 2\n')
    (folder / "study.toml").write_text(study)
    cases = sweep.expand(sweep.load(folder / "study.toml"))
    assert [d["loading"]["file"] for _, _, d in cases] == [str((folder / "u.csv").resolve())] * 2
