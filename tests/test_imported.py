"""A cell from a surface file (issue 11, §2): the surface's checks and its
volume, centroid and inertia against closed forms; ImportedCell's refusals,
its mesh, and a solve against the analytic FullBoxCell.  The surfaces are
made here with numpy (an icosphere, a box), not from gmsh's analytic meshes."""

import logging
import math
import subprocess
import sys

import meshio
import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from fibrousx.geometry import FullBoxCell, GeometryError, ImportedCell, TriangulatedSurface
from fibrousx.geometry.surfaces import icosphere, protrusion_cell


def box(sides):
    """The box [0, a] × [0, b] × [0, c] as 12 outward triangles."""
    v = np.array(list(np.ndindex(2, 2, 2)), dtype=float) * sides
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return v, np.array([t for q in quads for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))])


def write(path, v, f):
    meshio.write_points_cells(str(path), v, [("triangle", f)])
    return str(path)


ROTATION = Rotation.from_euler("zyx", [30, -50, 70], degrees=True).as_matrix()


def test_box_volume_centroid_inertia_are_exact():
    """A 2 × 3 × 4 box, rotated and translated: V = 24, centroid, second
    moments V/12 diag(a², b², c²) rotated, inertia tr(M) I − M, principal
    axes the rotated z, y, x (longest first), semi-axes √(5/12)·side —
    to rounding (measured ≤ 4e-15 relative; tolerance 1e-12)."""
    sides, t = np.array([2.0, 3.0, 4.0]), np.array([1.0, -2.0, 5.0])
    v, f = box(sides)
    s = TriangulatedSurface(v, f).transformed(1.0, ROTATION, t - ROTATION @ (sides / 2))
    assert s.volume == pytest.approx(24.0, rel=1e-12)
    assert np.allclose(s.centroid, t, rtol=0, atol=1e-12)
    M = ROTATION @ np.diag(24 / 12 * sides**2) @ ROTATION.T
    assert np.allclose(s.second_moments, M, rtol=0, atol=1e-12 * 24 * 16)
    assert np.allclose(s.inertia_tensor, np.trace(M) * np.eye(3) - M, rtol=0, atol=1e-12 * 24 * 16)
    axes, semi = s.principal_axes
    assert np.allclose(np.abs(np.sum(axes * ROTATION.T[::-1], axis=1)), 1.0, atol=1e-12)
    assert np.allclose(semi, np.sqrt(5 / 12) * sides[::-1], rtol=1e-12)
    assert s.equivalent_radius == pytest.approx((3 * 24 / (4 * math.pi)) ** (1 / 3), rel=1e-12)


def test_ellipsoid_moments_against_the_polyhedron_and_the_ellipsoid():
    """An ellipsoid of semi-axes 1, 1.5, 2 triangulated from an icosphere
    (20 480 triangles), rotated and translated: the volume equals the convex
    hull's (qhull, the same polyhedron) to rounding (measured 2e-15), and the
    ellipsoid's 4π/3·abc, centroid and semi-axes within the polyhedral error
    (measured: volume −5.4e-4, semi-axes ≤ 1.8e-4 relative; tolerances
    1.5e-3, 5e-4)."""
    v, f = icosphere(5)
    semi = np.array([1.0, 1.5, 2.0])
    t = np.array([3.0, 0.5, -1.0])
    s = TriangulatedSurface(v * semi, f).transformed(1.0, ROTATION, t)
    hull = ConvexHull(s.vertices)
    assert s.volume == pytest.approx(hull.volume, rel=1e-12)
    V = 4 * math.pi / 3 * semi.prod()
    print(f"volume {s.volume / V - 1:.2e}, semi-axes {np.abs(s.principal_axes[1] / semi[::-1] - 1).max():.2e}")
    assert s.volume == pytest.approx(V, rel=1.5e-3)
    assert np.allclose(s.centroid, t, rtol=0, atol=1e-12)
    axes, lengths = s.principal_axes
    assert np.allclose(lengths, semi[::-1], rtol=5e-4)
    assert np.allclose(np.abs(np.sum(axes * ROTATION.T[::-1], axis=1)), 1.0, atol=1e-8)
    assert len(f) == 20480


def test_an_inverted_surface_is_flipped_with_a_warning(caplog):
    v, f = icosphere(2)
    with caplog.at_level(logging.WARNING, logger="fibrousx"):
        s = TriangulatedSurface(v, f[:, ::-1])
    assert "normals point inwards" in caplog.text and "flipped" in caplog.text
    assert s.volume == pytest.approx(TriangulatedSurface(v, f).volume, rel=1e-14) and s.volume > 0


def _pushed_through(v, f):
    """An icosphere whose vertex at the top is pushed through the bottom:
    closed and consistently oriented, but its triangles cross."""
    v = v.copy()
    top = np.argmax(v[:, 2])
    v[top] = (0.05, 0.03, -1.5)
    return v, f


@pytest.mark.parametrize("change, sentence", [
    (lambda v, f: (v, f[1:]), "is open: 3 edges belong to one triangle only"),
    (lambda v, f: (v, np.vstack([f[:1, ::-1], f[1:]])), "is inconsistently oriented: across 3 edges"),
    (_pushed_through, r"intersects itself: \d+ pairs of triangles cross each other"),
    (lambda v, f: (np.vstack([v, v + 3]), np.vstack([f, f + len(v)])), "has 2 separate closed pieces"),
    (lambda v, f: (v, np.vstack([f, f[:1]])), "is non-manifold: 3 edges are shared by more than two triangles"),
    (lambda v, f: (v, np.vstack([f, [[0, 0, 1]]])), "1 of 321 triangles are degenerate"),
], ids=["open", "inconsistent", "self-intersecting", "two pieces", "non-manifold", "degenerate"])
def test_a_surface_that_cannot_bound_a_cell_is_refused_in_one_sentence(change, sentence):
    v, f = change(*icosphere(2))
    with pytest.raises(GeometryError, match=sentence) as err:
        TriangulatedSurface(v, f)
    assert "\n" not in str(err.value)


def test_files_are_read_in_each_format_or_refused(tmp_path):
    """STL, PLY, OBJ, VTU and gmsh's .msh give the same surface; an unknown
    suffix, unreadable bytes and a file without triangles are one sentence each."""
    v, f = icosphere(2)
    volumes = [TriangulatedSurface.read(write(tmp_path / f"s.{ext}", v, f)).volume
               for ext in ("stl", "ply", "obj", "vtu", "msh")]
    assert np.allclose(volumes, TriangulatedSurface(v, f).volume, rtol=1e-6)  # STL stores float32
    with pytest.raises(GeometryError, match=r"s.xyz: unknown format '.xyz'; give one of .stl, .ply"):
        TriangulatedSurface.read(tmp_path / "s.xyz")
    (tmp_path / "bad.stl").write_bytes(b"\x00\x01garbage" * 7)
    with pytest.raises(GeometryError, match=r"bad.stl: cannot be read as .stl"):
        TriangulatedSurface.read(tmp_path / "bad.stl")
    meshio.write_points_cells(str(tmp_path / "lines.vtu"), v, [("line", f[:, :2])])
    with pytest.raises(GeometryError, match=r"lines.vtu: has no triangles \(cell types: line\)"):
        TriangulatedSurface.read(tmp_path / "lines.vtu")
    with pytest.raises(GeometryError, match="missing.stl: no such file"):
        TriangulatedSurface.read(tmp_path / "missing.stl")


@pytest.fixture
def sphere_stl(tmp_path):
    v, f = icosphere(4)
    return write(tmp_path / "sphere.stl", v, f)


@pytest.mark.parametrize("keys, sentence", [
    ({"gel_size": 1.2}, r"the cell touches the gel: its surface comes within 0.199 of the gel's boundary"),
    ({"gel_size": 0.5}, r"the cell leaves the gel: its surface reaches [0-9.]+ beyond the gel.s boundary"),
    ({"configuration": "contracted"}, "must be the cell's relaxed \\(reference\\) state"),
    ({"gel": "sphere", "dish_distance": 1.0}, "dish_distance needs gel = 'box'"),
    ({"h_cell": 0.6}, "h_cell = 0.6 is too coarse"),
    ({"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}, r"must be a rotation \(orthonormal rows, determinant \+1\)"),
    ({"translation": [1, 2]}, r"translation = \[1, 2\]: must be three finite numbers"),
    ({"surface": None}, "surface: give the file of the cell's closed triangulated surface"),
], ids=["touching", "outside", "contracted", "dish in a ball", "coarse", "reflection", "translation", "no file"])
def test_impossible_imported_cells_are_refused_before_gmsh(sphere_stl, keys, sentence):
    with pytest.raises(GeometryError, match=sentence):
        ImportedCell(**{"surface": sphere_stl, "unit": "R", "h_cell": 0.3, **keys})


def test_a_case_file_validates_without_gmsh_or_dolfinx_and_guards_the_element_count(tmp_path, sphere_stl):
    """The surface is read with meshio and numpy; its path is relative to
    the case file; an absurd h_cell is refused by [solver] max_elements."""
    (tmp_path / "case.toml").write_text(
        'schema = 2\n[geometry]\ntype = "ImportedCell"\nsurface = "sphere.stl"\nunit = "um"\nscale = 5.0\n'
        'h_cell = {h}\ngel_size = 4.0\n[material]\ntype = "NeoHookean"\nE_b = 1.0\nnu = 0.3\n'
        '[loading]\nstrain = 0.1\n[boundaries]\nouter_x_min = "fixed"\n')
    code = """
import sys
for name in ("dolfinx", "gmsh", "petsc4py", "basix"):
    sys.modules[name] = None
from fibrousx.case import Case, CaseError
case = Case.load("case.toml")
print(case.geometry.R, case.geometry.L, case.boundaries)
"""
    text = (tmp_path / "case.toml").read_text()
    (tmp_path / "case.toml").write_text(text.format(h=1.0))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, check=False)
    assert p.returncode == 0, p.stderr
    R, L, _ = p.stdout.split(maxsplit=2)
    assert float(R) == pytest.approx(5 * (0.99784) ** (1 / 3), rel=1e-4) and float(L) == pytest.approx(4 * float(R))
    (tmp_path / "case.toml").write_text(text.format(h=0.002))
    p = subprocess.run([sys.executable, "-m", "fibrousx.cli", "run", "case.toml"], capture_output=True, text=True,
                       check=False, cwd=tmp_path)
    assert p.returncode == 2 and "more than [solver] max_elements = 1000000" in p.stderr, p.stderr


@pytest.mark.parametrize("keys, sentence", [
    ({"gel_size": 1e300}, r"gel_size = 1e\+300: the mesh would have too many elements"),
    ({"surface": "missing.stl"}, r"\[geometry\] surface file missing.stl: no such file"),
    ({"bogus": 1}, r"\[geometry\]: unknown key 'bogus'; allowed: h_cell"),
], ids=["huge gel", "missing file", "unknown key"])
def test_bad_imported_cell_case_keys_are_one_sentence(sphere_stl, keys, sentence):
    """(before: gel_size = 1e300 raised IndexError in the element estimate)"""
    from fibrousx.case import Case, CaseError

    case = {"material": {"type": "NeoHookean", "E_b": 1.0, "nu": 0.3}, "loading": {"strain": 0.1},
            "geometry": {"type": "ImportedCell", "surface": sphere_stl, "unit": "R", "h_cell": 0.3, **keys}}
    with pytest.raises(CaseError, match=sentence):
        Case.from_dict(case)


def test_profile_lines_run_from_the_cell_surface_to_the_gel_along_the_principal_axes(tmp_path):
    """An ellipsoid 1 × 1.5 × 2 rotated by Q in a box of half-width 4R: the
    line along the longest axis starts where that axis leaves the cell (at
    2/R from the centroid, R = 3^(1/3), within the polygonal error: measured
    7.2e-4, tolerance 2e-3) and ends on a face of the box."""
    v, f = icosphere(4)
    TriangulatedSurface(v * [1.0, 1.5, 2.0], f).transformed(1.0, ROTATION).write(tmp_path / "e.stl")
    geo = ImportedCell(surface=str(tmp_path / "e.stl"), unit="R", h_cell=0.3, gel_size=4.0)
    lines = geo.profile_lines()
    assert list(lines) == ["axis_1", "axis_2", "axis_3"]
    start, direction, length = (np.asarray(x) for x in lines["axis_1"])
    c = np.asarray(geo.cell_centre)
    R = 3.0 ** (1 / 3)  # (1·1.5·2)^(1/3)
    print(f"start at {np.linalg.norm(start - c) / (2 / R) - 1:.2e} of 2/R")
    assert abs(np.linalg.norm(start - c) / (2 / R) - 1) < 2e-3
    assert abs(abs(direction @ ROTATION[:, 2]) - 1) < 1e-6
    end = start + length * direction
    assert np.max(np.abs(end - c)) == pytest.approx(4.0, rel=1e-9)


def test_an_edited_surface_file_is_a_new_mesh(tmp_path, sphere_stl):
    from fibrousx import meshing

    before = meshing.parameter_key(ImportedCell(surface=sphere_stl, unit="R", h_cell=0.3))
    v, f = icosphere(3)
    write(sphere_stl, v, f)
    assert meshing.parameter_key(ImportedCell(surface=sphere_stl, unit="R", h_cell=0.3)) != before


def _cell_volume(m, L):
    """The cell's volume from the mesh: the box (2L)³ less the gel's, reduced over ranks."""
    import dolfinx.fem
    import ufl
    from mpi4py import MPI

    gel = m.mesh.comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * ufl.dx(domain=m.mesh))),
                                op=MPI.SUM)
    return (2 * L) ** 3 - gel


@pytest.mark.mpi
def test_a_sphere_stl_in_a_box_meshes_with_named_facets(tmp_path):
    """An icosphere STL (5 120 triangles) in a box of half-width 5R,
    h_cell = 0.3R, P2 geometry: every boundary is found by name, the cell
    surface is remeshed (368 facets, not 5 120) and the enclosed volume is
    4π/3 within the polygonal error (measured −1.1e-4; tolerance 3.5e-4)
    — also on 2 ranks."""
    from mpi4py import MPI

    from fibrousx import meshing

    path = str(tmp_path / "sphere.stl") if MPI.COMM_WORLD.rank == 0 else None
    path = MPI.COMM_WORLD.bcast(path and write(path, *icosphere(4)), root=0)
    geo = ImportedCell(surface=path, unit="R", h_cell=0.3, growth=0.3, h_max=2.0, gel_size=5.0, order=2)
    m = meshing.mesh(geo.nondimensional())
    comm = m.mesh.comm
    count = {b.name: comm.allreduce(len(m.facets(b.name)), op=MPI.SUM) for b in geo.boundaries}
    # facets on a rank boundary are counted on both ranks
    assert 300 < count["cell"] < 450 and all(count[f"outer_{a}_{s}"] > 50 for a in "xyz" for s in ("min", "max"))
    error = _cell_volume(m, 5.0) / (4 * math.pi / 3) - 1
    print(f"cell volume error {error:.2e}, cells {m.statistics()['cells']}")
    assert abs(error) < 3.5e-4


def test_a_ball_gel_and_a_dish_bottom(tmp_path, sphere_stl):
    """A ball gel has one boundary "outer" (fixed); a dish puts the clamped
    "bottom" at dish_distance below the cell's lowest point, in µm here
    (a sphere of R = 5 µm at (10, 20, 30) µm, 2.5 µm above the dish)."""
    from fibrousx import meshing

    ball = ImportedCell(surface=sphere_stl, unit="R", h_cell=0.4, growth=0.4, h_max=2.0, gel="sphere", gel_size=4.0)
    m = meshing.mesh(ball.nondimensional())
    assert {n for n, (d, _) in m.physical_groups.items() if d == 2} == {"cell", "outer"}
    r = np.linalg.norm(m.mesh.geometry.x, axis=1)
    assert r.max() == pytest.approx(4.0, rel=1e-9)
    dish = ImportedCell(surface=sphere_stl, unit="um", scale=5.0, translation=[10, 20, 30], h_cell=2.0,
                        growth=0.4, h_max=10.0, gel_size=4.0, gel_size_unit="R", dish_distance=0.5)
    assert dish.boundary("bottom").default == "fixed" and "outer_z_min" not in [b.name for b in dish.boundaries]
    m = meshing.mesh(dish.nondimensional())
    z = m.mesh.geometry.x[:, 2] * dish.R
    lowest = dish.cell_surface.vertices[:, 2].min()
    assert z.min() == pytest.approx(lowest - 0.5 * dish.R, rel=1e-9)
    assert len(m.facets("bottom")) > 0


def test_an_imported_sphere_contracts_as_the_analytic_full_box_cell(tmp_path, sphere_stl):
    """A neo-Hookean gel, 15 % isotropic contraction, box half-width 4R with
    rollers, h_cell = 0.4R, growth 0.4, h_max 1, P2: the imported icosphere
    and FullBoxCell's OCC sphere give the same displacement at points 1.5R
    to 3.5R from the centre along x, y, z and a diagonal (the meshes differ,
    and so do their discretisation errors: measured 1.09e-2 of the cell's
    displacement u0 = 0.15R, 1–4 % of the local displacement, 7.4e-3 u0 at
    h_cell = 0.25; FullBoxCell's own |u| at 1.5R along x and along y, equal
    by symmetry, differ by 8e-3 u0 at h_cell = 0.25; tolerance 3e-2 u0)."""
    from fibrousx import measures
    from fibrousx.loading import Contraction
    from fibrousx.materials import NeoHookean
    from fibrousx.problem import CellProblem

    sizes = {"h_cell": 0.4, "growth": 0.4, "h_max": 1.0, "order": 2}
    contraction, material = Contraction.isotropic(0.15), NeoHookean(E_b=1.0, nu=0.3)
    directions = np.vstack([np.eye(3), np.ones(3) / math.sqrt(3)])
    points = np.concatenate([np.outer(X, d) for d in directions for X in (1.5, 2.5, 3.5)])
    u = []
    for geo in (ImportedCell(surface=sphere_stl, unit="R", gel_size=4.0, **sizes), FullBoxCell(L=4.0, **sizes)):
        p = CellProblem(geo, material, contraction, degree=2)
        p.solve()
        u.append(measures.point_values(p.u, points))
    diff = np.abs(u[0] - u[1]).max() / 0.15
    print(f"imported vs analytic: {diff:.2e} of u0; |u| at 1.5R {np.linalg.norm(u[1][0]):.4f}")
    assert diff < 3e-2


def test_a_protrusion_cell_meshes_and_its_axes_follow_the_longest_protrusion(tmp_path):
    """The shipped example (a body with three protrusions, 5 120 triangles)
    written as PLY, rotated by Q and translated: the mesh at h_cell = 0.3R
    encloses the file's volume (4π/3 in units of R) within the remeshing
    error (measured −7.8e-4, 3 341 tetrahedra; tolerance 2.5e-3), the longest principal axis is Q applied to the
    file's, and the centroid is the contraction's centre."""
    from fibrousx import meshing

    cell = protrusion_cell()
    cell.write(tmp_path / "cell.ply")
    geo = ImportedCell(surface=str(tmp_path / "cell.ply"), unit="R", rotation=ROTATION.tolist(),
                       translation=[1.0, 2.0, 3.0], h_cell=0.3, growth=0.4, h_max=2.0, gel_size=4.0, order=2)
    axes, _ = geo.principal_axes
    assert abs(axes[0] @ (ROTATION @ cell.principal_axes[0][0])) == pytest.approx(1.0, abs=1e-9)
    assert np.allclose(geo.cell_centre, ROTATION @ cell.centroid / cell.equivalent_radius + [1, 2, 3], atol=1e-12)
    m = meshing.mesh(geo.nondimensional())
    assert len(m.facets("cell")) > 0
    error = _cell_volume(m, 4.0) / (4 * math.pi / 3) - 1
    print(f"protrusion cell volume error {error:.2e}, cells {m.statistics()['cells']}")
    assert abs(error) < 2.5e-3
