"""The paper's studies, one module per figure; each ``run(out)`` writes its
tables, plots and a results.json into ``out`` and returns the summary.

A case that fails does not stop its study: the study records
:func:`fibrousx.results.failure` in place of the case's measures, lists it
under ``"failed"`` ({case: error}) and draws what converged.
"""


def failures(rows) -> dict:
    """{case: error} of the rows of a sweep that did not converge."""
    return {r["case"]: r["error"] or r["status"] for r in rows if r["status"] != "converged"}
