"""Simple shear of a 3 mg/ml network to 50 % (App. A, issue target: ≥ 20 000
beam elements in a window of ≥ 10 mesh sizes, ≤ 10 minutes on 2 cores).

    stack/run python3 benchmarks/bench_network.py [--window 450] [--per-mesh-size 18]

Prints the network, the mesh, time per phase, Newton iterations and how many
steps needed viscous stabilisation.
"""

from __future__ import annotations

import argparse
import logging
import time

from fibrousx.network import experiment, graph, loading
from fibrousx.network.beam import BeamSection
from fibrousx.network.sizing import Concentration
from fibrousx.studies.networks import FIBRE, FIBRE_LENGTH


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--window", type=float, default=450.0, help="µm (default 30 mesh sizes)")
    p.add_argument("--per-mesh-size", type=int, default=18,
                   help="elements per mesh size (default 18: > 20 000 elements)")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")  # each load step (fibrousx.network.experiment)
    conc = Concentration(rho_c=3.0)
    tic = time.perf_counter()
    net = graph.random_network(args.window, FIBRE_LENGTH, concentration=conc, seed=args.seed)
    t_net = time.perf_counter() - tic
    print(f"network: window {args.window:g} µm = {args.window / conc.mesh_size:.1f} mesh sizes "
          f"(ℓ_c = {conc.mesh_size:.2f} µm), {net.info['fibres_in_window']} fibres, "
          f"{net.info['crosslinks']} crosslinks, "
          f"{net.info['segments']} segments, built in {t_net:.2f} s", flush=True)
    test = loading.SimpleShear(strain=0.5, thickness=conc.thickness)
    model, res = experiment.load_test(net, BeamSection(E=FIBRE["E"], r=conc.r, nu=FIBRE["nu"]), test,
                                      element_size=conc.mesh_size / args.per_mesh_size)
    print(f"mesh: {res['elements']} beam elements, {res['dofs']} DOFs")
    print(f"shear to 50 %: {res['seconds']:.1f} s, {res['steps']} steps, {res['cutbacks']} cut back, "
          f"{res['newton_iterations']} Newton iterations, {res['stabilised_steps']} stabilised steps "
          f"(dissipated / stored energy {res['dissipated_to_stored_energy']:.2e}, largest imbalance left "
          f"{res['max_imbalance_of_stabilised_steps']:.2e} of the largest reaction)")
    print(f"stress at 50 %: {res['stress'][-1]:.4g} kPa; aligned length fraction "
          f"{res['after']['aligned_length_fraction']:.3f}; orientation order {res['before']['order_parameter']:.3f} → "
          f"{res['after']['order_parameter']:.3f}")
    print(f"total {time.perf_counter() - tic:.1f} s")


if __name__ == "__main__":
    main()
