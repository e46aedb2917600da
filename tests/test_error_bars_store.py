"""The mesh-family store reads a member back only if today's code made it
(fibrousx.studies.member_key): a member finished before a change of the
solver or of a measure is solved again, not mixed with a finest member
solved today, and is removed from the store.  Synthetic members written
into a store; no solve."""

from fibrousx import gridconvergence as gc
from fibrousx import studies
from fibrousx.case import Case
from fibrousx.results import Failed, source_digest, write_json

CELL = {"schema": 2, "name": "sphere",
        "geometry": {"type": "AxisymmetricCell", "R": 1.0, "alpha": 0.0, "L": 20.0, "h_cell": 0.1, "growth": 0.25},
        "material": {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0, "lambda_c": 1.04, "m": 30.0},
        "loading": {"volume_contraction": 0.15, "beta": 0.0}}


def test_a_member_made_by_other_code_is_not_read_back(tmp_path, monkeypatch):
    """Two members finished by today's code are read back (X_t 9 and 9.5
    with the finest 8.5); once the code changes (another source digest) the
    same folders are not this code's members: the family asks the sweep
    for new ones (here a sweep that runs nothing, so the family has no
    result) instead of returning the old numbers."""
    out = tmp_path / "fig3"
    store = studies.family_store(out)
    for f, X_t in zip(gc.FACTORS[1:], (9.0, 9.5)):
        member = gc.scaled_case(CELL, f)
        write_json(store / studies.member_key(member) / "results.json",
                   {"status": "converged", "case_hash": Case.from_dict(member).hash(), "measures": {"X_t_over_R": X_t}})
    finest = studies.Solved("sphere", "", {}, CELL, {"status": "converged", "measures": {"X_t_over_R": 8.5}})
    asked = []
    monkeypatch.setattr("fibrousx.sweep.run", lambda study, folder: asked.append([c["name"] for c in study["cases"]]))

    today = studies.family_members({"sphere": finest}, out)["sphere"]
    assert [m.measures["X_t_over_R"] for m in today] == [8.5, 9.0, 9.5]

    old = sorted(p.name for p in store.iterdir() if p.is_dir())
    (store / "notes").mkdir()  # not a member: kept
    monkeypatch.setattr(studies, "source_digest", lambda: "0123456789abcdef")  # another fibrousx
    changed = studies.family_members({"sphere": finest}, out)["sphere"]
    assert isinstance(changed, Failed) and "mesh family" in changed.failed
    assert len(asked) == 2 and not set(asked[1]) & set(asked[0])  # new folders for both members
    # the members of the other code are never read back again: removed (before, the store kept them)
    assert len(old) == 2 and sorted(p.name for p in store.iterdir()) == ["notes"]


def test_the_member_key_carries_the_source_digest():
    """The member's folder ends with the digest of every .py file of fibrousx
    (the solver, the laws, the measures, the studies): 16 hex digits, stable
    within a process."""
    key = source_digest()
    assert len(key) == 16 and int(key, 16) >= 0 and source_digest() == key
    assert studies.member_key(CELL).endswith("-" + key)


def test_an_unreadable_store_is_not_pruned_and_not_a_failure(tmp_path, monkeypatch, caplog):
    """prune_store runs on rank 0 alone, so an OSError there (an unreadable
    store) is a warning, not an error that would stop rank 0 while the
    others go on."""
    import logging
    from pathlib import Path

    store = tmp_path / "mesh_family"
    store.mkdir()

    def unreadable(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "iterdir", unreadable)
    with caplog.at_level(logging.WARNING, logger="fibrousx.studies"):
        assert studies.prune_store(store) == []
    assert "cannot look for stale mesh-family members" in caplog.text
