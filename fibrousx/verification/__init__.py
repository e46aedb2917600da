"""Independent references: hand-derived tangents, closed forms, 1-D solvers."""
