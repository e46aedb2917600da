"""One loading test of one network: the stress–strain curve and the
orientation statistics before and after (App. A, Fig. 1a, b, d)."""

from __future__ import annotations

import logging
import time

import numpy as np

from fibrousx.network import measures
from fibrousx.network.model import BeamModel

log = logging.getLogger(__name__)


def state(model, threshold=0.01) -> dict:
    """Orientation statistics of the current state (length-weighted over
    elements, reference lengths): histogram, principal angle and order
    parameter of all fibres and of the aligned family, its length fraction,
    and the window's principal stretch direction (affine fit of the nodes)."""
    x = model.cell_points(deformed=True)
    X = model.cell_points(deformed=False)
    angles = measures.angles(x[:, 1] - x[:, 0])
    lengths = np.linalg.norm(X[:, 1] - X[:, 0], axis=1)
    eps = model.axial_strain()
    red = measures.aligned(eps, threshold)
    centres, density = measures.orientation_histogram(angles, lengths)
    angle, order = measures.orientation_tensor(angles, lengths)
    F = measures.affine_fit(X.reshape(-1, 2), x.reshape(-1, 2))
    out = {"histogram_deg": centres, "histogram_density": density, "peak_deg": float(centres[np.argmax(density)]),
           "principal_fibre_angle_deg": angle, "order_parameter": order,
           "aligned_length_fraction": float(lengths[red].sum() / lengths.sum()),
           "window_F": F, "principal_stretch_angle_deg": measures.principal_direction(F),
           "max_axial_strain": float(eps.max()), "min_axial_strain": float(eps.min())}
    if red.any():
        out["aligned_fibre_angle_deg"], out["aligned_order_parameter"] = measures.orientation_tensor(
            angles[red], lengths[red])
    return out


def load_test(network, section, test, *, element_size=None, min_elements=2, quiet=False, **stepping):
    """Run ``test`` (:mod:`fibrousx.network.loading`) on ``network``; returns
    (model, results) with the curve at every converged step.  Each step is
    logged (``fibrousx.network.experiment``, INFO; DEBUG if ``quiet``)."""
    level = logging.DEBUG if quiet else logging.INFO
    tic = time.perf_counter()
    model = BeamModel(network, section, element_size=element_size, min_elements=min_elements)
    set_load, stress = test.apply(model)
    before = state(model)
    curve = {"strain": [0.0], "stress": [0.0], "stretching_fraction": [float("nan")]}

    def report(step):
        if step.converged:
            curve["strain"].append(step.load * test.strain)
            curve["stress"].append(stress())
            parts = model.energy_parts()
            curve["stretching_fraction"].append(parts["stretching"] / sum(parts.values()))
        log.log(level, "  %s %7.4f  %s  %2d its  %6.2f s", test.mode, step.load * test.strain,
                "ok " if step.converged else "cut", step.iterations, step.seconds)

    # a network takes ~10 Newton iterations per easy step (more than a continuum)
    stepping = {"initial_increment": 0.02, "max_increment": 0.04, "min_increment": 2e-3, "easy_iterations": 10,
                **stepping}
    steps = model.solve(set_load, report=report, **stepping)
    after = state(model)
    results = {
        "mode": test.mode, "max_strain": test.strain, "thickness": test.thickness,
        "strain": np.array(curve["strain"]), "stress": np.array(curve["stress"]),
        "before": before, "after": after,
        "elements": model.n_elements, "dofs": model.num_dofs,
        "newton_iterations": int(sum(s.iterations for s in steps if s.converged)),
        "steps": int(sum(s.converged for s in steps)), "cutbacks": int(sum(not s.converged for s in steps)),
        "seconds": time.perf_counter() - tic,
        "stabilised_steps": model.stabilised_steps,
        "dissipated_to_stored_energy": model.dissipated_energy / max(model.strain_energy(), 1e-300),
        "max_imbalance_of_stabilised_steps": model.max_imbalance,
        "stretching_fraction": np.array(curve["stretching_fraction"]),
        "knee_strain": measures.knee_strain(curve["strain"], curve["stress"]),
        "stretching_dominated_strain": measures.crossing(curve["strain"], curve["stretching_fraction"], 0.5),
    }
    return model, results


def fit_continuum(uniaxial, shear):
    """FibrousWang (λc, χ, m, E_b, ν) fitted to a network's uniaxial and
    shear curves (results of :func:`load_test`) at once (Fig. 1d), starting
    from E_b = 3 × the initial shear modulus."""
    from fibrousx.fit import Dataset, fit

    data = [Dataset(r["mode"], r["strain"], r["stress"], "nominal", f"network {r['mode']}") for r in (uniaxial, shear)]
    g0 = measures.initial_modulus(shear["strain"], shear["stress"])
    return fit(data, free=("lambda_c", "chi", "m", "E_b", "nu"),
               initial={"lambda_c": 1.05, "chi": 1.0, "m": 2.0, "E_b": 3 * g0, "nu": 0.3}, max_nfev=3000)


def write_fields(model, out, stem, threshold=0.01):
    """ParaView (VTX) files of the current state: ``stem_displacement.bp``
    (u_x, u_y, θ at the nodes; warp by the first two) and ``stem_fibres.bp``
    (axial strain per element and the aligned family, ε > ``threshold``)."""
    import dolfinx.fem
    import dolfinx.io

    eps = model.axial_strain()
    V0 = dolfinx.fem.functionspace(model.mesh, ("DG", 0))
    cells = V0.dofmap.list[:, 0]
    fields = []
    for name, values in (("axial_strain", eps), ("aligned", measures.aligned(eps, threshold).astype(float))):
        f = dolfinx.fem.Function(V0, name=name)
        f.x.array[cells] = values
        fields.append(f)
    for suffix, functions in (("displacement", [model.w]), ("fibres", fields)):
        with dolfinx.io.VTXWriter(model.mesh.comm, str(out / f"{stem}_{suffix}.bp"), functions, engine="BP4") as w:
            w.write(0.0)
