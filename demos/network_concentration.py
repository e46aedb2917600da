"""App. A: simple shear of networks at 2, 3, 4 and 5 mg/ml.

Run:  stack/run python3 demos/network_concentration.py [OUT] [--full]

Denser gels have shorter segments between crosslinks (mesh size ∝ ρ_c^(-1/2)),
so bending is stiffer: the initial modulus rises and the knee (bending to
stretching) comes at smaller strain.
"""

import sys
from pathlib import Path

from fibrousx.studies import networks

if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    out = Path(args[0] if args else "output/network_concentration")
    out.mkdir(parents=True, exist_ok=True)
    size = networks.SIZES["full" if "--full" in sys.argv else "quick"]
    summary = networks.concentration_study(out, size, log=None)
    for rho, m in summary["mean"].items():
        print(f"{rho} mg/ml: initial shear modulus {m['initial_modulus_kPa']:.3g} kPa, knee strain "
              f"{m['knee_strain']:.3f}, stretching-dominated from {m['stretching_dominated_strain']:.3f}")
    print(f"wrote {out / 'concentration.png'}")
