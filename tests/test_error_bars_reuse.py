"""Mesh-family members are solved once: a repeated (or resumed) estimate
reads a finished member back from the store instead of solving it again,
two cases of the same parameters (two studies' names for one case) share
their family, and a changed case gets members of its own."""

import math

import numpy as np

from fibrousx import gridconvergence as gc
from fibrousx import studies
from fibrousx.results import equal

SPHERE = {"name": "sphere", "geometry": {"type": "AxisymmetricCell", "a": 1.0, "b": 1.0, "L": 6.0, "h_cell": 0.2,
                                         "growth": 0.3, "h_max": 2.0},
          "material": {"type": "NeoHookean", "E_b": 1.0, "nu": 0.3}, "loading": {"strain": 0.1},
          "boundaries": {"outer_r": "roller", "outer_z": "roller"}}


def u_at_2R(s):
    prof = s.measures["profile_r"]
    return {"u": float(np.interp(2.0, prof["X_over_R"], prof["u_over_u0"]))}


def stamps(store):
    """(member folder, mtime of its results.json) of every member in the store."""
    return {p.parent.name: p.stat().st_mtime_ns for p in store.glob("*/results.json")}


def test_a_finished_member_is_read_back_and_a_shared_case_solved_once(tmp_path):
    """Neo-Hookean sphere, u/u0 at 2R on h_cell, growth, h_max = (0.2, 0.3,
    2) × (1, √2, 2): the first estimate solves the two coarser members (two
    results.json in the store), a repeat under another name (Fig. 4's
    reference is Fig. 3's α = 2/3, β = 1 corner) solves nothing (the same
    files, untouched) and gives the same record; a case of another strain
    adds two members of its own.  A member's folder is its case hash and
    mesh key."""
    out = tmp_path / "study"
    store = studies.family_store(out)
    finest = studies.solve_case("sphere", "", {}, SPHERE, tmp_path / "sphere")
    assert finest.converged
    first = studies.mesh_families({"sphere": finest}, out, u_at_2R, band=(0.5, 4.0))["sphere"]["u"]
    solved = stamps(store)
    assert set(solved) == {studies.member_key(gc.scaled_case(SPHERE, f)) for f in (math.sqrt(2), 2.0)}
    again = studies.mesh_families({"reference": studies.Solved("reference", "", {}, {**SPHERE, "name": "reference"},
                                                                finest.results)}, out, u_at_2R, band=(0.5, 4.0))
    assert stamps(store) == solved  # nothing solved again
    assert equal(again["reference"]["u"], first)
    other = {**SPHERE, "loading": {"strain": 0.05}}
    studies.mesh_families({"other": studies.solve_case("other", "", {}, other, tmp_path / "other")}, out, u_at_2R,
                          band=(0.5, 4.0))
    assert len(stamps(store)) == 4 and all(stamps(store)[k] == t for k, t in solved.items())
