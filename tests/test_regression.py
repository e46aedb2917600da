"""The regression checkpoint (tests/regression/checkpoint.py): every shipped
study's base case and every geometry kind re-meshed and re-solved gives the
recorded mesh and displacements.  Each case takes 4–10 s here (JIT cached)."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "regression"))
import checkpoint  # noqa: E402

RECORDED = json.loads(checkpoint.FILE.read_text())


def test_every_case_is_recorded():
    assert sorted(RECORDED) == sorted(checkpoint.case_dicts())


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_same_mesh_same_fields(name):
    from fibrousx import measures

    problem = checkpoint.solve(checkpoint.case_dicts()[name])
    want = RECORDED[name]
    if checkpoint.mesh_hash(problem.mesh.mesh) != want["mesh_hash"]:
        problem.solver.destroy()
        if checkpoint.gmsh_version() != want["gmsh"]:  # sid's gmsh 4.15.2 meshes the full box differently
            pytest.skip(f"recorded with gmsh {want['gmsh']}, this is {checkpoint.gmsh_version()}: another mesh")
        pytest.fail(f"{name}: the same gmsh ({want['gmsh']}) made another mesh: the geometry changed")
    u = measures.point_values(problem.u, np.array(want["points"]))
    problem.solver.destroy()
    # measured: 0.0 (a re-solve on the same mesh is bitwise equal); tolerance 1e-8 of the largest
    # displacement, the bound a redesign of the geometry layer must keep
    ref = np.array(want["u"])
    assert np.max(np.abs(u - ref)) <= 1e-8 * np.max(np.abs(ref))
