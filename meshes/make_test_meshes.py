"""Regenerate the small committed meshes of the tolerance tests.

    stack/run python3 meshes/make_test_meshes.py

writes ``<Type>-<parameter hash>.msh`` (gmsh ASCII 4.1) for each geometry of
:data:`GEOMETRIES` and ``manifest.json``, which records for each file its
parameters, the gmsh version and the hash of the builder's code it was made
with (:func:`fibrousx.meshing.builder_hash`).  tests/test_geometry_and_cases.py
fails when the builder has changed since (run this script again then): the
tests find these meshes by their parameters (``meshing.PINNED``), so their
numbers do not move with the gmsh version.
"""

import json
import sys
from pathlib import Path

from fibrousx import meshing
from fibrousx.geometry import AxisymmetricCell, OctantCell

HERE = Path(__file__).resolve().parent


def shell(L, h, growth):
    """A spherical cell in a spherical shell: axisymmetric quarter annulus, curved
    boundaries of second order (for P2)."""
    return AxisymmetricCell(L=L, outer="sphere", order=2, h_cell=h, growth=growth)


#: Every mesh the tolerance tests run on (tests/test_cells.py, tests/test_mpi.py).
GEOMETRIES = [
    shell(20.0, 0.4, 0.8), shell(20.0, 0.2, 0.4), shell(20.0, 0.1, 0.2),  # mesh convergence, finite strain
    shell(50.0, 0.1, 0.2),  # App. C and E exponents
    shell(10.0, 0.1, 0.2),  # Lamé
    OctantCell(L=4.0, outer="sphere", order=2, h_cell=0.35, growth=0.5, h_max=1.0),  # 3D, MPI
]


def main():
    import gmsh

    manifest = {}
    for geometry in GEOMETRIES:
        name = f"{type(geometry).__name__}-{meshing.parameter_key(geometry)}.msh"
        meshing.generate(geometry, HERE / name)
        manifest[name] = {"parameters": geometry.parameters(), "gmsh": gmsh.__version__,
                          "builder": meshing.builder_hash(geometry)}
        print(f"{name}: {(HERE / name).stat().st_size / 1e3:.0f} kB", file=sys.stderr)
    (HERE / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
