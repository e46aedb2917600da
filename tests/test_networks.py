"""Discrete fibre networks (App. A): sizing, random-network statistics,
pruning, beams against closed forms and the elastica, a lattice against its
affine moduli, window tests, bad input."""

import math

import numpy as np
import pytest

from fibrousx.network import graph, loading, measures
from fibrousx.network.beam import BeamSection
from fibrousx.network.sizing import Concentration, NetworkError

# --- sizing and statistics (numpy only) -------------------------------------------------

def test_concentration_inverts_appendix_a():
    """App. A: r = √(V_g ρ_c v_c / (π L_tot)) with L_tot = ρ_L V_g gives back r."""
    c = Concentration(rho_c=3.0)
    V_g = 1e9  # µm³
    L_tot = c.length_per_volume * V_g
    assert math.sqrt(V_g * 3.0e-3 * 0.73 / (math.pi * L_tot)) == pytest.approx(0.25, rel=1e-12)
    assert c.length_per_area == pytest.approx(c.length_per_volume * c.thickness)
    # mesh size falls as ρ_c^(−1/2)
    assert Concentration(rho_c=4 * 3.0).mesh_size == pytest.approx(c.mesh_size / 2)


def test_random_network_statistics_match_random_lines():
    """Pooled over 20 seeds: fibre length per area ρ_A, crosslinks per area
    ρ_A²/π and mean segment length π/(2ρ_A) of random straight fibres.
    Measured −1.3 %, −2.0 %, +1.6 % (sampling: 20 windows of 120 fibres);
    tolerances 3 %, 5 %, 5 %."""
    L_in = n_x = area = 0.0
    rho = []
    for seed in range(20):
        net = graph.random_network(200.0, 100.0, n_fibres=120, seed=seed, prune_network=False, merge_distance=0)
        s = graph.statistics(net)
        L_in += net.info["length_placed"]
        n_x += net.info["crosslinks_placed"]
        area += net.width * net.height
        rho.append(s["length_per_area_expected"])
    rho = float(np.mean(rho))
    assert L_in / area == pytest.approx(rho, rel=0.03)
    assert n_x / area == pytest.approx(rho**2 / math.pi * (1 - 1 / 120), rel=0.05)
    assert L_in / (2 * n_x) == pytest.approx(math.pi / (2 * rho), rel=0.05)


def test_pruning_keeps_only_the_spanning_cluster_and_accounts_for_length():
    raw = graph.random_network(150.0, 150.0, concentration=Concentration(rho_c=3.0), seed=4, prune_network=False)
    net = graph.prune(raw)
    i = net.info
    assert i["length"] + i["dangling_length_removed"] + i["cluster_length_removed"] == pytest.approx(raw.total_length)
    gripped = net.on_edge("bottom") | net.on_edge("top")
    assert np.all(gripped[net.degree() == 1])  # no dangling end left
    assert i["dangling_segments_removed"] > 0 and i["clusters_kept"] == 1
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(net.nodes)
    _, label = connected_components(coo_matrix((np.ones(len(net.edges)), net.edges.T), shape=(n, n)), directed=False)
    assert len(np.unique(label)) == 1


def test_merging_welds_close_crossings():
    raw = graph.random_network(150.0, 150.0, concentration=Concentration(rho_c=5.0), seed=1, prune_network=False,
                               merge_distance=0)
    merged = graph.merge_nodes(raw, 0.5)
    assert merged.info["nodes_merged"] > 0 and (raw.lengths < 0.5).any()
    assert len(merged.nodes) == len(raw.nodes) - merged.info["nodes_merged"]
    assert np.all(merged.degree() > 0)
    # no fibre is lost but the bits inside merged groups (up to the shifts of the merged nodes)
    # (measured 1.1e-3, tolerance 3.5e-3)
    assert merged.total_length + merged.info["length_merged_away"] == pytest.approx(raw.total_length, rel=3.5e-3)
    # each merged node takes at most two segments shorter than the merge distance with it (measured 3.0 < 15)
    assert merged.info["length_merged_away"] < 0.5 * merged.info["nodes_merged"] * 2


@pytest.mark.parametrize("kwargs, message", [
    ({"n_fibres": 0}, "n_fibres = 0: must be an integer in"),
    ({"n_fibres": 5, "fibre_length": 10.0, "width": 1000.0}, "no cluster"),
    ({"n_fibres": 10, "width": -1.0}, "width = -1.0: must be a finite number > 0"),
    ({"n_fibres": 10, "concentration": Concentration(rho_c=3.0)}, "either n_fibres or concentration"),
])
def test_bad_networks_are_refused(kwargs, message):
    args = {"width": 100.0, "fibre_length": 100.0, **kwargs}
    with pytest.raises(NetworkError, match=message):
        graph.random_network(args.pop("width"), args.pop("fibre_length"), **args)


@pytest.mark.parametrize("kwargs", [{"rho_c": -1.0}, {"rho_c": 0.0}, {"rho_c": 3.0, "r": -0.25},
                                    {"rho_c": float("nan")}])
def test_bad_concentrations_are_refused(kwargs):
    with pytest.raises(NetworkError, match="must be a finite number > 0"):
        Concentration(**kwargs)


def test_bad_sections_and_tests_are_refused():
    with pytest.raises(NetworkError, match="fibre r = 0.0: must be"):
        BeamSection(E=300.0, r=0.0)
    with pytest.raises(NetworkError, match="fibre E = -1.0: must be"):
        BeamSection(E=-1.0, r=0.25)
    with pytest.raises(NetworkError, match="strain"):
        loading.SimpleShear(strain=-0.1)


def test_orientation_measures():
    rng = np.random.default_rng(0)
    angles = rng.uniform(0, 180, 200000)
    _, S = measures.orientation_tensor(angles, np.ones_like(angles))
    assert S < 0.007  # isotropic: measured 2.3e-3 (sampling, ~1/√N)
    assert measures.orientation_tensor(np.full(5, 45.0), np.ones(5)) == pytest.approx((45.0, 1.0))
    gamma = 0.5
    assert measures.principal_direction([[1, gamma], [0, 1]]) == pytest.approx(0.5 * math.degrees(math.atan(2 / gamma)))
    x = np.linspace(0, 0.3, 31)
    knee = measures.knee_strain(x, np.where(x < 0.1, x, 0.1 + 20 * (x - 0.1)))
    assert knee == pytest.approx(0.1, abs=8e-4)  # measured 2.6e-4 from the kink


# --- beams (DOLFINx) ---------------------------------------------------------------------

def _cantilever(n, section, L=100.0):
    from fibrousx.network.graph import Network
    from fibrousx.network.model import BeamModel

    net = Network(np.array([[0.0, 0.0], [L, 0.0]]), np.array([[0, 1]]), np.array([0]), L, L)
    model = BeamModel(net, section, element_size=L / n, loaded_nodes=[1])
    for comp in ("ux", "uy", "theta"):
        model.constrain([0], comp)
    return model


def _push(model, P, **stepping):
    model.solve(lambda t: model.forces[0].value.__setitem__(slice(None), (t * P[0], t * P[1])), **stepping)
    return model.node_values()[0][1]


def test_axial_bar_is_exact_at_finite_stretch():
    """Reissner's axial strain is linear in the force: u = P L / EA at 10 %
    (measured 3.6e-15 of the 10 µm tip displacement, 1.3e-15 in the
    reaction: round-off; tolerances 1e-14 µm, 4e-15)."""
    sec = BeamSection(E=300.0, r=0.5)
    model = _cantilever(4, sec)
    tip = _push(model, (0.1 * sec.EA, 0.0), initial_increment=1.0)
    assert tip == pytest.approx((0.1 * 100.0, 0.0), abs=1e-14)
    assert model.reaction(model.constraints[0]) == pytest.approx(-0.1 * sec.EA, rel=4e-15)


def test_cantilever_converges_to_timoshenko_at_second_order():
    """Small tip load: δ = PL³/3EI + PL/kGA; one-point elements err by
    −PL³/(12 EI n²) (locking-free), so the error falls 4× per halving.
    Measured: the errors are that to 2.9e-5, 1.2e-4, 4.7e-4 (n = 8, 16,
    32; a constant offset, the geometric nonlinearity of the finite load,
    relative to an error falling as n⁻²), tolerance 1e-3; rates 2 − 1.3e-4,
    2 − 5.1e-4, tolerance 1.5e-3; final error 2.4e-4 of δ, tolerance 3e-4."""
    sec = BeamSection(E=300.0, r=0.5)
    L, P = 100.0, 1e-3 * sec.EI / 100.0**2
    exact = P * L**3 / (3 * sec.EI) + P * L / sec.GA
    errors = []
    for n in (8, 16, 32):
        tip = _push(_cantilever(n, sec, L), (0.0, P), initial_increment=1.0)
        errors.append(tip[1] - exact)
        assert errors[-1] == pytest.approx(-P * L**3 / (12 * sec.EI * n**2), rel=1e-3)
    rates = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all(np.abs(rates - 2) < 1.5e-3)
    assert abs(errors[-1]) < 3e-4 * exact


@pytest.mark.parametrize("alpha", [2.0, 10.0])
def test_large_rotation_cantilever_matches_the_elastica(alpha):
    """Tip position under a dead load P L²/EI = α (slender, nearly
    inextensible fibre, 64 elements): measured 1.7e-5 (α = 2) and 2.5e-5
    (α = 10) of the tip distance, tolerance 7.5e-5; the elastica solver
    gives Bisshopp & Drucker's five-digit table at α = 1 to 3.2e-6
    (tolerance 1e-5: the table's last digit)."""
    from fibrousx.verification import elastica

    sec = BeamSection(E=300.0, r=0.25)
    L = 100.0
    tip = _push(_cantilever(64, sec, L), (0.0, alpha * sec.EI / L**2), initial_increment=0.25)
    x, y = elastica.tip_position(alpha)
    assert np.hypot((L + tip[0]) / L - x, tip[1] / L - y) < 7.5e-5 * np.hypot(x, y)
    assert elastica.tip_position(1.0) == pytest.approx((0.94357, 0.30172), abs=1e-5)  # Bisshopp & Drucker 1945


def _affine_lattice(strain, r, per_bond=8):
    """A welded triangular lattice (bond a = 10 µm) whose boundary sites follow
    u = ε X, θ = 0; returns (energy parts, section, a, bond angles)."""
    from fibrousx.network.model import BeamModel

    a = 10.0
    net = graph.triangular_lattice(a, 7, 7)
    sec = BeamSection(E=300.0, r=r)
    model = BeamModel(net, sec, element_size=a / per_bond)
    boundary = net.degree() < 6
    for comp, values in (("ux", lambda X: X @ strain[0]), ("uy", lambda X: X @ strain[1]),
                         ("theta", lambda X: np.zeros(len(X)))):
        model.constrain(boundary, comp).set(values)
    model.solve(lambda t: None, initial_increment=1.0)
    # the affine state is an exact equilibrium: the inner sites follow it
    assert np.allclose(model.node_values()[0], net.nodes @ strain.T, atol=1e-3 * np.abs(strain).max() * a)
    return model.energy_parts(), sec, a, np.radians(net.orientations())


def test_triangular_lattice_has_its_affine_moduli():
    """Affine states are exact equilibria of a welded triangular lattice.  A
    bond along n stretches by ε_b = n·εn and its chord turns by ψ = n⊥·εn
    against its (unrotated) sites, so it stores ½ (EA/a)(a ε_b)² +
    6 EI ψ²/(a (1 + Φ)), Φ = 12 EI/(kGA a²) (antisymmetric Timoshenko bending).
    Averaged over the three directions and divided by the area per bond
    (√3/6) a², that is the bulk modulus K = (√3/2) EA/a (W = 2Kε², no bending)
    and the shear modulus μ = (√3/4) EA/a + 3√3 EI/(a³ (1 + Φ)) (W = μγ²/2).
    Measured: K to 1.3e-13 (tolerance 4e-13), no bending energy in dilation
    (6e-26 of the stretching, tolerance 2e-25), stretching energy in shear to
    1.5e-9 (tolerance 4.5e-9), bending 1.44 % and 0.358 % stiff with 8 and
    16 elements per bond, ratio 4.02 (tolerances 0.5 %, 4 ± 2 %)."""
    eps = 1e-4
    parts, sec, a, phi = _affine_lattice(np.diag([eps, eps]), r=0.5)
    area = len(phi) * math.sqrt(3) / 6 * a**2
    assert sum(parts.values()) / area / (2 * eps**2) == pytest.approx(math.sqrt(3) / 2 * sec.EA / a, rel=4e-13)
    assert parts["bending"] + parts["shear"] < 2e-25 * parts["stretching"]
    g = 1e-4
    errors = []
    for per_bond in (8, 16):
        parts, sec, a, phi = _affine_lattice(np.array([[0, g / 2], [g / 2, 0]]), r=1.0, per_bond=per_bond)
        Phi = 12 * sec.EI / (sec.GA * a**2)
        stretch = 0.5 * sec.EA / a * (a * g / 2 * np.sin(2 * phi)) ** 2
        bend = 6 * sec.EI * (g / 2 * np.cos(2 * phi)) ** 2 / (a * (1 + Phi))
        assert parts["stretching"] == pytest.approx(stretch.sum(), rel=4.5e-9)
        errors.append((parts["bending"] + parts["shear"]) / bend.sum() - 1)
    assert bend.sum() > 0.02 * stretch.sum()
    # one-point elements are slightly stiff in antisymmetric bending, O(1/n²)
    assert 0 < errors[1] < 0.005 and errors[0] / errors[1] == pytest.approx(4, rel=0.02)
    # the lattice's three bond directions are its fibres: one id per straight line
    net = graph.triangular_lattice(10.0, 6, 6)
    mid = 0.5 * (net.nodes[net.edges[:, 0]] + net.nodes[net.edges[:, 1]])
    for angle in (0.0, 60.0, 120.0):
        along = np.isclose(net.orientations(), angle)
        normal = np.array([-np.sin(np.radians(angle)), np.cos(np.radians(angle))])
        lines = np.unique(np.round(mid[along] @ normal, 6))
        assert len(np.unique(net.fibre[along])) == len(lines) > 1


@pytest.fixture(scope="module")
def sheared():
    from fibrousx.network import experiment

    c = Concentration(rho_c=3.0)
    net = graph.random_network(150.0, 150.0, concentration=c, seed=1)
    test = loading.SimpleShear(strain=0.5, thickness=c.thickness)
    return experiment.load_test(net, BeamSection(E=300.0, r=c.r), test, element_size=c.mesh_size / 3, quiet=True)


def test_shear_aligns_fibres_with_the_tensile_direction(sheared):
    """Fig. 1a–b: the length-weighted orientation order grows, the fibres in
    tension (> 1 %) point within 20° of the principal stretch (38° at γ = 0.5)
    and the network stiffens.  Measured (one network): order parameter +0.246
    (asserted > +0.1), 15.5° off the principal direction (asserted < 20°),
    aligned order 0.936 (> 0.8), aligned length fraction 0.22 (in 0.05–0.9),
    last tangent modulus 1713 × the first (> 100)."""
    model, res = sheared
    principal = measures.principal_direction([[1, 0.5], [0, 1]])
    before, after = res["before"], res["after"]
    assert after["order_parameter"] > before["order_parameter"] + 0.1
    assert abs(after["aligned_fibre_angle_deg"] - principal) < 20
    assert after["aligned_order_parameter"] > 0.8
    assert 0.05 < after["aligned_length_fraction"] < 0.9
    slope = np.diff(res["stress"]) / np.diff(res["strain"])
    assert slope[-1] > 100 * slope[0] > 0


def test_shear_reactions_balance(sheared):
    """With traction-free lateral edges, the bottom grip carries the top
    grip's shear force back: Σ f_x = 0 over the grips (measured to 1.3e-15,
    tolerance 4e-15)."""
    model, res = sheared
    bottom_x, top_x = model.constraints[0], model.constraints[2]
    assert res["stabilised_steps"] == 0  # an equilibrium, so the balance is exact
    top = model.reaction(top_x)
    assert model.reaction(bottom_x) == pytest.approx(-top, rel=4e-15)


def test_point_loads_reach_their_nodes_and_only_free_ends():
    """Two free ends, two different forces; a load at a crosslink is refused."""
    from fibrousx.network.graph import Network
    from fibrousx.network.model import BeamModel

    sec = BeamSection(E=300.0, r=0.5)
    nodes = np.array([[0.0, 0.0], [50.0, 0.0], [100.0, 0.0], [50.0, 50.0]])
    net = Network(nodes, np.array([[0, 1], [1, 2], [1, 3]]), np.array([0, 0, 1]), 100.0, 100.0)
    model = BeamModel(net, sec, element_size=5.0, loaded_nodes=[2, 3])
    for comp in ("ux", "uy", "theta"):
        model.constrain([0, 1], comp)  # two cantilevers from the clamped crosslink 1
    model.forces[0].value[:] = (1e-3 * sec.EA, 0.0)  # pull node 2 along its branch (x)
    model.forces[1].value[:] = (0.0, 2e-3 * sec.EA)  # pull node 3 along its branch (y)
    model.solve(lambda t: None, initial_increment=1.0)
    u = model.node_values()[0]
    # each branch stretches by P L / EA: measured to 5.6e-17 µm, tolerance 2e-16 µm
    assert u[2] == pytest.approx((1e-3 * 50.0, 0.0), abs=2e-16)
    assert u[3] == pytest.approx((0.0, 2e-3 * 50.0), abs=2e-16)
    with pytest.raises(NetworkError, match="free fibre ends"):
        BeamModel(net, sec, element_size=5.0, loaded_nodes=[1])


def test_malformed_network_files_are_refused(tmp_path):
    import json

    from fibrousx.network import io

    good = graph.triangular_lattice(1.0, 3, 3)
    io.save(good, tmp_path / "n.json")
    assert len(io.load(tmp_path / "n.json").edges) == len(good.edges)
    data = json.loads((tmp_path / "n.json").read_text())
    for change, message in (([1, 2], "not a network file"), ({**data, "fibre": [0]}, "fibre ids for"),
                            ({k: v for k, v in data.items() if k != "edges"}, "missing"),
                            ({**data, "edges": [[0, 99]]}, "does not exist")):
        (tmp_path / "bad.json").write_text(json.dumps(change))
        with pytest.raises(NetworkError, match=message):
            io.load(tmp_path / "bad.json")


def test_transition_strain_when_stretching_from_the_start():
    assert measures.crossing([0.0, 0.01, 0.02], [np.nan, 0.6, 0.7], 0.5) == 0.0
    assert measures.crossing([0.0, 0.01, 0.02], [np.nan, 0.2, 0.6], 0.5) == pytest.approx(0.0175)
    assert np.isnan(measures.crossing([0.0, 0.01], [np.nan, 0.2], 0.5))


def test_networks_run_on_one_process():
    from mpi4py import MPI

    from fibrousx.network.model import BeamModel

    comm = MPI.COMM_WORLD
    net = graph.triangular_lattice(1.0, 3, 3)
    if comm.size == 1:
        pytest.skip("needs mpirun")
    with pytest.raises(NetworkError, match="one process"):
        BeamModel(net, BeamSection(E=1.0, r=0.1), comm=comm)
    from fibrousx.cli import main

    try:
        code = main(["network", "generate", "--out", "unused"])
    except SystemExit as exc:
        code = exc.code
    assert code == 2


test_networks_run_on_one_process = pytest.mark.mpi(test_networks_run_on_one_process)


def test_network_commands(tmp_path, capsys):
    """generate → load → fit from the command line, and clean errors that
    leave no output folder behind."""
    import json

    from conftest import appendix_b_curve

    from fibrousx.cli import main
    from fibrousx.materials import FibrousWang

    out = tmp_path / "net"
    main(["network", "generate", "--window", "150", "--seed", "1", "--out", str(out)])
    assert (out / "network.json").exists() and (out / "network.png").exists()
    main(["network", "load", str(out / "network.json"), "--test", "shear", "--strain", "0.3", "--quiet",
          "--out", str(out)])
    res = json.loads((out / "shear.json").read_text())
    assert (out / "shear_displacement.bp").is_dir() and (out / "shear_fibres.bp").is_dir()
    assert res["strain"][-1] == pytest.approx(0.3)  # the load stepping reached the strain asked for
    # the layer thickness came from the network file (generated at the default ρc = 3 mg/ml)
    assert res["thickness"] == pytest.approx(Concentration(rho_c=3.0).thickness, rel=1e-12)
    main(["network", "fit", str(out / "network.json"), "--strain", "0.3", "--quiet", "--out", str(out)])
    fitted = json.loads((out / "fit.json").read_text())["values"]
    # The fitted continuum, evaluated with the independent App. B law, against
    # the network's curves: rms misfit measured 1.4e-2 (uniaxial) and 0.24
    # (shear) of each curve's largest stress; tolerances 4e-2 and 0.7.  The
    # shear curve is fitted poorly: its stresses are ~10x smaller and the fit
    # scales every residual by the one largest stress of all data.
    for mode, tolerance in (("uniaxial", 4e-2), ("shear", 0.7)):
        curve = json.loads((out / f"{mode}.json").read_text())
        stress = np.asarray(curve["stress"])
        model = appendix_b_curve(FibrousWang(**fitted), mode, curve["strain"])[1]
        misfit = np.sqrt(np.mean((model - stress) ** 2)) / np.abs(stress).max()
        print(f"network {mode}: fitted continuum misfit {misfit:.2e}")
        assert misfit < tolerance
    for argv, message in ((["network", "load", str(tmp_path / "none.json")], "no such file"),
                          (["network", "generate", "--concentration", "-1", "--out", str(out)], "--concentration"),
                          (["network", "generate", "--fibres", "3", "--fibre-length", "5", "--out", str(out)],
                           "no cluster"),
                          (["network", "load"], "give the NETWORK.json"),
                          (["network", "load", str(out / "network.json"), "--thickness", "0"],
                           "must be a finite number > 0")):
        try:  # argparse exits from inside; main() returns the code of a UserError
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        assert code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "output").exists()
