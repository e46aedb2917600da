"""A cell from a segmented image: the shipped masks (meshes/examples, made
by make_examples.py independently of gmsh) give the cell of the shipped
STL surfaces, and an ImportedCell from a mask meshes."""

import json
from pathlib import Path

import numpy as np
import pytest

from fibrousx.geometry import GeometryError, ImportedCell

EXAMPLES = Path(__file__).resolve().parent.parent / "meshes" / "examples"
#: where each mask's voxel [0, 0, 0] lies in the STL's frame (µm)
ORIGIN = {name.removesuffix(".tif"): tuple(entry["origin_xyz_um"])
          for name, entry in json.loads((EXAMPLES / "manifest.json").read_text())["files"].items()
          if name.endswith(".tif")}


@pytest.mark.parametrize("name", ["sphere", "spheroid", "protrusion_cell"])
def test_a_mask_gives_the_cell_of_its_surface(name):
    """Equivalent radius, centroid and principal semi-axes of the mask's
    surface (voxels 1.0 × 0.4 × 0.4 µm, placed by the manifest's origin)
    against the STL's (µm): measured R within 0.29 %, centroid within
    0.021 µm, semi-axes within 1.93 % (the sphere's, its poles on voxel
    centres just outside it); tolerances 0.9 %, 0.06 µm, 5 %."""
    mask = ImportedCell(surface=str(EXAMPLES / f"{name}.tif"), translation=ORIGIN[name], h_cell=1.0, gel_size=4.0)
    stl = ImportedCell(surface=str(EXAMPLES / f"{name}.stl"), h_cell=1.0, gel_size=4.0)
    assert mask.R == pytest.approx(stl.R, rel=9e-3)
    assert np.allclose(mask.cell_centre, stl.cell_centre, atol=0.06)
    assert np.allclose(mask.principal_axes[1], stl.principal_axes[1], rtol=5e-2)


def test_mask_keys_are_for_masks_only():
    with pytest.raises(GeometryError, match=r"voxel_size: only for a mask file \(.tif, .tiff, .npy\), not "):
        ImportedCell(surface=str(EXAMPLES / "sphere.stl"), voxel_size=(1.0, 0.4, 0.4), h_cell=1.0)


def test_an_explicit_voxel_size_overrides_the_recorded_one():
    """A mask read with twice its recorded z spacing is a cell stretched in z
    (axis ratio measured 1.92, tolerance 2 ± 0.1), of twice the volume: the
    surface encloses the mask's voxel volume, so R grows by 2^(1/3) exactly
    (measured to 2.6e-10, tolerance 1e-9)."""
    recorded = ImportedCell(surface=str(EXAMPLES / "sphere.tif"), h_cell=1.0, gel_size=4.0)
    stretched = ImportedCell(surface=str(EXAMPLES / "sphere.tif"), voxel_size=(2.0, 0.4, 0.4), h_cell=1.0,
                             gel_size=4.0)
    axes, semi = stretched.principal_axes
    assert abs(axes[0][2]) > 0.99 and semi[0] / semi[1] == pytest.approx(2.0, rel=0.05)
    assert stretched.R == pytest.approx(recorded.R * 2 ** (1 / 3), rel=1e-9)


def test_a_mask_cell_meshes(tmp_path):
    from fibrousx import meshing

    geo = ImportedCell(surface=str(EXAMPLES / "protrusion_cell.tif"), unit="R", h_cell=0.3, growth=0.4,
                       h_max=2.0, gel_size=4.0)
    m = meshing.mesh(geo.nondimensional())
    assert m.statistics()["cells"] > 1000 and len(m.facets("cell")) > 100
