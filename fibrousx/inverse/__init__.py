"""The inverse problem: a cell's contraction from the displacements of beads
around it (``fibrousx invert``).

- :mod:`.beads`: bead files (positions, displacements, units, uncertainties) and their checks;
- :mod:`.model`: bead displacements as a function of the parameters, and their sensitivities;
- :mod:`.parametric`: the least-squares fit, standard errors and identifiability;
- :mod:`.field`: the cell-surface displacement and the drift as the control, the adjoint gradient, an L-BFGS fit;
- :mod:`.gauss_newton`: the field control by trust-region Gauss–Newton–CG (tangent-linear and adjoint Hessian products);
- :mod:`.regularisation`: the field control's weight α (discrepancy principle, L-curve), by continuation;
- :mod:`.checkpoint`: a field inversion's optimiser state, for ``--resume``;
- :mod:`.command`: one parametric inversion end to end (output folder, results.json, plots);
- :mod:`.arguments`: the command's arguments (no heavy imports, so a refused command line answers at once);
- :mod:`.field_inversion`: one field inversion end to end (α, checkpoints, fields, tractions).
"""
