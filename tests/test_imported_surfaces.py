"""An imported cell's curved (P2) mesh surface (issue 11 §4): its edge nodes
on the file's surface, rays and profile lines that start on the mesh's own
cell surface, and the aligned region's reach on meshes where DOLFINx's
pull-back used to fail.  Meshing only (no solve): a field with a known
level set stands in for the recovered stretch."""

import types
from pathlib import Path

import dolfinx
import numpy as np
import pytest

from fibrousx import level_sets, measures, meshing
from fibrousx.geometry import ImportedCell
from fibrousx.sampling import locate

EXAMPLES = Path(__file__).resolve().parent.parent / "meshes" / "examples"
#: The three meshes (gel 3R, growth 0.5, h_max 1, P2) on which region_reach raised "Newton method failed
#: to converge for non-affine geometry" before the edge nodes were placed on the file's surface.
FAILED = (("spheroid.stl", 0.35), ("sphere.stl", 0.35), ("sphere.tif", 0.45))


def _model(name, h_cell):
    g = ImportedCell(surface=str(EXAMPLES / name), unit="R", gel_size=3.0, h_cell=h_cell, growth=0.5, h_max=1.0,
                     order=2)
    return types.SimpleNamespace(geometry=g, mesh=meshing.mesh(g), cell_centre=np.asarray(g.cell_centre), degree=2)


@pytest.fixture(scope="module", params=FAILED, ids=lambda p: f"{p[0]}-{p[1]}")
def model(request):
    return _model(*request.param)


def test_the_cell_surface_edge_nodes_lie_on_the_file_surface_near_their_edges(model):
    """Each cell triangle's edge node is the file surface's nearest point to
    its edge's midpoint: on the surface (to round-off, measured by brute
    force over the file's triangles, not by VTK's locator that placed
    them), and off the midpoint by the surface's sag only.  gmsh's own placement (through the
    discrete surface's patch parametrisation) put one node of the spheroid
    at h_cell 0.35R 0.41R off its edge, for edges 0.33R long."""
    g = model.geometry
    facets = level_sets.boundary_facets(model.mesh.mesh, model.mesh.facets("cell"), curved=True)
    nodes = np.unique(facets.reshape(-1, 3), axis=0)
    triangles = g.cell_surface.vertices[g.cell_surface.faces]  # the file's, distances by brute force (not VTK's)
    on_surface = max(level_sets.distance_to_facets(chunk, triangles).max() for chunk in np.array_split(nodes, 40))
    v = facets[:, :3]
    midpoints = np.stack([(v[:, j] + v[:, k]) / 2 for j, k in ((1, 2), (0, 2), (0, 1))], axis=1)
    off = np.linalg.norm(facets[:, 3:] - midpoints, axis=-1).max() / np.linalg.norm(v[:, 1] - v[:, 0], axis=1).mean()
    print(f"edge nodes: {on_surface:.2e} R from the file's surface; at most {off:.3f} edge lengths off the midpoint")
    # measured: ≤ 8.2e-16 R from the file's triangles (all the cell facets' nodes, vertices too); 0.173
    # (spheroid), 0.081 (sphere), 0.184 (tif sphere) edge lengths off the midpoint (gmsh's placement: 1.25 for
    # the spheroid); tolerances 1e-12 R, 0.5
    assert on_surface < 1e-12
    assert off < 0.5


def test_region_reach_and_profile_lines_on_the_meshes_where_the_pull_back_failed(model):
    """λ = 1 + 0.1/|x − c|² has the level set λ = 1.04 on the sphere
    |x − c| = √2.5: region_reach finds it (P2 interpolation error only) on
    every ray, and each profile line starts on the mesh's curved cell
    surface, inside the mesh, with u = x − c there equal to its distance;
    for u = (x − c)/|x − c|³ the sensing distance to the level 0.3 along
    the shortest axis is its start's distance over √0.3."""
    mesh, c = model.mesh.mesh, model.cell_centre
    f = dolfinx.fem.Function(dolfinx.fem.functionspace(mesh, ("Lagrange", 2)))
    f.interpolate(lambda x: 1 + 0.1 / np.sum((x.T - c) ** 2, axis=1))
    reach = level_sets.region_reach(model, 1.04, field=f)
    error = reach["from_centre"] - np.sqrt(2.5)
    w = dolfinx.fem.Function(dolfinx.fem.functionspace(mesh, ("Lagrange", 2, (3,))))
    w.interpolate(lambda x: (x.T - c).T.copy())
    gap = []
    for name in model.geometry.profile_lines():
        ray = level_sets.profile_ray(model, name)
        X, u = measures.line_profile(types.SimpleNamespace(**vars(model), u=w), name)
        assert len(locate(mesh, ray.start[None])[3]) == 0
        assert u[0] == pytest.approx(X[0], rel=1e-9)
        cell = level_sets.boundary_facets(mesh, model.mesh.facets("cell"), curved=True)
        crossing = level_sets.ray_surface_crossings(c, ray.direction, cell)
        gap.append(np.min(np.abs(crossing - ray.offset)))
    w.interpolate(lambda x: ((x.T - c) / np.sum((x.T - c) ** 2, axis=1)[:, None] ** 1.5).T.copy())
    X0 = level_sets.profile_ray(model, "axis_3").offset
    x_c = level_sets.sensing_distance(types.SimpleNamespace(**vars(model), u=w), "axis_3", level=0.3)
    print(f"X_c {x_c:.4f} (exact {X0 / np.sqrt(0.3):.4f}); ", end="")
    print(f"reach {reach['from_centre']:.4f} (exact {np.sqrt(2.5):.4f}) over {reach['rays']} rays; "
          f"profile starts {max(gap):.2e} R beyond the curved surface")
    # measured: reach errors +0.0285 (spheroid), +0.0204 (sphere), +0.0125 (tif sphere), tolerance 0.06;
    # starts on the curved surface to 6e-16 R, but 2.84e-3 R beyond it on the tif sphere's flattened pole
    # (moved into the cells DOLFINx finds: at most 1e-2 of the distance), tolerance 8e-3 R
    assert abs(error) < 0.06
    # X_c: measured relative errors 6.4e-3 (spheroid), 1.1e-3 (sphere), 3.8e-3 (tif sphere), tolerance 1.9e-2
    assert x_c == pytest.approx(X0 / np.sqrt(0.3), rel=1.9e-2)  # u·e/u0 = (X0/X)² falls to 0.3 at X0/√0.3
    assert max(gap) < 8e-3
