"""The level-set rays on an imported cell's curved (P2) mesh surface
(fibrousx.level_sets): one bounding-box tree per measure, the distance to
the cell measured to the same curved facets the rays start on, and the
quadratic facets' edge nodes ordered by edge or refused.  Meshing only (no
solve): a field with a known level set stands in for the recovered stretch."""

import types
from pathlib import Path

import dolfinx
import numpy as np
import pytest

from fibrousx import compat, level_sets, meshing
from fibrousx.geometry import ImportedCell

EXAMPLES = Path(__file__).resolve().parent.parent / "meshes" / "examples"


@pytest.fixture(scope="module")
def model():
    """The shipped sphere STL in a box of 3R, h_cell 0.45R, P2 (mesh only)."""
    g = ImportedCell(surface=str(EXAMPLES / "sphere.stl"), unit="R", gel_size=3.0, h_cell=0.45, growth=0.5,
                     h_max=1.0, order=2)
    return types.SimpleNamespace(geometry=g, mesh=meshing.mesh(g), cell_centre=np.asarray(g.cell_centre), degree=2)


def _field(model):
    """λ = 1 + 0.1/|x − c|²: the level set λ = 1.04 is the sphere |x − c| = √2.5."""
    f = dolfinx.fem.Function(dolfinx.fem.functionspace(model.mesh.mesh, ("Lagrange", 2)))
    f.interpolate(lambda x: 1 + 0.1 / np.sum((x.T - model.cell_centre) ** 2, axis=1))
    return f


def test_one_bounding_box_tree_per_measure(model, monkeypatch):
    """region_reach casts 182 rays from the imported cell and transmission_distance one: each builds the
    cells' bounding-box tree once (region_reach built 183 before, one per ray's entry into the mesh)."""
    f = _field(model)
    built = []
    bb_tree = dolfinx.geometry.bb_tree
    monkeypatch.setattr(dolfinx.geometry, "bb_tree", lambda *a, **k: built.append(1) or bb_tree(*a, **k))
    reach = level_sets.region_reach(model, 1.04, field=f)
    assert reach["rays"] == 182 and len(built) == 1
    built.clear()
    level_sets.transmission_distance(model, 1.04, field=f)
    assert len(built) == 1


def test_the_distance_to_the_cell_is_taken_to_the_curved_surface_the_rays_start_on(model):
    """Along rays from the centroid (normal to the sphere) the level set's
    distance to the cell surface equals its distance along the ray from
    where the ray leaves the curved cell surface; the straight chords
    (through the facets' vertices) lie inside it by up to h²/8R."""
    f = _field(model)
    mesh = model.mesh.mesh
    straight = level_sets.boundary_facets(mesh, model.mesh.facets("cell"))
    gaps, chords = [], []
    for direction in (*np.eye(3), np.ones(3) / np.sqrt(3), (0.3, -0.8, 0.52)):
        reach = level_sets.transmission_distance(model, 1.04, direction=direction, field=f)
        at = reach.ray.points([reach.distance])
        gaps.append(abs(reach.to_surface - reach.distance))
        chords.append(level_sets.distance_to_facets(at, straight)[0] - reach.distance)
    print(f"|to_surface − distance| ≤ {max(gaps):.2e} R (to the chords: {min(chords):.2e} to {max(chords):.2e} R)")
    # measured: |to_surface − distance| ≤ 1.8e-5 R (the curved P2 surface against the file's sphere), tolerance
    # 6e-5 R; to the chords 1.7e-2 to 3.1e-2 R farther (h_cell²/8R = 2.5e-2 R), asserted > 5e-3 R
    assert max(gaps) < 6e-5
    assert min(chords) > 5e-3


def test_quadratic_facets_edge_nodes_are_ordered_by_edge_or_refused(model, monkeypatch):
    """The edge nodes of a quadratic facet, given in another order, come
    back ordered by the edge they lie on; two nodes nearest the same edge
    (no order fits) are refused, not silently put on one edge."""
    mesh, cell = model.mesh.mesh, model.mesh.facets("cell")
    plain = level_sets.boundary_facets(mesh, cell, curved=True)
    entity_nodes = compat.entity_nodes
    monkeypatch.setattr(compat, "entity_nodes", lambda *a: entity_nodes(*a)[:, [0, 1, 2, 5, 3, 4]])
    assert np.array_equal(level_sets.boundary_facets(mesh, cell, curved=True), plain)

    def twice(*a):
        nodes = entity_nodes(*a).copy()
        nodes[0, 4] = nodes[0, 3]
        return nodes

    monkeypatch.setattr(compat, "entity_nodes", twice)
    with pytest.raises(RuntimeError, match=r"1 of \d+ quadratic facets have two edge nodes nearest the same edge"):
        level_sets.boundary_facets(mesh, cell, curved=True)


def test_rays_from_an_analytic_spheroid_start_on_it_and_run_to_the_box():
    """FullBoxCell's spheroid (α = 0.5, box 4R, h_cell 0.35R, P2): each of
    region_reach's 182 rays starts on the analytic surface and runs to the
    box; the mesh's own curved cell surface, crossed within O(h³) of that
    start, is not the ray's end (it was: rays 1.1e-7 to 7.4e-6 R long, and
    X_t of a 5 % contraction censored at 1.37R, the start of one of them)."""
    from test_imported_spheroid import analytic

    g = analytic()
    box = types.SimpleNamespace(geometry=g, mesh=meshing.mesh(g), cell_centre=np.zeros(3), degree=2)
    facets = level_sets.ray_facets(box)
    lengths = [level_sets.ray_through_matrix(box, d, facets).length for d in level_sets.default_directions(box)]
    print(f"shortest ray {min(lengths):.3f} R")
    # measured: 2.460 R (4R − b = 2.41R along the long axis is the shortest possible), tolerance: > 2.4 R
    assert min(lengths) > 2.4
