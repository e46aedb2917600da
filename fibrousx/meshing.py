"""gmsh → DOLFINx meshes, cached by their parameters.

The mesh of a :mod:`fibrousx.geometry` object is generated once on rank 0
into ``meshes/cache/<Type>-<hash>.msh`` (the hash covers every parameter and
the gmsh version) and read back, partitioned, on the communicator.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

from mpi4py import MPI

CACHE = Path(os.environ.get("FIBROUSX_MESH_CACHE", Path(__file__).resolve().parents[1] / "meshes" / "cache"))


@dataclass
class Mesh:
    """A mesh with its tags and the geometry it came from."""

    mesh: object
    cell_tags: object
    facet_tags: object
    geometry: object
    path: Path

    def facets(self, name):
        """Indices of the local facets of the named boundary."""
        return self.facet_tags.find(self.geometry.TAGS[name])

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


def _key(geometry) -> str:
    import gmsh

    text = json.dumps({**geometry.parameters(), "gmsh": gmsh.__version__}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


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
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(tmp))
        os.replace(tmp, path)
    finally:
        gmsh.finalize()
        tmp.unlink(missing_ok=True)


def mesh(geometry, comm=MPI.COMM_WORLD) -> Mesh:
    """The (cached) mesh of ``geometry`` on ``comm``."""
    from fibrousx import compat

    path = CACHE / f"{type(geometry).__name__}-{_key(geometry)}.msh"
    error = None
    if comm.rank == 0 and not path.exists():
        try:
            generate(geometry, path)
        except Exception as exc:  # reported on every rank below
            error = f"mesh generation failed for {geometry.parameters()}: {exc}"
    error = comm.bcast(error, root=0)
    if error:
        raise RuntimeError(error)
    m, cell_tags, facet_tags = compat.read_msh(path, comm, gdim=geometry.dim)
    return Mesh(m, cell_tags, facet_tags, geometry, path)
