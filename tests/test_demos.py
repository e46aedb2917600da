"""The demos are part of the documentation: each runs in quick mode, its own
assertions (the physics it teaches) hold, and it writes its picture.  The
matrix, substrate, own-cell and inverse demos also run under mpirun -n 2."""

import runpy
import sys
from pathlib import Path

import pytest
from mpi4py import MPI

DEMOS = Path(__file__).resolve().parent.parent / "demos"
PARALLEL = {"demo_cell_in_matrix.py": "profiles.png", "demo_substrate.py": "sensing_distance.png",
            "demo_own_cell.py": "slice.png", "demo_inverse.py": "beads.png"}
SERIAL = {"demo_fibrous_law.py": "curves.png", "demo_network.py": "network.png"}


def shared_dir(tmp_path_factory, name):
    """One folder for every rank (rank 0's)."""
    comm = MPI.COMM_WORLD
    return Path(comm.bcast(str(tmp_path_factory.mktemp(name)) if comm.rank == 0 else None, root=0))


def run_demo(name, out, monkeypatch):
    monkeypatch.setattr(sys, "argv", [name, "--out", str(out)])
    runpy.run_path(str(DEMOS / name), run_name="__main__")


def test_every_demo_is_tested():
    assert {p.name for p in DEMOS.glob("demo_*.py")} == set(PARALLEL) | set(SERIAL)


@pytest.mark.mpi
@pytest.mark.parametrize("name", sorted(PARALLEL))
def test_demo_in_parallel(name, tmp_path_factory, monkeypatch):
    out = shared_dir(tmp_path_factory, name.removesuffix(".py"))
    run_demo(name, out, monkeypatch)
    MPI.COMM_WORLD.barrier()
    assert (out / PARALLEL[name]).stat().st_size > 10_000


@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="networks are solved on one process")
@pytest.mark.parametrize("name", sorted(SERIAL))
def test_demo(name, tmp_path, monkeypatch):
    run_demo(name, tmp_path / "out", monkeypatch)
    assert (tmp_path / "out" / SERIAL[name]).stat().st_size > 10_000
