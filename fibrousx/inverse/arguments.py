"""The arguments of ``fibrousx invert``, apart from the command
(:mod:`fibrousx.inverse.command`) so that building the parser imports
neither DOLFINx nor SciPy: a refused command line answers at once."""


def main(args):
    """:func:`fibrousx.inverse.command.main`, imported when the command runs."""
    from fibrousx.inverse.command import main as invert

    return invert(args)


def add_arguments(parser):
    """The arguments of ``fibrousx invert`` (and its function)."""
    parser.add_argument("case", help="CASE.toml: geometry, the gel's material, boundaries (its loading: the first "
                        "guess)")
    parser.add_argument("--beads", required=True, help="CSV x,y,z,ux,uy,uz[,sigma | ,sx,sy,sz] with a '# units:' "
                        "line")
    parser.add_argument("--control", choices=("parametric", "field"), default="parametric",
                        help="what is fitted: parametric = contraction strains, drift, optional material "
                        "parameters; field = the cell-surface displacement and the drift")
    parser.add_argument("--units", help="the beads' length unit (nm, um, mm, m, R), if the file does not state it")
    parser.add_argument("--case-units", help="the case's length unit (default: the beads')")
    parser.add_argument("--free-material", metavar="NAMES", help="material parameters to fit too, e.g. lambda_c "
                        "(parametric control)")
    parser.add_argument("--rotation", action="store_true", help="fit a small rotation of the bead stage too")
    parser.add_argument("--alpha", type=float, help="field control: the regularisation weight (default: the "
                        "discrepancy principle with per-bead uncertainties, else the L-curve)")
    parser.add_argument("--max-iterations", type=int, default=200, help="field control: optimiser iterations per "
                        "weight (default 200)")
    parser.add_argument("--method", help="field control on every cell-surface DOF (--basis none): the optimiser, "
                        "lbfgs (L-BFGS-B, the default) or gauss-newton (trust-region Gauss-Newton-CG)")
    parser.add_argument("--basis", help="field control: laplace-beltrami (the surface's Laplace-Beltrami modes, "
                        "fitted by Gauss-Newton; the default unless --method) or none (every cell-surface DOF a "
                        "control, fitted by --method)")
    parser.add_argument("--modes", type=int, help="field control with --basis laplace-beltrami: modes per "
                        "displacement component (default: those of wavelength at least the bead spacing)")
    parser.add_argument("--resume", action="store_true", help="field control: continue an interrupted inversion "
                        "from its checkpoint beside --out")
    parser.add_argument("--out", help="output folder (default output/<case name>-inverse)")
    parser.set_defaults(func=main)
