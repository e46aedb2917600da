"""gmsh → DOLFINx meshes, cached by their parameters.

The mesh of a :mod:`fibrousx.geometry` object is generated once on rank 0
into ``CACHE/<Type>-<hash>.msh``, converted once (rank 0, gmsh alone) into
XDMF/HDF5 beside it (:func:`convert`: ``<Type>-<hash>-x<converter>.xdmf``
and ``.h5``, ``<converter>`` the hash of the converter's source, so a changed
converter never reuses a stale file; a file that does not open as XDMF/HDF5
is converted again),
and read from that on the communicator, every rank reading its own share of
cells and nodes (:func:`read`), so that no rank holds the whole mesh.  The
file keeps gmsh's node and element order, so ``input_global_indices``,
``original_cell_index`` and the tags are those of the ``.msh``
(:mod:`fibrousx.input_order`, :mod:`fibrousx.solutions`).  The hash covers every parameter, the gmsh version and the
source of the builder (the geometry's classes and :func:`generate`), so a
changed builder never reuses a stale mesh.  ``CACHE`` is
``$FIBROUSX_MESH_CACHE``, else ``$XDG_CACHE_HOME/fibrousx/meshes`` (default
``~/.cache/fibrousx/meshes``): never inside the checkout.

Folders in ``PINNED`` hold fixed meshes (the tests' committed ``meshes/``),
found by the parameters alone, ``<Type>-<parameter hash>.msh``, before the
cache: their numbers do not move with the gmsh version.  Their conversions go
to the cache, named by the hash of the ``.msh`` file's content.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from mpi4py import MPI

if TYPE_CHECKING:  # at run time meshing needs neither (gmsh alone writes meshes)
    import dolfinx.mesh

    from fibrousx.geometry import Geometry


def default_cache() -> Path:
    """Where generated meshes are kept (see the module docstring)."""
    if os.environ.get("FIBROUSX_MESH_CACHE"):
        return Path(os.environ["FIBROUSX_MESH_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "fibrousx" / "meshes"


CACHE = default_cache()
#: Folders of fixed meshes searched (by parameter hash) before the cache.
PINNED: list[Path] = []


@dataclass
class Mesh:
    """A mesh with its tags, its physical groups (name → (dimension, tag), as
    stored in the file) and the geometry it came from."""

    mesh: dolfinx.mesh.Mesh
    cell_tags: dolfinx.mesh.MeshTags
    facet_tags: dolfinx.mesh.MeshTags
    physical_groups: dict[str, tuple[int, int]]
    geometry: Geometry
    path: Path

    def tag(self, name) -> int:
        """The facet tag of the boundary of that physical name in the file."""
        fdim = self.mesh.topology.dim - 1
        dim, tag = self.physical_groups.get(name, (-1, -1))  # no dimension -1: not a boundary
        if dim != fdim:
            named = sorted(n for n, (d, _) in self.physical_groups.items() if d == fdim)
            raise KeyError(f"{self.path.name} has no boundary named {name!r}; its boundaries are {', '.join(named)}")
        return tag

    def facets(self, name):
        """Indices of the local facets of the named boundary."""
        return self.facet_tags.find(self.tag(name))

    def statistics(self) -> dict:
        m = self.mesh
        tdim = m.topology.dim
        comm = m.comm
        return {
            "cells": comm.allreduce(m.topology.index_map(tdim).size_local, op=MPI.SUM),
            "vertices": m.geometry.index_map().size_global,
            "cell_type": m.topology.cell_name(),
            "geometry_order": self.geometry.order,
            "h_cell": self.geometry.h_cell,
            "file": str(self.path),
        }


def _hash(data) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def builder_hash(geometry) -> str:
    """Hash of the code that turns ``geometry`` into a mesh: the source of its
    classes (from :class:`~fibrousx.geometry.Geometry` down) and of :func:`generate`."""
    from fibrousx.geometry import Geometry

    classes = [c for c in type(geometry).__mro__ if issubclass(c, Geometry)]
    return _hash([inspect.getsource(c) for c in classes] + [inspect.getsource(generate)])


def parameter_key(geometry) -> str:
    """Hash of the geometry's parameters alone (the name of a pinned mesh)."""
    return _hash(geometry.parameters())


def cache_key(geometry) -> str:
    """Hash of the parameters, the gmsh version and the builder's code."""
    import gmsh

    return _hash({**geometry.parameters(), "gmsh": gmsh.__version__, "builder": builder_hash(geometry)})


def generate(geometry, path: Path):
    """Run gmsh for ``geometry`` and write ``path`` atomically."""
    import gmsh

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.msh")
    gmsh.initialize(["-noenv"], readConfigFiles=False, interruptible=False)  # keep Ctrl-C a KeyboardInterrupt
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.add(type(geometry).__name__)
        geometry.build(gmsh)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.model.mesh.generate(geometry.dim)
        if geometry.order > 1:
            gmsh.model.mesh.setOrder(geometry.order)
            geometry.place_high_order_nodes(gmsh)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(tmp))
        os.replace(tmp, path)
    finally:
        gmsh.finalize()
        tmp.unlink(missing_ok=True)


#: XDMF topology names of DOLFINx's cells by (cell, nodes per cell)
_XDMF_TYPES = {("interval", 2): "PolyLine", ("interval", 3): "Edge_3", ("triangle", 3): "Triangle",
               ("triangle", 6): "Triangle_6", ("tetrahedron", 4): "Tetrahedron",
               ("tetrahedron", 10): "Tetrahedron_10"}
#: gmsh element type → (DOLFINx cell, nodes per cell, dimension)
_GMSH_TYPES = {1: ("interval", 2, 1), 8: ("interval", 3, 1), 2: ("triangle", 3, 2), 9: ("triangle", 6, 2),
               4: ("tetrahedron", 4, 3), 11: ("tetrahedron", 10, 3)}


def _marked_elements(model):
    """{gmsh element type: (nodes (n, k) from 0, physical tags (n,))} of the
    elements in physical groups, in the order DOLFINx's gmsh reader takes
    them (groups by (dimension, tag), then their entities)."""
    parts: dict[int, list] = {}
    for dim, tag in model.getPhysicalGroups():
        for entity in model.getEntitiesForPhysicalGroup(dim, tag):
            types, elements, nodes = model.mesh.getElements(dim, tag=entity)
            for kind, ids, conn in zip(types, elements, nodes):
                k = _GMSH_TYPES[int(kind)][1]
                parts.setdefault(int(kind), []).append((conn.reshape(-1, k).astype(np.int64) - 1,
                                                        np.full(len(ids), tag, dtype=np.int32)))
    return {kind: (np.concatenate([c for c, _ in p]), np.concatenate([t for _, t in p])) for kind, p in parts.items()}


def _vtk_order(cells, cell, k):
    """gmsh's node order within each cell → XDMF's (VTK's)."""
    from dolfinx import cpp

    kind = cpp.mesh.to_type(cell)
    dolfinx_order = cells[:, cpp.io.perm_gmsh(kind, k)]
    out = np.empty_like(dolfinx_order)
    out[:, cpp.io.perm_vtk(kind, k)] = dolfinx_order
    return out


def convert(msh: Path, xdmf: Path, gdim: int):
    """Write the gmsh mesh ``msh`` as XDMF (``xdmf``) with its HDF5 data
    (``xdmf`` with suffix ``.h5``): the nodes in gmsh's order, the cells
    and the tagged facets in the order of DOLFINx's gmsh reader, their
    physical tags, and the physical names in an Information element.  One
    process, gmsh alone (PETSc's HDF5 viewer writes the arrays); both files
    appear atomically."""
    import gmsh
    from petsc4py import PETSc

    gmsh.initialize(["-noenv"], readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(str(msh))
        tags, x, _ = gmsh.model.mesh.getNodes()
        x = x.reshape(-1, 3)[np.argsort(tags), :gdim]
        groups = {gmsh.model.getPhysicalName(d, t): (d, t) for d, t in gmsh.model.getPhysicalGroups()}
        elements = _marked_elements(gmsh.model)
    finally:
        gmsh.finalize()
    by_dim = {_GMSH_TYPES[kind][2]: kind for kind in elements}
    tdim = max(by_dim)
    pid = os.getpid()
    h5, tmp_h5, tmp_xdmf = xdmf.with_suffix(".h5"), xdmf.with_suffix(f".{pid}.h5"), xdmf.with_suffix(f".{pid}.xdmf")
    viewer = PETSc.Viewer().createHDF5(str(tmp_h5), "w", comm=MPI.COMM_SELF)
    grids = []

    def dataset(name, array):
        array = np.ascontiguousarray(array)
        if array.dtype.kind == "f":
            obj = PETSc.Vec().createWithArray(array.ravel(), bsize=array.shape[1], comm=MPI.COMM_SELF)
        else:
            obj = PETSc.IS().createGeneral(array.ravel().astype(PETSc.IntType), comm=MPI.COMM_SELF)
            if array.ndim == 2:
                obj.setBlockSize(array.shape[1])
        obj.setName(name)
        obj.view(viewer)
        obj.destroy()
        kind = 'NumberType="Float" Precision="8"' if array.dtype.kind == "f" else 'NumberType="Int"'
        return (f'<DataItem Dimensions="{" ".join(map(str, array.shape))}" {kind} Format="HDF">'
                f"{h5.name}:/{name}</DataItem>")

    geometry = dataset("geometry", x)
    geometry_type = "XY" if gdim == 2 else "XYZ"
    for name, dim in (("mesh", tdim), ("cell_tags", tdim), ("facet_tags", tdim - 1)):
        kind = by_dim.get(dim)
        if kind is None:
            continue
        cell, k, _ = _GMSH_TYPES[kind]
        cells, values = elements[kind]
        topology = dataset(f"{name}_topology", _vtk_order(cells, cell, k))
        if name == "mesh":
            grids.append(f'<Grid Name="mesh" GridType="Uniform"><Topology TopologyType="{_XDMF_TYPES[cell, k]}" '
                         f'NumberOfElements="{len(cells)}" NodesPerElement="{k}">{topology}</Topology>'
                         f'<Geometry GeometryType="{geometry_type}">{geometry}</Geometry></Grid>')
        else:
            grids.append(f'<Grid Name="{name}" GridType="Uniform"><xi:include xpointer="xpointer(/Xdmf/Domain/'
                         f'Grid[@Name=\'mesh\']/Geometry)"/><Topology TopologyType="{_XDMF_TYPES[cell, k]}" '
                         f'NumberOfElements="{len(cells)}" NodesPerElement="{k}">{topology}</Topology>'
                         f'<Attribute Name="{name}" AttributeType="Scalar" Center="Cell">'
                         f'{dataset(f"{name}_values", values[:, None])}</Attribute></Grid>')
    viewer.destroy()
    info = ET.Element("Information", Name="physical_groups", Value=json.dumps(groups))
    tmp_xdmf.write_text('<?xml version="1.0"?>\n<Xdmf Version="3.0" xmlns:xi="https://www.w3.org/2001/XInclude">'
                        f'<Domain>{ET.tostring(info, encoding="unicode")}{"".join(grids)}</Domain></Xdmf>\n')
    os.replace(tmp_h5, h5)
    os.replace(tmp_xdmf, xdmf)


def read(xdmf: Path, comm, gdim: int) -> tuple[dolfinx.mesh.Mesh, dolfinx.mesh.MeshTags, dolfinx.mesh.MeshTags,
                                               dict[str, tuple[int, int]]]:
    """(mesh, cell_tags, facet_tags, physical groups) from a file of
    :func:`convert`, each rank reading its share of cells and nodes; the
    mesh is partitioned as DOLFINx's gmsh reader partitions it (no ghost
    cells) and its tags are named as that reader's."""
    import basix.ufl
    import dolfinx.io
    import ufl

    from fibrousx import compat

    root = ET.parse(xdmf).getroot()
    info = root.find("Domain/Information[@Name='physical_groups']")
    groups = {name: (int(d), int(t)) for name, (d, t) in json.loads(info.get("Value", "") if info is not None
                                                                       else "{}").items()}
    with dolfinx.io.XDMFFile(comm, str(xdmf), "r") as f:
        cell, degree = f.read_cell_type("mesh")
        cells = f.read_topology_data("mesh")
        x = f.read_geometry_data("mesh")
        element = basix.ufl.element(basix.ElementFamily.P, cell.name, degree, basix.LagrangeVariant.equispaced,
                                    shape=(gdim,))
        msh = compat.create_mesh(comm, cells, np.ascontiguousarray(x[:, :gdim]), ufl.Mesh(element))
        tdim = msh.topology.dim
        tags = []
        for name, dim in (("cell_tags", tdim), ("facet_tags", tdim - 1)):
            msh.topology.create_connectivity(dim, tdim)
            msh.topology.create_connectivity(dim, 0)
            if root.find(f"Domain/Grid[@Name='{name}']") is not None:
                tags.append(f.read_meshtags(msh, name))
            else:
                tags.append(dolfinx.mesh.meshtags(msh, dim, np.empty(0, np.int32), np.empty(0, np.int32)))
    tags[0].name, tags[1].name = "Cell tags", "Facet tags"
    return msh, tags[0], tags[1], groups


def converter_hash() -> str:
    """The hash of :func:`convert`'s source and of the helpers it calls."""
    return _hash([inspect.getsource(f) for f in (convert, _marked_elements, _vtk_order)]
                 + [repr(sorted(_XDMF_TYPES.items()))])[:8]


def converted(msh: Path) -> Path:
    """The XDMF file of ``msh`` made by today's converter: beside it in the
    cache, or for a pinned mesh in the cache under the hash of its content."""
    stem = msh.stem if msh.parent == CACHE else f"{msh.stem}-{hashlib.sha256(msh.read_bytes()).hexdigest()[:16]}"
    return CACHE / f"{stem}-x{converter_hash()}.xdmf"


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def hdf5_whole(h5: Path) -> bool:
    """Whether ``h5`` starts with HDF5's signature and is at least as long as
    the end-of-file address its superblock records (versions 0–3 of the HDF5
    file format specification, §II.A): a file cut short after it was
    written (a full disk, a copy interrupted) is shorter than that."""
    with h5.open("rb") as f:
        head = f.read(64)
    if head[:8] != HDF5_SIGNATURE or len(head) < 16:
        return False
    version = head[8]
    if version in (0, 1):
        offsets, start = head[13], 24 + 4 * version
    elif version in (2, 3):
        offsets, start = head[9], 12
    else:
        return True  # a later format: the signature is all we can check
    base, _, eof = (int.from_bytes(head[start + k * offsets:start + (k + 1) * offsets], "little") for k in range(3))
    return h5.stat().st_size >= base + eof


def readable(xdmf: Path) -> bool:
    """Whether ``xdmf`` and its HDF5 file are whole: the XML parses, holds the
    mesh grid, and the data file passes :func:`hdf5_whole`.  A conversion
    writes to a temporary name and renames it, so a killed one leaves
    nothing under the final name; this catches files damaged since (cut
    short, overwritten), which are converted again rather than read
    collectively, where one rank's error would hang the others."""
    try:
        whole = ET.parse(xdmf).getroot().find("Domain/Grid[@Name='mesh']") is not None
        return whole and hdf5_whole(xdmf.with_suffix(".h5"))
    except (OSError, ET.ParseError):
        return False


def mesh_file(geometry) -> Path:
    """The ``.msh`` file of ``geometry``: a pinned one, else the cache's
    (which may not exist yet)."""
    name = type(geometry).__name__
    pinned = [d / f"{name}-{parameter_key(geometry)}.msh" for d in PINNED]
    return next((p for p in pinned if p.exists()), CACHE / f"{name}-{cache_key(geometry)}.msh")


def files(geometry) -> tuple[Path, Path]:
    """The ``.msh`` file of ``geometry`` and its XDMF conversion, made
    (gmsh, then :func:`convert`) where missing; one process."""
    path = mesh_file(geometry)
    if not path.exists():
        generate(geometry, path)
    xdmf = converted(path)
    if not readable(xdmf):
        xdmf.parent.mkdir(parents=True, exist_ok=True)
        convert(path, xdmf, geometry.dim)
    return path, xdmf


def mesh(geometry, comm=MPI.COMM_WORLD) -> Mesh:
    """The (cached) mesh of ``geometry`` on ``comm``: generated and converted
    on rank 0 when missing (:func:`files`), then read on every rank
    (:func:`read`)."""
    error, made = None, None
    if comm.rank == 0:
        try:
            made = files(geometry)
        except Exception as exc:  # reported on every rank below
            error = f"mesh generation failed for {geometry.parameters()}: {exc}"
    error, made = comm.bcast((error, made), root=0)
    if error or made is None:
        raise RuntimeError(error)
    return Mesh(*read(made[1], comm, gdim=geometry.dim), geometry, made[0])
