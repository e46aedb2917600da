"""Form compilation and assembly cost: FibrousWang against NeoHookean.

Prints, for P1 and P2 tetrahedra on a unit cube, the FFCx/C compile time of
the residual and Jacobian forms (cold: empty cache; warm: same cache, new
form objects) and the assembly time per cell of each.

    stack/run python3 benchmarks/bench_forms.py [--n 12] [--opt -O1]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import dolfinx
import dolfinx.fem.petsc
import numpy as np
from mpi4py import MPI

from fibrousx import compat
from fibrousx.forms import hyperelastic_forms
from fibrousx.materials import FibrousWang, NeoHookean
from fibrousx.stress import with_constants


def compile_forms(forms, cache_dir, opt):
    t = time.perf_counter()
    jit = {**compat.JIT_OPTIONS, "cache_dir": cache_dir, "cffi_extra_compile_args": [opt]}
    compiled = [dolfinx.fem.form(f, jit_options=jit) for f in forms]
    return compiled, time.perf_counter() - t


def assembly_time(a, repeats, matrix):
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        if matrix:
            A = dolfinx.fem.petsc.assemble_matrix(a)
            A.assemble()
        else:
            A = dolfinx.fem.petsc.assemble_vector(a)
        best = min(best, time.perf_counter() - t)
        A.destroy()
    return best


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=12, help="cells per edge of the unit cube (x6 tets)")
    p.add_argument("--opt", default=compat.JIT_OPTIONS["cffi_extra_compile_args"][0], help="C optimisation flag")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    mesh = dolfinx.mesh.create_unit_cube(MPI.COMM_WORLD, args.n, args.n, args.n)
    ncells = mesh.topology.index_map(3).size_local
    materials = {"NeoHookean": NeoHookean(E_b=2.0, nu=0.3),
                 "FibrousWang": FibrousWang(E_b=2.0, nu=0.3, chi=50.0, lambda_c=1.02, m=30.0)}
    print(f"unit cube, {ncells} tetrahedra, C flags {args.opt}, DOLFINx {dolfinx.__version__}")
    print(f"{'element':8s} {'material':12s} {'cold compile s':>14s} {'warm s':>8s} "
          f"{'residual us/cell':>16s} {'Jacobian us/cell':>16s}")
    rows = {}
    for degree in (1, 2):
        V = dolfinx.fem.functionspace(mesh, ("Lagrange", degree, (3,)))
        u = dolfinx.fem.Function(V)
        u.interpolate(lambda x: 0.05 * np.array([x[0] ** 2, -x[1] * x[2], x[2]]))
        for name, mat in materials.items():
            sym, _ = with_constants(mat, mesh)
            _, R, J = hyperelastic_forms(sym, u)
            with tempfile.TemporaryDirectory() as cache:
                (Rc, Jc), cold = compile_forms([R, J], cache, args.opt)
                _, warm = compile_forms([R, J], cache, args.opt)
            tr = assembly_time(Rc, args.repeats, matrix=False) / ncells * 1e6
            tj = assembly_time(Jc, args.repeats, matrix=True) / ncells * 1e6
            rows[degree, name] = tj
            print(f"P{degree:<7d} {name:12s} {cold:14.1f} {warm:8.2f} {tr:16.2f} {tj:16.2f}")
        print(f"P{degree}: Jacobian assembly FibrousWang / NeoHookean = "
              f"{rows[degree, 'FibrousWang'] / rows[degree, 'NeoHookean']:.2f}")


if __name__ == "__main__":
    main()
