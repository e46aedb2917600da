"""The paper's claims beside ours, and one verdict policy for all of them.

A claim is data (``fibrousx/studies/claims.toml``): the paper's statement,
its value as printed (or read off a figure) with the precision of that
reading, the units, and the path of our value in the study's typed result
(:mod:`fibrousx.results`); notes are sentences printed only when their
condition (``when = "ours > paper"``), evaluated on the numbers, holds.

The verdict policy, fixed in advance and the same for every claim, with
``tol = our error bar + the paper's reading precision`` (an error bar not
yet estimated counts as 0 and is shown as such).  Our error bar of a
mesh-dependent number is its grid-convergence record
(:class:`fibrousx.gridconvergence.GridConvergence`, three meshes of one
family): the GCI where the sequence is in the asymptotic range, Roache's
conservative error (safety factor 3 at the formal order) where it is not —
the claim's row says which; a number censored on some mesh of its family
has no error bar (counts as 0; shown as a bound).  Other error bars (a
fit's standard error, the seeds' 95 % half-width) are plain numbers.

Bounds.  A number is a value, or a lower bound ("> v": censored, where the
level lies past the domain's boundary; a bound says only that the true
value is at least v).  The paper's value is a lower bound ("> P",
``paper_bound``) where the paper says so ("more than 20×") and where it is
the size of the paper's own domain for that figure (Figs. 3–4: L/R = 20):
a region the paper reads at the edge of its domain could reach further,
as ours is censored there.  A careful referee then asks of a bound only
what it can say: whether it contradicts the paper (the whole interval
[v, ∞) lies beyond P + tol) or implies the paper's bound (v ≥ P − tol); a
bound that admits the paper's value but cannot confirm it is *not
comparable*, never *reproduced*, and never *differs* merely for being a
bound.

- ours x, paper P:        reproduced if |x − P| ≤ tol, else differs;
- ours x, paper "> P":    reproduced if x ≥ P − tol, else differs;
- ours "> v", paper P:    differs if v > P + tol (the bound excludes P),
                          else not comparable (consistent, unconfirmed);
- ours "> v", paper "> P": reproduced if v ≥ P − tol (ours implies the
                          paper's), else not comparable;
- a qualitative claim (``expect``, a condition on named values of ours):
  judged on the grid of their intervals — x − e, x and x + e for a value
  with an error bar (``errors``, by name), v and ∞ for a bound "> v" —
  reproduced if it holds at every point, differs if at none, not
  comparable if the error bars or bounds straddle it (the midpoints
  matter: a chain "a < b < c" may hold inside the box and at no corner);
- our error bar larger than our value itself (a parameter the data do not
  identify): not comparable;
- a value missing, NaN or from a failed case: not comparable;
- an error bar sought on a mesh family and not found (a member failed, or
  had no value): a numeric claim keeps "reproduced" (it holds for any
  error bar), but not "differs" (a larger error bar could reproduce it):
  not comparable; a qualitative claim naming that value is not comparable
  (only a number that has no error bar at all, or a bound, counts as 0).
"""

from __future__ import annotations

import ast
import dataclasses
import itertools
import math
import operator
import tomllib
from pathlib import Path

import numpy as np

from fibrousx.errors import UserError
from fibrousx.gridconvergence import GridConvergence
from fibrousx.results import Censored, Failed, Value, read_document

CLAIMS_FILE = Path(__file__).parent / "studies" / "claims.toml"

REPRODUCED, DIFFERS, NOT_COMPARABLE = "reproduced", "differs", "not comparable"


class ClaimError(UserError):
    """A claims table that cannot be read or names what does not exist."""


@dataclasses.dataclass(frozen=True)
class Claim:
    """One claim of the paper with ours and the verdict of :func:`verdict`."""

    study: str
    figure: str
    statement: str                  # what the paper says, in its words where it has them
    paper: float | None             # the paper's value (None: a qualitative claim)
    paper_text: str                 # as the paper gives it, e.g. "> 20 R", "1.05"
    precision: float                # what the paper's digits (or its figure) resolve
    paper_bound: str | None         # ">" where the paper gives a lower bound
    units: str
    ours: Value                     # our value (a number, a bound, a failed case, None)
    error: float | None             # our error bar (None: not estimated; the policy uses 0)
    convergence: GridConvergence | None  # the mesh family's record the error bar comes from (None: another kind)
    values: dict[str, Value]        # named values of a qualitative claim (or context of a numeric one)
    value_errors: dict[str, GridConvergence | float]  # error bars of those values, where estimated
    verdict: str
    notes: tuple[str, ...]          # the notes whose conditions hold for these numbers
    failed: dict[str, str]          # failed cases feeding the claim: {case: error}


def _number(x: Value) -> float | None:
    """A usable number (a bound's value counts), or None."""
    if isinstance(x, Censored):
        return x.value
    if isinstance(x, float) and math.isfinite(x):
        return x
    return None


def verdict(ours: Value, paper: float | None, precision: float, error: float | None = None,
            paper_bound: str | None = None) -> str:
    """The module's policy for a numeric claim."""
    x = _number(ours)
    if x is None or paper is None:
        return NOT_COMPARABLE
    if error is not None and error > abs(x):
        return NOT_COMPARABLE
    tol = (error or 0.0) + precision
    if isinstance(ours, Censored):
        if paper_bound == ">":
            return REPRODUCED if x >= paper - tol else NOT_COMPARABLE
        return DIFFERS if x > paper + tol else NOT_COMPARABLE
    if paper_bound == ">":
        return REPRODUCED if x >= paper - tol else DIFFERS
    return REPRODUCED if abs(x - paper) <= tol else DIFFERS


# -- conditions on the numbers: a small expression language, evaluated safely --------------------

_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
        ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge,
        ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.USub: operator.neg}
_FUNCTIONS = {"abs": abs, "min": min, "max": max}


class _Missing(Exception):
    """A condition needs a value that is not a number (missing, failed)."""


def condition(text: str, names: dict) -> bool:
    """Evaluate ``text`` (comparisons, arithmetic, and/or/not, abs/min/max,
    ``censored(name)``, ``missing(name)``) on ``names``; raises
    :class:`_Missing` where a name is not a number."""
    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id not in names:
                raise ClaimError(f"condition {text!r}: unknown name {node.id!r}; known: {', '.join(sorted(names))}")
            x = _number(names[node.id])
            if x is None:
                raise _Missing(node.id)
            return x
        if isinstance(node, ast.BoolOp):
            values = [ev(v) for v in node.values]
            return all(values) if isinstance(node.op, ast.And) else any(values)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            return not ev(node.operand)
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.operand))
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.Compare) and all(type(op) in _OPS for op in node.ops):
            left, ok = ev(node.left), True
            for op, right in zip(node.ops, node.comparators):
                right = ev(right)
                ok, left = ok and _OPS[type(op)](left, right), right
            return ok
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            if node.func.id == "censored" and len(node.args) == 1 and isinstance(node.args[0], ast.Name):
                return isinstance(names.get(node.args[0].id), Censored)
            if node.func.id == "missing" and len(node.args) == 1 and isinstance(node.args[0], ast.Name):
                return names.get(node.args[0].id) is None
            if node.func.id in _FUNCTIONS:
                return _FUNCTIONS[node.func.id](*(ev(a) for a in node.args))
        raise ClaimError(f"condition {text!r}: {ast.dump(node)[:60]} is not allowed")

    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError:
        raise ClaimError(f"condition {text!r} is not an expression") from None
    return bool(ev(tree))


# -- our values, found in a study's typed result by path ------------------------------------------

def resolve(result, path: str) -> Value | GridConvergence:
    """The value at ``path`` ("cases/fibrous m=0/range_1_percent": fields,
    dict keys and list indices separated by '/') of a study's result; a
    failed case met on the way is returned as such; a missing result gives
    None; a path that names nothing is refused (a bug of the claims table)."""
    x = result
    for part in path.split("/"):
        if x is None or isinstance(x, Failed):
            return x
        if dataclasses.is_dataclass(x):
            if not hasattr(x, part):
                raise ClaimError(f"claims: {type(x).__name__} has no field {part!r} (path {path!r})")
            x = getattr(x, part)
        elif isinstance(x, dict):
            if part not in x:
                raise ClaimError(f"claims: no {part!r} in {list(x)} (path {path!r})")
            x = x[part]
        elif isinstance(x, list | tuple | np.ndarray):
            x = x[int(part)]
        else:
            raise ClaimError(f"claims: {part!r} of a {type(x).__name__} (path {path!r})")
    if x is None or isinstance(x, Censored | Failed | GridConvergence):
        return x
    if isinstance(x, bool | np.bool_):
        return float(x)
    return float(x)


def _failed(values) -> dict[str, str]:
    return {v.failed: v.error for v in values if isinstance(v, Failed)}


def _at(results: dict, study: str, path: str) -> Value | GridConvergence:
    """``path`` in the result of ``study``, or in another study's for "study:path"."""
    if ":" in path:
        study, path = path.split(":", 1)
    return resolve(results.get(study), path)


def _value(results: dict, study: str, path: str) -> Value:
    """A value at ``path`` (an error bar's record there is a bug of the claims table)."""
    x = _at(results, study, path)
    if isinstance(x, GridConvergence):
        raise ClaimError(f"claims: {path!r} is an error bar, not a value (give it as error or errors)")
    return x


def _say(text: str, names: dict) -> str:
    """A note's text with ``{name:.3g}`` fields filled from ``names``."""
    return text.format(**{k: (v.value if isinstance(v, Censored) else v) for k, v in names.items()
                          if isinstance(v, float | Censored)})


def error_of(bar) -> float | None:
    """The error bar a record or a number gives (None: none, NaN, a failure)."""
    error = bar.error if isinstance(bar, GridConvergence) else bar
    return error if isinstance(error, float) and math.isfinite(error) else None


def resolved(bar) -> bool:
    """Whether an error bar sought on a mesh family was found: not for a
    failed member (:class:`Failed`), nor for a record without an error
    (a member without a value; a value on the finest mesh whose coarser
    members are bounds: it has no error bar, which must not count as 0);
    True for a bound on the finest mesh (it needs none) and for any other
    (a plain number, none sought)."""
    if isinstance(bar, Failed):
        return False
    if isinstance(bar, GridConvergence) and bar.bound is not None:
        return 1 in bar.censored_on
    return not isinstance(bar, GridConvergence) or math.isfinite(bar.error)


def _names(expect: str) -> set[str]:
    """The names a condition uses."""
    try:
        return {n.id for n in ast.walk(ast.parse(expect, mode="eval")) if isinstance(n, ast.Name)}
    except SyntaxError:
        raise ClaimError(f"condition {expect!r} is not an expression") from None


def judge(expect: str, values: dict, errors: dict) -> str:
    """The verdict of a qualitative claim: ``expect`` on the grid of its
    values' intervals (module docstring): each value it names at x − e, x
    and x + e (``errors``, name → error bar; a value without one stays as
    it is), a bound "> v" at v and at ∞.  The midpoints matter: a chain
    "a < b < c" may hold inside the box and at no corner."""
    named = _names(expect)
    levels: dict[str, tuple] = {k: (values[k] - e, values[k], values[k] + e) for k, e in errors.items()
                                if k in named and e is not None and isinstance(values.get(k), float)}
    levels.update({k: (v, Censored(v.bound, math.inf)) for k, v in values.items()
                   if k in named and isinstance(v, Censored)})
    try:
        held = {condition(expect, {**values, **dict(zip(levels, point))})
                for point in itertools.product(*levels.values())}
    except _Missing:
        return NOT_COMPARABLE
    return REPRODUCED if held == {True} else DIFFERS if held == {False} else NOT_COMPARABLE


def evaluate(entry: dict, results: dict) -> Claim:
    """The claim of one entry of the claims table against ``results``
    ({study: typed result}; a study not run is missing)."""
    study = entry["study"]
    values = {name: _value(results, study, path) for name, path in entry.get("values", {}).items()}
    ours = _value(results, study, entry["ours"]) if "ours" in entry else None
    bar = _at(results, study, entry["error"]) if "error" in entry else None
    convergence = bar if isinstance(bar, GridConvergence) else None
    error = error_of(bar)
    bars = {name: _at(results, study, path) for name, path in entry.get("errors", {}).items()}
    value_errors = {k: error_of(b) for k, b in bars.items()}
    paper = entry.get("paper")
    paper = None if paper is None else float(paper)
    precision = float(entry.get("precision", 0.0))
    if "expect" in entry:
        unjudged = any(not resolved(bars[k]) for k in _names(entry["expect"]) if k in bars)
        judged = NOT_COMPARABLE if unjudged else judge(entry["expect"], values, value_errors)
    else:
        judged = verdict(ours, paper, precision, error, entry.get("paper_bound"))
        if judged == DIFFERS and not resolved(bar):
            judged = NOT_COMPARABLE
    names = {**values, **{f"{k}_error": e for k, e in value_errors.items()}, "ours": ours, "paper": paper,
             "error": error or 0.0, "precision": precision}
    notes = []
    for note in entry.get("note", []):
        try:
            if condition(note["when"], names):
                notes.append(_say(note["text"], names))
        except _Missing:
            continue
    return Claim(study=study, figure=entry["figure"], statement=entry["statement"], paper=paper,
                 paper_text=entry["paper_text"], precision=precision, paper_bound=entry.get("paper_bound"),
                 units=entry.get("units", ""), ours=ours, error=error, convergence=convergence, values=values,
                 value_errors={k: b for k, b in bars.items() if isinstance(b, GridConvergence | float)},
                 verdict=judged, notes=tuple(notes), failed=_failed([ours, bar, *values.values(), *bars.values()]))


ENTRY_KEYS = {"study", "figure", "statement", "paper", "paper_text", "precision", "paper_bound", "units", "ours",
              "error", "values", "errors", "expect", "note"}


def table(path=CLAIMS_FILE) -> list[dict]:
    """The entries of a claims table, checked: known keys, a numeric claim
    (``ours`` and ``paper``) or a qualitative one (``expect`` and ``values``)."""
    data = read_document(path, tomllib.loads, ClaimError)
    entries = data.get("claim", [])
    for i, e in enumerate(entries, start=1):
        where = f"{path}: claim {i} ({e.get('figure', '?')})"
        unknown = set(e) - ENTRY_KEYS
        if unknown:
            raise ClaimError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
        for key in ("study", "figure", "statement", "paper_text"):
            if not isinstance(e.get(key), str):
                raise ClaimError(f"{where}: {key} must be given as text")
        if ("expect" in e) == ("ours" in e):
            raise ClaimError(f"{where}: give either ours (a numeric claim) or expect (a qualitative one)")
        if "ours" in e and not isinstance(e.get("paper"), int | float):
            raise ClaimError(f"{where}: a numeric claim needs the paper's value (paper)")
        if set(e.get("errors", {})) - set(e.get("values", {})):
            raise ClaimError(f"{where}: errors name values the claim does not have: "
                             f"{', '.join(sorted(set(e['errors']) - set(e.get('values', {}))))}")
        if e.get("paper_bound") not in (None, ">"):
            raise ClaimError(f"{where}: paper_bound must be \">\"")
        for note in e.get("note", []):
            if set(note) != {"when", "text"}:
                raise ClaimError(f"{where}: a note has a condition (when) and a text, nothing else")
    return entries


def claims(results: dict, path=CLAIMS_FILE) -> list[Claim]:
    """Every claim of the table whose study is in ``results`` ({study: typed result})."""
    return [evaluate(e, results) for e in table(path) if e["study"] in results]
