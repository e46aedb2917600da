"""Discrete collagen networks (App. A, Fig. 1a, b, d): random 2D fibre
networks with welded crosslinks, solved as geometrically exact plane beams."""
