"""A cell from a segmented 3D image: mask → smooth watertight surface (issue 11, §2).

A lab's confocal stack of a cell in collagen, segmented, is a binary or label
mask: a TIFF stack or a ``.npy`` array of shape ``(nz, ny, nx)`` (slices,
rows, columns).  :func:`read_mask` reads it and selects one cell;
:func:`surface_from_mask` turns it into the closed triangulated surface of the
cell, in µm, that a geometry embeds in a gel:

1. the mask is cropped to the cell and padded with empty voxels;
2. it is smoothed with a Gaussian of standard deviation ``smoothing`` µm
   (per axis ``smoothing / voxel size``: confocal z voxels are larger);
3. marching cubes (scikit-image, with the voxel size as ``spacing``) takes
   its 0.5 level, the cell's boundary;
4. the largest closed surface is kept (specks and inner cavities go; a mask
   whose second object holds more than ``MAX_SECOND_OBJECT`` of the
   largest's voxels holds two cells and is refused);
5. Taubin's λ|μ smoothing (Taubin 1995, *A signal processing approach to
   fair surface design*) takes the voxel staircase off the vertices without
   the shrinking of plain Laplacian smoothing;
6. every edge must be shared by two faces, in opposite directions (closed and
   consistently oriented), and the faces are ordered so that the enclosed
   volume (divergence theorem) is positive: normals point out of the cell;
7. the surface is offset along its normals by one distance so that it
   encloses the mask's volume (the kept object's voxels, cavities filled,
   times the voxel volume: unbiased over the grid's offset from the cell).
   Steps 2, 3 and 5 each move the surface by a bias of their own (the 0.5
   level of a smoothed mask moves in by about σ² times the mean curvature,
   Taubin's filter passes low frequencies with a gain slightly above 1: +1.2
   to +1.3 % in volume on a 4 × 4 × 8 µm spheroid of isotropic 0.5 µm voxels),
   which this step removes.

**Axis order.** ``voxel_size`` is ``(dz, dy, dx)`` in µm, in the order of the
array's axes (numpy, tifffile and scikit-image all index an image as
``[z, y, x]``); a confocal stack of 0.5 µm pixels and 1.5 µm steps is
``voxel_size=(1.5, 0.5, 0.5)``.  The returned vertices are ``(x, y, z)`` in
µm, x along the image's columns, y its rows, z its slices, with voxel
``[0, 0, 0]``'s centre at the origin.  ImageJ TIFFs record the voxel size;
:func:`read_voxel_size` reads it back in the same order.

The surface is the cell's reference configuration only if the image shows the
relaxed cell; see the imported-cell geometry for a contracted one.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import cast

import numpy as np

from fibrousx.geometry.base import GeometryError

log = logging.getLogger(__name__)

#: Objects of fewer voxels are refused: no cell surface can be read from them.
MIN_VOXELS = 27
#: A second object of the mask larger than this fraction of the largest one's
#: voxels is another cell, not a speck of segmentation noise: refused.
MAX_SECOND_OBJECT = 0.1
#: Taubin's pass band k_PB = 1/λ + 1/μ ≈ 0.1 with λ = 0.5 (Taubin 1995, Sec. 4).
TAUBIN_LAMBDA = 0.5
TAUBIN_MU = -0.53


class SegmentationError(GeometryError):
    """A mask that gives no cell surface: unreadable, not 3D, empty, cut off,
    too small, or a voxel size that is not three positive lengths."""


def read_mask(path, label=None) -> np.ndarray:
    """The boolean mask of one cell from a TIFF stack (``.tif``, ``.tiff``) or
    a numpy ``.npy`` file of shape ``(nz, ny, nx)`` (singleton axes, such as
    one channel, are dropped).

    A binary mask (one nonzero value: 1, 255, True) is the cell.  A label
    mask (background 0, one integer per cell) needs ``label``, the cell's
    value; with several labels and none given it is refused with the labels
    listed."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".tif", ".tiff", ".npy"):
        raise SegmentationError(f"{path}: unknown mask format {suffix or '(no suffix)'!r}; "
                                "a mask is a TIFF stack (.tif, .tiff) or a numpy array (.npy)")
    try:
        image = np.load(path, allow_pickle=False) if suffix == ".npy" else _read_tiff(path)
    except (OSError, ValueError) as exc:
        raise SegmentationError(f"{path}: cannot read the mask ({exc})") from None
    image = np.squeeze(np.asarray(image))
    if image.ndim != 3:
        raise SegmentationError(f"{path}: the mask has shape {image.shape}, not a 3D image (nz, ny, nx)")
    whole = image.dtype == bool or np.issubdtype(image.dtype, np.integer) or (
        np.issubdtype(image.dtype, np.floating) and np.all(np.isfinite(image) & (image == np.round(image))))
    if not whole:
        raise SegmentationError(f"{path}: the mask holds {image.dtype} values that are not integers; "
                                "a mask is binary (0 and one value) or labels (0 and one integer per cell)")
    labels = np.unique(image[image != 0])
    if labels.size == 0:
        raise SegmentationError(f"{path}: the mask is empty (every voxel is 0)")
    if label is None:
        if labels.size > 1:
            raise SegmentationError(f"{path} is a label mask of {labels.size} cells (labels {_listed(labels)}): "
                                    "give the label of the cell")
        return image != 0
    if label not in labels:
        raise SegmentationError(f"{path} has no label {label!r}; its labels are {_listed(labels)}")
    return image == label


def _read_tiff(path):
    import tifffile

    try:
        return tifffile.imread(path)
    except tifffile.TiffFileError as exc:  # not a ValueError in every tifffile
        raise ValueError(str(exc)) from None


def _listed(labels, most=20) -> str:
    text = ", ".join(f"{v:g}" for v in labels[:most])
    return text + (f", … ({labels.size} in all)" if labels.size > most else "")


#: The length units of an ImageJ TIFF, in µm.
IMAGEJ_UNITS = {"um": 1.0, "µm": 1.0, "\\u00B5m": 1.0, "micron": 1.0, "microns": 1.0, "nm": 1e-3, "mm": 1e3}


def read_voxel_size(path) -> tuple[float, float, float] | None:
    """The voxel size ``(dz, dy, dx)`` in µm recorded in an ImageJ TIFF (its
    ``spacing``, x/y resolution and ``unit``), or None when the file records
    none (no calibration, unit "pixel", or not a TIFF)."""
    path = Path(path)
    if path.suffix.lower() not in (".tif", ".tiff"):
        return None
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            metadata = tif.imagej_metadata or {}
            spacing, unit = metadata.get("spacing"), metadata.get("unit", "pixel")
            tags = cast(tifffile.TiffPage, tif.pages[0]).tags  # the first page is a page, never a frame
            xres, yres = tags.get("XResolution"), tags.get("YResolution")
            if spacing is None or xres is None or yres is None:
                return None
            (xn, xd), (yn, yd) = xres.value, yres.value
    except (OSError, ValueError, tifffile.TiffFileError) as exc:
        raise SegmentationError(f"{path}: cannot read the TIFF ({exc})") from None
    if not (xn and yn) or unit == "pixel":
        return None
    if unit not in IMAGEJ_UNITS:
        raise SegmentationError(f"{path} gives its voxel size in the unit {unit!r}, not one of "
                                f"{', '.join(IMAGEJ_UNITS)}: give voxel_size = (dz, dy, dx) in µm")
    scale = IMAGEJ_UNITS[unit]
    return float(spacing) * scale, yd / yn * scale, xd / xn * scale


def _voxel_size(voxel_size) -> np.ndarray:
    try:
        size: np.ndarray = np.asarray(voxel_size, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        size = np.array([])
    if size.size != 3 or not np.all(np.isfinite(size) & (size > 0)):
        raise SegmentationError(f"voxel_size {voxel_size!r} is not three positive lengths (dz, dy, dx) in µm")
    return size


def surface_from_image(path, voxel_size=None, label=None, smoothing=None, taubin_iterations=50,
                       keep_volume=True) -> tuple[np.ndarray, np.ndarray]:
    """The cell surface from a mask file: :func:`read_mask` (``label``), then
    :func:`surface_from_mask` with ``voxel_size`` ``(dz, dy, dx)`` in µm,
    by default the one the ImageJ TIFF records (:func:`read_voxel_size`)."""
    mask = read_mask(path, label)
    try:
        recorded = read_voxel_size(path)
    except SegmentationError:  # a unit it cannot convert: refused below only if no voxel_size was given
        if voxel_size is None:
            raise
        recorded = None
    if voxel_size is None:
        if recorded is None:
            raise SegmentationError(f"{path} records no voxel size: give voxel_size = (dz, dy, dx) in µm")
        voxel_size = recorded
    elif recorded is not None and not np.allclose(_voxel_size(voxel_size), recorded, rtol=1e-6, atol=0.0):
        given = ", ".join(f"{v:g}" for v in _voxel_size(voxel_size))
        log.warning("voxel_size (%s) µm overrides the (%s) µm that %s records, in the order (dz, dy, dx)", given,
                    ", ".join(f"{v:g}" for v in recorded), path)
    return surface_from_mask(mask, voxel_size, smoothing=smoothing, taubin_iterations=taubin_iterations,
                             keep_volume=keep_volume)


def surface_from_mask(mask, voxel_size, smoothing=None, taubin_iterations=50,
                      keep_volume=True) -> tuple[np.ndarray, np.ndarray]:
    """The closed, outward-oriented triangulated surface of the cell in the
    boolean ``mask`` (shape ``(nz, ny, nx)``), ``voxel_size = (dz, dy, dx)``
    in µm (see the module docstring for the steps and the axis order).

    ``smoothing`` is the Gaussian's standard deviation in µm (default: a
    third of the largest voxel edge; 0: none); ``taubin_iterations`` λ|μ
    pairs of Taubin smoothing follow marching cubes (0: none);
    ``keep_volume`` offsets the result to the mask's volume (step 7; False:
    the surface as smoothed).  The defaults are those measured best on
    voxelised spheres and spheroids of 4–12 µm semi-axes, voxels 0.5 × 0.5 ×
    1.5 µm down to 0.125 × 0.125 × 0.25 µm: vertices within half a z voxel
    of the true surface; on a 4 × 4 × 8 µm spheroid at voxels 0.4 × 0.4 × 1,
    0.25 × 0.25 × 0.5 and 0.125 × 0.125 × 0.25 µm the equivalent radius
    within 0.26, 0.19 and 0.05 % (the voxel count's own error), the
    principal semi-axes within 0.56, 0.20 and 0.05 % of the true ones
    (tests/test_segmentation.py).  Where the surface is tangent to the voxel
    layers (a pole, a flat side) the mask holds its position only to within
    half a voxel: there the spheroid's surface was up to 5.5, 3.0 and 1.6 %
    of the semi-axis off.
    A larger ``smoothing`` flattens sharp features (the 0.5 level moves in
    by about σ² times the mean curvature, most where the surface curves
    most; step 7 restores the volume, not the shape).  Returns
    ``(vertices (n, 3) float64, x y z in µm; faces (m, 3) int64)``."""
    from scipy import ndimage

    size = _voxel_size(voxel_size)
    mask = np.asarray(mask)
    if mask.ndim != 3:
        raise SegmentationError(f"the mask has shape {mask.shape}, not a 3D image (nz, ny, nx)")
    if mask.dtype != bool:
        labels = np.unique(mask[mask != 0])
        if labels.size > 1:
            raise SegmentationError(f"the mask holds {labels.size} labels ({_listed(labels)}), not one cell: "
                                    "select one with read_mask(path, label=...) or mask == label")
    mask = mask != 0
    count = int(mask.sum())
    if count == 0:
        raise SegmentationError("the mask is empty (every voxel is 0)")
    if count < MIN_VOXELS:
        raise SegmentationError(f"the cell has {count} voxels, fewer than {MIN_VOXELS}: too small for a surface "
                                "(is it the right label and voxel size?)")
    _single_cell(mask)
    touching = [f"{axis}={i}" for k, axis in enumerate("zyx") for i in (0, mask.shape[k] - 1)
                if np.take(mask, i, axis=k).any()]
    if touching:
        raise SegmentationError(f"the cell touches the image border at {', '.join(touching)} and is cut off there; "
                                "a cell must lie inside the image")
    try:
        sigma = size.max() / 3 if smoothing is None else float(smoothing)
    except (TypeError, ValueError):
        sigma = math.nan
    if not sigma >= 0 or not math.isfinite(sigma):
        raise SegmentationError(f"smoothing {smoothing!r} is not a length >= 0 in µm")
    if isinstance(taubin_iterations, bool) or not isinstance(taubin_iterations, int | np.integer) \
            or taubin_iterations < 0:
        raise SegmentationError(f"taubin_iterations {taubin_iterations!r} is not a whole number >= 0")

    # Crop to the cell, with room for the Gaussian's tails and an empty layer.
    pad = np.ceil(4 * sigma / size).astype(int) + 2
    box = ndimage.find_objects(mask.astype(np.uint8))[0]
    field = np.zeros(tuple(s.stop - s.start for s in box) + 2 * pad, dtype=np.float32)
    field[tuple(slice(p, -p) for p in pad)] = mask[box]
    if sigma > 0:
        field = ndimage.gaussian_filter(field, sigma / size, mode="constant")
    if field.max() <= 0.5:
        raise SegmentationError(f"smoothing {sigma:g} µm erases the cell (the smoothed mask stays below 0.5); "
                                "smooth less")
    origin = (np.array([s.start for s in box]) - pad) * size
    verts, faces = isosurface(field, 0.5, size, origin)
    verts = taubin_smooth(verts, faces, int(taubin_iterations))
    if keep_volume:
        verts = offset_to_volume(verts, faces, _filled_largest(mask).sum() * float(np.prod(size)))
    return verts, faces


def _single_cell(mask) -> np.ndarray:
    """The largest object of the boolean ``mask`` (voxels joined by a face,
    an edge or a corner); one sentence if a second object holds more than
    ``MAX_SECOND_OBJECT`` of its voxels (two cells, not a speck)."""
    from scipy import ndimage

    objects, count = ndimage.label(mask, structure=np.ones((3, 3, 3)))
    if count == 1:
        return mask
    sizes = np.bincount(objects.ravel())[1:]
    first, second = np.sort(sizes)[::-1][:2]
    if second > MAX_SECOND_OBJECT * first:
        raise SegmentationError(f"the mask holds {count} separate objects, the two largest of {first} and {second} "
                                f"voxels: more than one cell (a second object above {MAX_SECOND_OBJECT:g} of the "
                                "largest is not a speck); keep one cell, e.g. as a label mask with label = ...")
    return objects == 1 + int(np.argmax(sizes))


def _filled_largest(mask) -> np.ndarray:
    """The largest object of the mask (:func:`_single_cell`) with its
    cavities filled: the voxels the kept outer surface encloses."""
    from scipy import ndimage

    return ndimage.binary_fill_holes(_single_cell(mask))


def offset_to_volume(vertices, faces, volume, steps=3) -> np.ndarray:
    """The vertices moved along their (area-weighted) normals by one common
    distance δ so that the closed, outward-oriented surface encloses
    ``volume``: δ = (volume − V)/A, repeated ``steps`` times (V(δ) = V + Aδ +
    O(δ² A H), so each step squares the relative error)."""
    x = np.array(vertices, dtype=float)
    for _ in range(steps):
        v = x[faces]
        twice_area = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        normal = np.zeros_like(x)
        for k in range(3):
            np.add.at(normal, faces[:, k], twice_area)
        normal /= np.linalg.norm(normal, axis=1)[:, None]
        area = 0.5 * float(np.linalg.norm(twice_area, axis=1).sum())
        x += (volume - enclosed_volume(x, faces)) / area * normal
    return x


def isosurface(values, level, spacing, origin=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """The closed surface ``values = level`` of a 3D array sampled on a grid
    of ``spacing = (dz, dy, dx)`` whose first point ``[0, 0, 0]`` is at
    ``origin = (z0, y0, x0)``, ``values > level`` inside: marching cubes,
    the surface enclosing the largest volume, checked closed, oriented
    outward.  Returns ``(vertices (n, 3), x y z; faces (m, 3) int64)``."""
    from skimage import measure

    verts, faces, _, _ = measure.marching_cubes(values, level, spacing=tuple(spacing), allow_degenerate=False)
    verts = (verts + np.asarray(origin, dtype=float))[:, ::-1].astype(np.float64)  # (z, y, x) → (x, y, z)
    verts, faces = _largest_surface(verts, faces.astype(np.int64))
    _check_closed(faces)
    if enclosed_volume(verts, faces) < 0:
        faces = faces[:, ::-1].copy()
    return verts, faces


def enclosed_volume(vertices, faces) -> float:
    """The volume enclosed by a closed triangulated surface, by the divergence
    theorem, Σ v₀·(v₁ × v₂)/6: positive when the faces are oriented outward."""
    return float(_face_volumes(vertices, faces).sum())


def _face_volumes(vertices, faces) -> np.ndarray:
    """v₀·(v₁ × v₂)/6 of each face: the signed volume of its cone from the origin."""
    v = np.asarray(vertices, dtype=float)[faces]
    return np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])) / 6


def _adjacency(faces, n):
    """The symmetric vertex adjacency (edges of the faces), scipy CSR."""
    from scipy import sparse

    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    graph = sparse.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()
    graph = graph + graph.T
    graph.data[:] = 1.0
    return graph


def _largest_surface(verts, faces):
    """The connected surface enclosing the largest volume, its vertices renumbered."""
    from scipy.sparse import csgraph

    count, component = csgraph.connected_components(_adjacency(faces, len(verts)), directed=False)
    if count > 1:
        volumes = np.abs(np.bincount(component[faces[:, 0]], weights=_face_volumes(verts, faces), minlength=count))
        keep = int(np.argmax(volumes))
        log.info("kept the largest of %d surfaces of the mask (%.4g µm³); the others enclose %.4g µm³ in all",
                 count, volumes[keep], volumes.sum() - volumes[keep])
        faces = faces[component[faces[:, 0]] == keep]
    used, faces = np.unique(faces, return_inverse=True)
    return verts[used], faces.reshape(-1, 3).astype(np.int64)


def _check_closed(faces):
    """Every edge in two faces, once in each direction (closed, consistently oriented)."""
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, count = np.unique(directed, axis=0, return_counts=True)
    undirected, shared = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    bad = int((shared != 2).sum()) + int((count != 1).sum())
    if bad:
        raise SegmentationError(f"the surface of the mask is not closed and consistently oriented ({bad} edges of "
                                f"{len(undirected)} are not shared by two faces in opposite directions); "
                                "smooth the mask more")


def taubin_smooth(vertices, faces, iterations, lam=TAUBIN_LAMBDA, mu=TAUBIN_MU) -> np.ndarray:
    """``iterations`` Taubin pairs of umbrella-Laplacian steps on the
    vertices, x ← x + λ Δx then x ← x + μ Δx (μ < -λ < 0: the second step
    inflates back what the first shrinks; μ = 0 is plain Laplacian smoothing,
    which shrinks the surface), with Δx the mean of a vertex's neighbours
    minus the vertex."""
    x = np.array(vertices, dtype=float)
    if iterations == 0:
        return x
    graph = _adjacency(faces, len(x))
    mean = graph.multiply(1.0 / np.asarray(graph.sum(axis=1))).tocsr()
    for _ in range(iterations):
        for factor in (lam, mu):
            x += factor * (mean @ x - x)
    return x
