"""The paper's studies, one module per figure; each ``run(out)`` writes its
tables, plots and a results.json into ``out`` and returns the summary.

A case that fails does not stop its study: the study records
:func:`fibrousx.results.failure` in place of the case's measures, lists it
under ``"failed"`` ({case: error}) and draws what converged.
"""


def failures(rows) -> dict:
    """{case: error} of the rows of a sweep that did not converge."""
    return {r["case"]: r["error"] or r["status"] for r in rows if r["status"] != "converged"}


def failed_cases(failed) -> dict:
    """A study's ``"failed"`` record flattened: {"sweep/case": error}."""
    flat = {}
    for case, error in (failed or {}).items():
        if isinstance(error, dict):
            flat.update({f"{case}/{c}": e for c, e in failed_cases(error).items()})
        else:
            flat[case] = error
    return flat
