# # A discrete collagen network and the continuum law fitted to it
#
# App. A of the paper simulates random 2D networks of fibres (beams) cross-
# linked where they cross, loads them in uniaxial tension and simple shear,
# and fits the continuum law to both curves (Fig. 1d).  This demo makes a
# small network, shears it, and shows the stiffening and the alignment of
# the fibres that carry the load.  Run it with
#
#     stack/run python3 demos/demo_network.py [--out DIR] [--full]
#
# (networks are solved on one process).
#
# ## The network
# The fibres' number and the layer thickness the 2D network stands for come
# from the collagen concentration (App. A: fibre radius 0.25 µm, specific
# volume 0.73 ml/g); crossings closer than a fibre diameter are crosslinks,
# dangling ends and clusters that do not span the window are pruned.

# +
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fibrousx.network import experiment, graph, loading, measures
from fibrousx.network.beam import BeamSection
from fibrousx.network.sizing import Concentration

parser = argparse.ArgumentParser()
parser.add_argument("--out", default="output/demo_network")
parser.add_argument("--full", action="store_true", help="a 300 µm window instead of 150 µm")
args, _ = parser.parse_known_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)

gel = Concentration(rho_c=3.0)  # mg/ml
print(f"mesh size {gel.mesh_size:.3g} µm, layer thickness {gel.thickness:.3g} µm")
net = graph.random_network(300.0 if args.full else 150.0, 150.0, concentration=gel, seed=1)
print(graph.statistics(net))
# -

# ## Simple shear
# The bottom grip is held, the top one moves sideways by γ times the window
# height; fibres are geometrically exact beams (stretching, shear, bending)
# of Young's modulus E.  The nominal shear stress is the grip's force per
# length over the layer thickness.

# +
fibre = BeamSection(E=300.0, r=gel.r)  # kPa, µm
test = loading.TESTS["shear"](strain=0.5, thickness=gel.thickness)
model, res = experiment.load_test(net, fibre, test, element_size=gel.mesh_size / 3, quiet=True)
strain, stress = res["strain"], res["stress"]
print(f"{res['elements']} beam elements, {res['newton_iterations']} Newton iterations, {res['seconds']:.1f} s")
# -

# ## Stiffening and alignment
# At small strain the network bends (soft); beyond the knee the fibres that
# align with the tensile principal direction (45° in simple shear) stretch,
# and stretching carries most of the energy.  The orientation order
# parameter grows as the fibres rotate towards that direction.

# +
g0 = measures.initial_modulus(strain, stress)
tangent = np.gradient(stress, strain)
print(f"initial shear modulus {1e3 * g0:.3g} Pa, tangent at γ = 0.5 {1e3 * tangent[-1]:.3g} Pa "
      f"({tangent[-1] / g0:.1f}x), knee strain {res['knee_strain']:.3g}")
print(f"stretching fraction of the energy: {res['stretching_fraction'][1]:.2f} at the first step, "
      f"{res['stretching_fraction'][-1]:.2f} at γ = 0.5")
print(f"order parameter {res['before']['order_parameter']:.3f} -> {res['after']['order_parameter']:.3f}")
assert tangent[-1] > 2 * g0
assert res["stretching_fraction"][-1] > res["stretching_fraction"][1]
# -

# ## The plot

# +
fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4))
segments = model.cell_points()
red = measures.aligned(model.axial_strain())
for (p, q), r in zip(segments, red):
    a.plot([p[0], q[0]], [p[1], q[1]], "r-" if r else "k-", lw=1.2 if r else 0.5)
a.set_aspect("equal")
a.set_title("γ = 0.5 (red: axial strain > 1 %)")
b.plot(strain, 1e3 * stress, "k.-")
b.set_xlabel("shear strain γ")
b.set_ylabel("nominal shear stress (Pa)")
fig.tight_layout()
fig.savefig(out / "network.png", dpi=120)
print(f"wrote {out / 'network.png'}")
# -
