"""fibrousx: long-range force transmission in fibrous matrices
(Wang, Nair, Chen, Wells & Shenoy, Biophys. J. 2014) in DOLFINx."""

__version__ = "0.1.0"
