"""The field control's bookkeeping: when the α continuation stops
(fibrousx.inverse.regularisation) and the checkpoint's cost and failure
(fibrousx.inverse.checkpoint)."""

import json

import numpy as np
import pytest
from mpi4py import MPI

from fibrousx.errors import UserError
from fibrousx.inverse import checkpoint
from fibrousx.inverse.regularisation import MAX_WEIGHTS, MIN_LCURVE_POINTS, choose, next_weight


def continuation(chi2, target, alpha0=1.0):
    """The path next_weight walks for a model whose χ² at α is ``chi2(α)``
    (the regularisation falling as α grows)."""
    path = []
    while (a := next_weight(path, alpha0, target)) is not None:
        path.append({"alpha": a, "chi2": chi2(a), "regularisation": 1.0 / (1.0 + a)})
    return path


def test_a_misspecified_model_stops_when_chi2_stops_falling():
    """σ given but χ² levels off at 3 τ N (χ² = 3N (1 + 10 α): the model
    cannot fit to the noise level): the continuation ends as soon as it has
    the L-curve's MIN_LCURVE_POINTS weights, since χ²'s limit extrapolated
    from the last three (exact here) is 3 τ N, not after all MAX_WEIGHTS;
    the choice is the L-curve's and the criterion in results.json says why."""
    N = 300.0
    path = continuation(lambda a: 3 * N * (1 + 10 * a), N)
    assert len(path) == MIN_LCURVE_POINTS < MAX_WEIGHTS, len(path)
    index, why = choose(path, N)
    assert why.startswith("L-curve") and f"stopped after {MIN_LCURVE_POINTS} weights" in why, why
    assert "extrapolated from the last three weights, 900, lies above τ N" in why and 0 < index < len(path)


@pytest.mark.parametrize("floor, rate, weights", [(0.5, 0.1, 5), (0.995, 0.6, 7)])
def test_a_model_that_fits_still_takes_the_discrepancy_principle(floor, rate, weights):
    """χ² = N (floor + 0.1 rate^k) at the k-th weight, levelling off below τ
    N: the search goes on until it brackets τ N and stops within the
    discrepancy tolerance, chosen by the principle — also when χ² falls by
    under 1 % per weight on the way (floor 0.995), where a plateau rule
    would have given up above τ N."""
    N = 300.0
    path = continuation(lambda a: N * (floor + 0.1 * rate ** (-2 * np.log10(a))), N)
    index, why = choose(path, N)
    assert why.startswith("discrepancy principle") and abs(path[index]["chi2"] / N - 1) < 0.02, why
    assert len(path) == weights, [e["chi2"] / N for e in path]


KEY = {"case": "c", "beads": "b", "options": "o"}


def state(history, m):
    return {"fingerprint": KEY, "alpha0": 1.0, "path": [], "history": history, "current": {"alpha": 1.0},
            "ms": np.zeros((0, len(m))), "drifts": np.zeros((0, 3)), "m": m, "drift": np.zeros(3)}


def test_checkpoint_appends_the_history(tmp_path):
    """100 iterations: the state file keeps one size (the history is
    appended to its own file, one line per iteration, not rewritten), and
    read gives back the whole history; a resumed writer rewrites the
    history once, to what the state records."""
    where = tmp_path / ".out.checkpoint.npz"
    coordinates = np.random.default_rng(0).random((40, 4))
    m = np.arange(40.0)
    writer, history, sizes = checkpoint.Writer(where, coordinates, MPI.COMM_SELF), [], []
    for k in range(100):
        history.append({"alpha": 1.0, "iteration": k + 1, "J": 1.0 / (k + 1), "chi2": 2.0, "regularisation": 0.1})
        writer.write(state(history, m))
        sizes.append(where.stat().st_size)
    grown = checkpoint.history_path(where).stat().st_size
    # measured: 3 484 to 3 492 bytes (the history length's digits), while the history grew to 8 790 bytes
    assert sizes[-1] - sizes[0] <= 8 and grown > 8000, (sizes[0], sizes[-1], grown)
    assert len(checkpoint.history_path(where).read_text().splitlines()) == 100
    back = checkpoint.read(where, KEY, coordinates[::-1])
    assert back["history"] == history and np.array_equal(back["m"], m[::-1])
    with open(checkpoint.history_path(where), "a") as fh:  # a run stopped between its two writes
        fh.write(json.dumps({"iteration": 101}) + "\n")
    resumed = checkpoint.read(where, KEY, None)
    assert resumed["history"] == history
    checkpoint.Writer(where, coordinates, MPI.COMM_SELF, resumed["history"])
    assert len(checkpoint.history_path(where).read_text().splitlines()) == 100
    # Another inversion's checkpoint is refused, naming what differs.
    with pytest.raises(UserError, match=r"another inversion \(the bead file differs\); run without --resume"):
        checkpoint.read(where, KEY | {"beads": "x"}, None)
    with pytest.raises(UserError, match=r"\(the case differs, the options differ: α, --rotation or the surface"):
        checkpoint.read(where, {"case": "y", "beads": "b", "options": "z"}, None)
    writer.write(state(history, m) | {"fingerprint": "0123abcd"})  # an older fibrousx's single hash
    with pytest.raises(UserError, match="was written by an older version of fibrousx"):
        checkpoint.read(where, KEY, None)
    checkpoint.history_path(where).unlink()
    with pytest.raises(UserError, match="its history .out.checkpoint.history is missing"):
        checkpoint.read(where, KEY, None)
    checkpoint.remove(where)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.mpi
def test_an_unwritable_checkpoint_is_one_sentence_on_every_rank(tmp_path_factory, capsys):
    """The checkpoint's temporary file cannot be created (a folder stands in
    its way, as a full disk would refuse it; root ignores permissions): every
    rank ends with exit 2 and one sentence naming the file, none hangs."""
    from pathlib import Path

    from test_inverse import shell
    from test_inverse_field import TOML, bead_file

    from fibrousx.cli import main

    comm = MPI.COMM_WORLD
    folder = Path(comm.bcast(str(tmp_path_factory.mktemp("unwritable")) if comm.rank == 0 else None, root=0))
    x = shell(40)
    if comm.rank == 0:
        (folder / "case.toml").write_text(TOML)
        bead_file(folder / "b.csv", x, 0.01 * x)
        (folder / ".out.checkpoint.npz.tmp").mkdir()
    comm.barrier()
    code = main(["invert", str(folder / "case.toml"), "--beads", str(folder / "b.csv"), "--control", "field",
                 "--alpha", "1e-3", "--max-iterations", "3", "--out", str(folder / "out")])
    err = capsys.readouterr().err
    assert code == 2, err
    if comm.rank == 0:
        assert err.count("\n") == 1 and f"cannot write the checkpoint {folder / '.out.checkpoint.npz'}" in err, err
    assert not (folder / "out").exists()
