"""Reading a large mesh: gmsh's .msh through rank 0 (DOLFINx's gmsh reader,
which distributes from rank 0) against the converted XDMF/HDF5 read by every
rank (fibrousx.meshing.read): time and peak memory per rank.

    stack/run mpirun -n 2 python3 benchmarks/bench_mesh_read.py octant --h 0.05 --via msh
    stack/run mpirun -n 2 python3 benchmarks/bench_mesh_read.py octant --h 0.05 --via xdmf

One reader per process (peak memory is a process's high-water mark): run
it once per ``--via``.  The mesh comes from the mesh cache (made there if
missing, before the measurement, without reading it); the resident set is
printed before the read (imports) and at its peak.
"""

from __future__ import annotations

import argparse
import resource
import time

from bench_3d import geometry_of
from mpi4py import MPI

from fibrousx import compat, meshing


def rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("case", choices=("octant", "box", "protrusion"))
    p.add_argument("--h", type=float, default=None)
    p.add_argument("--via", choices=("msh", "xdmf"), required=True)
    args = p.parse_args()
    comm = MPI.COMM_WORLD
    geo = geometry_of(args.case, args.h).nondimensional()
    path, xdmf = comm.bcast(meshing.files(geo) if comm.rank == 0 else None)  # made where missing, not read
    before = comm.gather(rss_mib())
    comm.barrier()
    t0 = time.perf_counter()
    if args.via == "msh":
        mesh = compat.read_msh(path, comm, gdim=geo.dim)[0]
    else:
        mesh = meshing.read(xdmf, comm, gdim=geo.dim)[0]
    seconds = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
    peak = comm.gather(rss_mib())
    cells = comm.allreduce(mesh.topology.index_map(mesh.topology.dim).size_local)
    if comm.rank == 0:
        print(f"{args.case} h {args.h}: {cells} cells, {mesh.geometry.index_map().size_global} nodes, read via "
              f"{args.via} on {comm.size} rank(s) in {seconds:.1f} s; resident set before the read "
              f"{', '.join(f'{m:.0f}' for m in before)} MiB, peak {', '.join(f'{m:.0f}' for m in peak)} MiB "
              f"(rank 0 first)")


if __name__ == "__main__":
    main()
