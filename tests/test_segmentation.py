"""A cell from a segmented image (issue 11, §2): mask → smooth watertight
surface, its accuracy on voxelised spheres and spheroids with confocal
(anisotropic) voxels, the checks on bad masks, and the shipped example cells."""

import hashlib
import importlib.util
import json
import logging
import re

import numpy as np
import pytest
from conftest import TOP

from fibrousx.errors import UserError
from fibrousx.geometry.segmentation import (
    MIN_VOXELS,
    SegmentationError,
    enclosed_volume,
    isosurface,
    read_mask,
    read_voxel_size,
    surface_from_image,
    surface_from_mask,
    taubin_smooth,
)

#: A confocal voxel (dz, dy, dx), µm: z three times coarser.
CONFOCAL = (1.5, 0.5, 0.5)
EXAMPLES = TOP / "meshes" / "examples"


def voxelised(axes, voxel_size, shift=(0.1, 0.2, 0.3), margin=3.0):
    """The mask of the ellipsoid of semi-axes ``axes`` (x, y, z), centred at
    ``shift`` off a voxel centre: a voxel is in when its centre is; and the
    position (x, y, z) of voxel [0, 0, 0]."""
    axes = np.asarray(axes, float)
    grids = [np.arange(-e, e + 1e-9, h) + s for e, h, s in zip(axes + margin, voxel_size[::-1], shift)]
    x, y, z = np.meshgrid(*grids, indexing="ij")
    inside = (x / axes[0]) ** 2 + (y / axes[1]) ** 2 + (z / axes[2]) ** 2 <= 1
    return inside.transpose(2, 1, 0), np.array([g[0] for g in grids])


def radial_deviation(vertices, axes):
    """Distance of each vertex from the ellipsoid along the ray from its centre."""
    r = np.sqrt(((vertices / np.asarray(axes, float)) ** 2).sum(axis=1))
    return np.linalg.norm(vertices, axis=1) * np.abs(1 - 1 / r)


def edges_shared_once_each_way(faces):
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    pairs = {tuple(e) for e in directed}
    return len(pairs) == len(directed) and all((b, a) in pairs for a, b in pairs)


@pytest.mark.parametrize("axes, dV_tol, dev_tol", [
    ((8, 8, 8), 0.005, 1.5),  # measured dV/V +0.14 % (the voxel count's), max deviation 0.63 µm = 0.42 dz
    ((5, 5, 10), 0.007, 1.0),  # measured dV/V -0.23 %, max deviation 0.35 µm = 0.23 dz
])
def test_voxelised_ellipsoid_gives_its_surface(axes, dV_tol, dev_tol):
    """With voxels 0.5 × 0.5 × 1.5 µm and the default smoothing, the surface
    of a voxelised sphere (R = 8 µm) and prolate spheroid (5, 5, 10 µm)
    encloses the true volume to 0.7 % and lies within a z voxel of the true
    surface (tolerances ~3x of the measured, given beside each case)."""
    mask, origin = voxelised(axes, CONFOCAL)
    vertices, faces = surface_from_mask(mask, CONFOCAL)
    vertices = vertices + origin
    assert vertices.dtype == np.float64 and faces.dtype == np.int64
    assert edges_shared_once_each_way(faces)
    exact = 4 / 3 * np.pi * np.prod(axes)
    assert abs(enclosed_volume(vertices, faces) / exact - 1) < dV_tol
    assert radial_deviation(vertices, axes).max() < dev_tol
    # Outward: every face's normal points away from the centre.
    v = vertices[faces]
    normals = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    assert (np.einsum("ij,ij->i", normals, v.mean(axis=1)) > 0).all()


def test_axis_order_of_the_voxel_size():
    """voxel_size is (dz, dy, dx) and the vertices (x, y, z): a spheroid long
    in z, imaged with z voxels 3x coarser, is long in the vertices' third
    coordinate, and read with the sizes reversed it comes out 3x too long in x."""
    mask, _ = voxelised((4, 4, 8), CONFOCAL)
    vertices, _ = surface_from_mask(mask, CONFOCAL)
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    assert extent == pytest.approx([8, 8, 16], abs=1.2)  # measured within 0.39 µm
    swapped, _ = surface_from_mask(mask, CONFOCAL[::-1])
    assert (swapped.max(axis=0) - swapped.min(axis=0))[0] == pytest.approx(3 * 8, abs=1.2)  # measured 23.6


def test_taubin_keeps_the_volume_that_laplacian_smoothing_loses():
    """50 Taubin λ|μ pairs on the raw marching-cubes surface of a voxelised
    spheroid change its volume by +2.2 % (they fill the cut corners of the
    voxel staircase; tolerance ±6 %); 50 pairs of plain Laplacian steps (μ = 0)
    shrink it by 33 % (required: more than 10 %)."""
    mask, _ = voxelised((5, 5, 10), CONFOCAL)
    raw, faces = surface_from_mask(mask, CONFOCAL, smoothing=0, taubin_iterations=0, keep_volume=False)
    volume = enclosed_volume(raw, faces)
    taubin = enclosed_volume(taubin_smooth(raw, faces, 50), faces) / volume - 1
    laplace = enclosed_volume(taubin_smooth(raw, faces, 50, mu=0.0), faces) / volume - 1
    assert -0.01 < taubin < 0.06
    assert laplace < -0.10


#: The prolate spheroid of the verification (tests/test_imported_spheroid.py), semi-axes (x, y, z) in µm.
SPHEROID = np.array([4.0, 4.0, 8.0])
#: Offsets of the voxel grid from the spheroid's centre, in voxels (x, y, z): the first puts the voxel centres on
#: the poles and the equator's axis points, just outside (a voxel is in when its centre is strictly inside).
GRID_SHIFTS = ((0.0, 0.0, 0.0), (0.25, 0.5, 0.1), (0.5, 0.5, 0.5), (0.1, 0.3, 0.7), (0.4, 0.8, 0.6))


def spheroid_mask(voxel_size, shift):
    """The mask (nz, ny, nx) of SPHEROID, a voxel in when its centre is
    strictly inside, on the grid of ``voxel_size`` (dz, dy, dx) offset from
    the centre by ``shift`` voxels (x, y, z); and where voxel [0, 0, 0] lies (x, y, z)."""
    size = np.asarray(voxel_size, float)
    grids = [np.arange(-e, e + 1e-9, h) + s * h for e, h, s in zip(SPHEROID + 3.0, size[::-1], shift)]
    x, y, z = np.meshgrid(*grids, indexing="ij")
    inside = (x / SPHEROID[0]) ** 2 + (y / SPHEROID[1]) ** 2 + (z / SPHEROID[2]) ** 2 < 1
    return inside.transpose(2, 1, 0), np.array([g[0] for g in grids])


def spheroid_surface(voxel_size, shift, **kwargs):
    """The TriangulatedSurface of :func:`spheroid_mask`'s mask, and the mask."""
    from fibrousx.geometry.surfaces import TriangulatedSurface

    mask, origin = spheroid_mask(voxel_size, shift)
    vertices, faces = surface_from_mask(mask, voxel_size, **kwargs)
    return TriangulatedSurface(vertices + origin, faces, check=False), mask


def test_the_surface_encloses_the_volume_of_its_mask():
    """Taubin's filter is not exactly volume-preserving: on the spheroid
    4 × 4 × 8 µm with isotropic 0.5 µm voxels the surface after 50 pairs
    encloses more than the mask's voxels (measured +1.21 % to +1.31 % over
    GRID_SHIFTS; required > 0.5 %: the bias is there to remove).  The
    surface is then offset along its normals to the mask's volume (voxel
    count × voxel volume, unbiased over grid offsets): measured within
    7.9e-10, tolerance 2.4e-9."""
    for shift in GRID_SHIFTS:
        surface, mask = spheroid_surface((0.5, 0.5, 0.5), shift)
        raw, _ = spheroid_surface((0.5, 0.5, 0.5), shift, keep_volume=False)
        voxels = mask.sum() * 0.125
        print(f"shift {shift}: Taubin alone {raw.volume / voxels - 1:+.3e}, kept {surface.volume / voxels - 1:+.3e}")
        assert raw.volume / voxels - 1 > 5e-3
        assert surface.volume == pytest.approx(voxels, rel=2.4e-9)


@pytest.mark.parametrize("voxel_size, R_tol, semi_tol, axis_tol", [
    # measured largest |error| over GRID_SHIFTS: R 2.60e-3, semi-axes 5.56e-3, axis crossings 5.45e-2 (mean 2.11e-2)
    ((1.0, 0.4, 0.4), 5e-3, 1e-2, 8e-2),
    # R 1.91e-3, semi-axes 2.03e-3, axis crossings 3.03e-2 (mean 1.54e-2)
    ((0.5, 0.25, 0.25), 4e-3, 4e-3, 5e-2),
    # R 4.84e-4, semi-axes 4.98e-4, axis crossings 1.63e-2 (mean 8.44e-3)
    ((0.25, 0.125, 0.125), 1e-3, 1e-3, 2.5e-2),
])
def test_a_voxelised_spheroid_gives_its_size_and_semi_axes(voxel_size, R_tol, semi_tol, axis_tol):
    """The spheroid 4 × 4 × 8 µm masked at confocal voxels (z 2.5× or 2×
    coarser than x, y) on five grid offsets: the surface's equivalent radius
    R = (3V/4π)^(1/3), its principal semi-axes (the ellipsoid of the same
    second moments) and where it crosses the three axes (the profiles of
    tests/test_imported_spheroid.py start there), each relative to the exact
    value, within the tolerances measured per voxel size.  The volume is the
    mask's (above), so R is off by the voxel count's own error; a crossing
    where the surface is tangent to the voxel layers (poles, equator) is
    off by up to half a voxel, the information the mask does not hold."""
    points = np.vstack([np.diag(SPHEROID), -np.diag(SPHEROID)])
    R_error, semi_error, axis_error = [], [], []
    for shift in GRID_SHIFTS:
        surface, _ = spheroid_surface(voxel_size, shift)
        R_error.append(surface.equivalent_radius / np.prod(SPHEROID) ** (1 / 3) - 1)
        semi_error.append(surface.principal_axes[1] / np.sort(SPHEROID)[::-1] - 1)
        normals = points / np.linalg.norm(points, axis=1)[:, None]
        offset = np.einsum("ij,ij->i", surface.closest_points(points) - points, normals)
        axis_error.append(offset / np.concatenate([SPHEROID, SPHEROID]))
    R_error, semi_error, axis_error = np.abs(R_error), np.abs(semi_error), np.abs(axis_error)
    print(f"voxels {voxel_size}: |R error| {R_error.max():.2e}, |semi-axis error| {semi_error.max():.2e}, "
          f"|axis crossing error| {axis_error.max():.2e} (mean {axis_error.mean():.2e})")
    assert R_error.max() <= R_tol and semi_error.max() <= semi_tol and axis_error.max() <= axis_tol


def test_specks_and_cavities_are_dropped():
    """A speck beside the cell and a cavity inside it give surfaces of their
    own; only the cell's outer surface is kept: the volume is the cell's
    alone (measured to 2e-6, tolerance 1e-5; the cavity is 12 % of it)."""
    mask, _ = voxelised((6, 6, 6), CONFOCAL)
    alone = enclosed_volume(*surface_from_mask(mask, CONFOCAL))
    cavity, _ = voxelised((3, 3, 3), CONFOCAL, margin=6.0)
    mask = mask & ~cavity
    mask[1:3, 1:4, 1:4] = True  # a speck in a corner
    vertices, faces = surface_from_mask(mask, CONFOCAL)
    assert edges_shared_once_each_way(faces)
    assert enclosed_volume(vertices, faces) == pytest.approx(alone, rel=1e-5)


def test_isosurface_of_a_field():
    """isosurface() alone, as make_examples uses it: the zero level of a
    sphere's distance function (R = 3 µm) on a 0.25 µm grid has its vertices
    on the sphere to 0.007 µm (measured 0.0024) and encloses 4π/3 R³ to
    1.2 % (measured -0.41 %, the chords)."""
    h, R = 0.25, 3.0
    axis = np.arange(-4, 4 + 1e-9, h)
    z, y, x = np.meshgrid(axis, axis, axis, indexing="ij")
    vertices, faces = isosurface(R - np.sqrt(x**2 + y**2 + z**2), 0.0, (h, h, h), (-4, -4, -4))
    assert enclosed_volume(vertices, faces) == pytest.approx(4 / 3 * np.pi * R**3, rel=0.012)
    assert np.abs(np.linalg.norm(vertices, axis=1) - R).max() < 0.007


def test_read_mask_from_tiff_and_npy(tmp_path, caplog):
    """Binary masks of any nonzero value, label masks with a label, singleton
    axes dropped; the ImageJ voxel size read back in (dz, dy, dx) order."""
    import tifffile

    labels = np.zeros((6, 7, 8), dtype=np.uint16)
    labels[1:3, 1:3, 1:3] = 4
    labels[3:5, 3:6, 2:7] = 9
    tifffile.imwrite(tmp_path / "labels.tif", labels[:, None], imagej=True, resolution=(1 / 0.2, 1 / 0.3),
                     metadata={"spacing": 0.9, "unit": "um", "axes": "ZCYX"})
    np.save(tmp_path / "binary.npy", np.where(labels == 9, 255, 0).astype(np.uint8))
    assert (read_mask(tmp_path / "labels.tif", label=9) == (labels == 9)).all()
    assert (read_mask(tmp_path / "binary.npy") == (labels == 9)).all()
    assert read_voxel_size(tmp_path / "labels.tif") == pytest.approx((0.9, 0.3, 0.2))
    tifffile.imwrite(tmp_path / "plain.tif", labels)
    assert read_voxel_size(tmp_path / "plain.tif") is None
    tifffile.imwrite(tmp_path / "nm.tif", labels, imagej=True, resolution=(1 / 200, 1 / 300),
                     metadata={"spacing": 900, "unit": "nm"})
    assert read_voxel_size(tmp_path / "nm.tif") == pytest.approx((0.9, 0.3, 0.2))
    tifffile.imwrite(tmp_path / "inch.tif", labels, imagej=True, resolution=(1, 1),
                     metadata={"spacing": 1, "unit": "inch"})
    with pytest.raises(SegmentationError, match="in the unit 'inch', not one of um, "):
        read_voxel_size(tmp_path / "inch.tif")
    assert read_voxel_size(tmp_path / "binary.npy") is None
    # surface_from_image: the voxel size from the file, or given.
    big = np.zeros((8, 12, 12), dtype=np.uint8)
    big[2:6, 3:9, 3:9] = 1
    tifffile.imwrite(tmp_path / "box.tif", big, imagej=True, resolution=(1 / 0.5, 1 / 0.5),
                     metadata={"spacing": 2.0, "unit": "micron"})
    vertices, _ = surface_from_image(tmp_path / "box.tif", smoothing=0, taubin_iterations=0, keep_volume=False)
    assert vertices.max(axis=0) - vertices.min(axis=0) == pytest.approx([3, 3, 8])  # 6, 6, 4 voxels
    np.save(tmp_path / "box.npy", big)
    vertices, _ = surface_from_image(tmp_path / "box.npy", (1, 1, 1), smoothing=0, taubin_iterations=0,
                                     keep_volume=False)
    assert vertices.max(axis=0) - vertices.min(axis=0) == pytest.approx([6, 6, 4])
    with pytest.raises(SegmentationError, match=re.escape("box.npy records no voxel size: give voxel_size")):
        surface_from_image(tmp_path / "box.npy")
    # A file in a unit it cannot convert is usable with a voxel size given (before: refused all the same).
    tifffile.imwrite(tmp_path / "box_inch.tif", big, imagej=True, resolution=(1, 1),
                     metadata={"spacing": 1, "unit": "inch"})
    vertices, _ = surface_from_image(tmp_path / "box_inch.tif", (1, 1, 1), smoothing=0, taubin_iterations=0,
                                     keep_volume=False)
    assert vertices.max(axis=0) - vertices.min(axis=0) == pytest.approx([6, 6, 4])
    with pytest.raises(SegmentationError, match="in the unit 'inch'"):
        surface_from_image(tmp_path / "box_inch.tif")
    # A voxel size that contradicts the file's (here given as x, y, z) is used, and said.
    with caplog.at_level(logging.WARNING, logger="fibrousx.geometry.segmentation"):
        surface_from_image(tmp_path / "box.tif", (0.5, 0.5, 2.0), smoothing=0, taubin_iterations=0)
    assert "voxel_size (0.5, 0.5, 2) µm overrides the (2, 0.5, 0.5) µm that" in caplog.text
    caplog.clear()
    same, _ = surface_from_image(tmp_path / "box.tif", (2.0, 0.5, 0.5), smoothing=0, taubin_iterations=0,
                                 keep_volume=False)
    assert same.max(axis=0) - same.min(axis=0) == pytest.approx([3, 3, 8]) and "overrides" not in caplog.text


TWO_LABELS = np.arange(3).repeat(8).reshape(2, 3, 4)


def _write_text(path, text):
    path.write_text(text)
    return path


def _write(tmp_path, name, array):
    path = tmp_path / name
    np.save(path, array)
    return path


@pytest.mark.parametrize("make, kwargs, message", [
    (lambda p: p / "missing.tif", {}, "cannot read the mask"),
    (lambda p: _write_text(p / "junk.tif", "not a tiff"), {}, "cannot read the mask"),
    (lambda p: p / "cell.png", {}, "unknown mask format"),
    (lambda p: _write(p, "flat.npy", np.ones((4, 5))), {}, "not a 3D image"),
    (lambda p: _write(p, "empty.npy", np.zeros((4, 5, 6))), {}, "is empty"),
    (lambda p: _write(p, "float.npy", np.full((4, 5, 6), 0.5)), {}, "not integers"),
    (lambda p: _write(p, "two.npy", TWO_LABELS), {}, "label mask of 2 cells (labels 1, 2)"),
    (lambda p: _write(p, "two.npy", TWO_LABELS), {"label": 7}, "no label 7; its labels are 1, 2"),
])
def test_bad_mask_files_are_refused_in_one_sentence(tmp_path, make, kwargs, message):
    with pytest.raises(SegmentationError, match=re.escape(message)) as info:
        read_mask(make(tmp_path), **kwargs)
    assert isinstance(info.value, UserError) and "\n" not in str(info.value)


def _box(shape=(12, 12, 12), lo=3, hi=9):
    mask = np.zeros(shape, bool)
    mask[lo:hi, lo:hi, lo:hi] = True
    return mask


def _two_boxes(second=5):
    """Two cubes of 5³ and ``second``³ voxels, apart."""
    mask = np.zeros((12, 20, 12), bool)
    mask[3:8, 3:8, 3:8] = True
    mask[3:3 + second, 12:12 + second, 3:3 + second] = True
    return mask


@pytest.mark.parametrize("mask, kwargs, message", [
    (np.ones((4, 4)), {}, "not a 3D image"),
    (_two_boxes(), {}, "the mask holds 2 separate objects, the two largest of 125 and 125 voxels: more than one cell"),
    (_two_boxes(3), {}, "the two largest of 125 and 27 voxels"),
    (np.zeros((5, 5, 5)), {}, "is empty"),
    (TWO_LABELS, {}, "the mask holds 2 labels (1, 2), not one cell"),
    (_box(lo=5, hi=7), {}, f"8 voxels, fewer than {MIN_VOXELS}"),
    (_box(hi=12), {}, "touches the image border at z=11, y=11, x=11"),
    (_box(), {"voxel_size": (1.0, 1.0)}, "voxel_size (1.0, 1.0) is not three positive lengths (dz, dy, dx)"),
    (_box(), {"voxel_size": (1.0, 0.0, 1.0)}, "is not three positive lengths"),
    (_box(), {"voxel_size": "big"}, "is not three positive lengths"),
    (_box(), {"smoothing": -1}, "smoothing -1 is not a length >= 0"),
    (_box(), {"smoothing": 5.0}, "smoothing 5 µm erases the cell"),
    (_box(), {"taubin_iterations": 2.5}, "taubin_iterations 2.5 is not a whole number"),
])
def test_bad_masks_are_refused_in_one_sentence(mask, kwargs, message):
    kwargs = {"voxel_size": (1.0, 1.0, 1.0), **kwargs}
    with pytest.raises(SegmentationError, match=re.escape(message)) as info:
        surface_from_mask(mask, **kwargs)
    assert "\n" not in str(info.value)


# --- the shipped example cells (meshes/examples) ---

def _make_examples():
    spec = importlib.util.spec_from_file_location("make_examples", EXAMPLES / "make_examples.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_examples_are_what_the_script_makes(tmp_path):
    """meshes/examples holds exactly what make_examples.py writes (else run
    it again): the masks array for array, the STL files byte for byte when
    made with the same library versions; each file < 1 MB."""
    import meshio
    import tifffile

    examples = _make_examples()
    manifest = json.loads((EXAMPLES / "manifest.json").read_text())
    made = examples.write(tmp_path)
    assert sorted(made["files"]) == sorted(manifest["files"])
    for name, entry in manifest["files"].items():
        committed = EXAMPLES / name
        assert committed.stat().st_size < 1e6
        assert hashlib.sha256(committed.read_bytes()).hexdigest() == entry["sha256"], f"{name} edited by hand"
        if name.endswith(".tif"):
            assert (tifffile.imread(committed) == tifffile.imread(tmp_path / name)).all(), name
        else:
            assert len(meshio.read(committed).cells_dict["triangle"]) == entry["triangles"]
    if made["versions"] != manifest["versions"]:
        pytest.skip(f"made with {manifest['versions']}, these are {made['versions']}")
    assert made == manifest


def test_example_surfaces_are_closed_and_match_their_masks():
    """The STL cells are closed and outward; the sphere's and the spheroid's
    volumes are the exact ones to 0.5 % (chords; measured -0.24 %, -0.26 %);
    the protrusion cell's surface from its mask (voxels 0.4 × 0.4 × 1 µm)
    encloses the STL's volume to 2 % (measured +0.86 %) and its mask's
    voxel size is read from the TIFF."""
    import meshio

    exact = {"sphere": 4 / 3 * np.pi * 125, "spheroid": 4 / 3 * np.pi * 128}
    for name in ("sphere", "spheroid", "protrusion_cell"):
        stl = meshio.read(EXAMPLES / f"{name}.stl")
        faces = stl.cells_dict["triangle"].astype(np.int64)
        assert edges_shared_once_each_way(faces)
        volume = enclosed_volume(stl.points, faces)
        if name in exact:
            assert volume == pytest.approx(exact[name], rel=5e-3)
        voxel_size = read_voxel_size(EXAMPLES / f"{name}.tif")
        assert voxel_size == pytest.approx((1.0, 0.4, 0.4))
        vertices, faces = surface_from_mask(read_mask(EXAMPLES / f"{name}.tif"), voxel_size)
        assert enclosed_volume(vertices, faces) == pytest.approx(volume, rel=0.02)
