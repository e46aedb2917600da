"""The network a user gets without saying: App. A's gel and fibre, our window
and fibre length (the quick size of ``fibrousx/studies/networks.toml``), and
the layer thickness a network's forces are divided by (:mod:`fibrousx.network.sizing`).
Lengths in µm, moduli in kPa."""

from __future__ import annotations

from fibrousx.network.sizing import Concentration, NetworkError

#: collagen concentration, mg/ml (App. A's reference gel)
CONCENTRATION = 3.0
#: square window size, µm
WINDOW = 150.0
#: fibre length, µm (about ten mesh sizes at 3 mg/ml)
FIBRE_LENGTH = 150.0
#: fibre radius, µm (App. A: 250 nm)
FIBRE_RADIUS = 0.25
#: fibre Young's modulus, kPa (App. A: "a few 100 kPa") and Poisson's ratio
FIBRE_E = 300.0
FIBRE_NU = 0.3
#: largest strain of a window test (Fig. 1a-b: 50 % simple shear)
STRAIN = 0.5


def layer_thickness(info: dict, source, thickness=None, rho_c=None, r=FIBRE_RADIUS) -> float:
    """The thickness t (µm) of the gel layer a 2D network stands for: the one
    given, else that of the concentration ``rho_c`` (mg/ml) with fibres of
    radius ``r`` (:attr:`Concentration.thickness`), else the one the network
    file ``source`` records in its ``info``."""
    if thickness is not None:
        return thickness
    if rho_c is not None:
        return Concentration(rho_c=rho_c, r=r).thickness
    if "thickness" in info:
        return info["thickness"]
    raise NetworkError(f"{source} has no concentration: give --thickness (µm) or --concentration (mg/ml)")
