"""gmsh → DOLFINx meshes, cached by their parameters.

The mesh of a :mod:`fibrousx.geometry` object is generated once on rank 0
into ``CACHE/<Type>-<hash>.msh`` and read back, partitioned, on the
communicator.  The hash covers every parameter, the gmsh version and the
source of the builder (the geometry's classes and :func:`generate`), so a
changed builder never reuses a stale mesh.  ``CACHE`` is
``$FIBROUSX_MESH_CACHE``, else ``$XDG_CACHE_HOME/fibrousx/meshes`` (default
``~/.cache/fibrousx/meshes``): never inside the checkout.

Folders in ``PINNED`` hold fixed meshes (the tests' committed ``meshes/``),
found by the parameters alone, ``<Type>-<parameter hash>.msh``, before the
cache: their numbers do not move with the gmsh version.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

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


def mesh(geometry, comm=MPI.COMM_WORLD) -> Mesh:
    """The (cached) mesh of ``geometry`` on ``comm``."""
    from fibrousx import compat

    name = type(geometry).__name__
    pinned = [d / f"{name}-{parameter_key(geometry)}.msh" for d in PINNED]
    path = next((p for p in pinned if p.exists()), CACHE / f"{name}-{cache_key(geometry)}.msh")
    error = None
    if comm.rank == 0 and not path.exists():
        try:
            generate(geometry, path)
        except Exception as exc:  # reported on every rank below
            error = f"mesh generation failed for {geometry.parameters()}: {exc}"
    error = comm.bcast(error, root=0)
    if error:
        raise RuntimeError(error)
    return Mesh(*compat.read_msh(path, comm, gdim=geometry.dim), geometry, path)
