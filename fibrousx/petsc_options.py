"""The user's PETSc options: those given (``-fibrousx_<option>`` on the
command line, :func:`fibrousx.solver.take_petsc_options`) and those no PETSc
object read, which are most likely misspelt (``-fibrousx_ksp_tpye cg``).

PETSc reads an option only when the object it belongs to is set up (a
multigrid level's options when the preconditioner is built), so which are
unused is known after a solve, not before; petsc4py has no binding for
``PetscOptionsUsed``, so it is called through ctypes in the PETSc library
petsc4py loaded.
"""

from __future__ import annotations

import ctypes
import functools

PREFIX = "fibrousx_"


def given(prefix=PREFIX) -> dict:
    """The options under ``prefix`` in PETSc's options database, without the
    solvers' private copies (``fibrousx_<n>_…``): option name → value."""
    from petsc4py import PETSc

    return {k[len(prefix):]: v for k, v in PETSc.Options().getAll().items()
            if k.startswith(prefix) and not k[len(prefix):][:1].isdigit()}


def insert(options: dict, prefix=PREFIX):
    """Put ``options`` (name → value, as :func:`given` returns them) into this process's options database."""
    from petsc4py import PETSc

    db = PETSc.Options()
    for name, value in options.items():
        db[prefix + name] = value


@functools.cache
def _library():
    from petsc4py import PETSc  # noqa: F401  (loads the PETSc library)

    with open("/proc/self/maps") as fh:
        paths = sorted({word for line in fh for word in line.split() if "/libpetsc" in word})
    return ctypes.CDLL(paths[0])


def unused(prefix: str, names) -> list[str]:
    """The ``names`` whose option ``prefix + name`` no PETSc object has read."""
    flag = ctypes.c_int(0)
    out = []
    for name in names:
        if _library().PetscOptionsUsed(None, (prefix + name).encode(), ctypes.byref(flag)) != 0:
            raise RuntimeError(f"PetscOptionsUsed failed for {prefix + name}")
        if not flag.value:
            out.append(name)
    return out
