"""Wall time of the full-resolution Fig. 3e phase diagram (6 × 6 cases).

    stack/run python3 benchmarks/bench_phase_diagram.py [--workers 2] [--quick] [--nested | --no-nested]

Runs the shipped study file fig3e.toml into a fresh temporary folder (so
nothing is resumed) and prints each case's time and Newton iterations, the
wall time, cases per minute and the load average (1 min) before and after.
Each worker process imports DOLFINx once and keeps FFCx's compiled forms
across its cases; meshes come from the mesh cache (one per α).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from fibrousx import sweep


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--nested", action=argparse.BooleanOptionalAction, default=None,
                   help="[solver] nested = true / false (default: the case's default, nested for FibrousWang)")
    args = p.parse_args()
    import fibrousx.studies

    study = sweep.load(Path(fibrousx.studies.__file__).with_name("fig3e.toml"), quick=args.quick)
    if args.nested is not None:
        study["base"].setdefault("solver", {})["nested"] = args.nested
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        rows = sweep.run(study, out, workers=args.workers)
        wall = time.perf_counter() - t0
    print(f"\n{'case':28s} {'status':10s} {'DOFs':>7s} {'Newton':>7s} {'seconds':>8s} {'X_t/R':>9s}")
    for r in rows:
        print(f"{r['case']:28s} {r['status']:10s} {r['dofs']:>7} {r['newton_iterations']:>7} {r['seconds']:>8} "
              f"{str(r['X_t_over_R']):>9s}")  # a censored reach reads ">bound"
    print(f"\n{len(rows)} cases, {args.workers} workers: wall time {wall:.0f} s, {60 * len(rows) / wall:.1f} cases "
          f"per minute (load average {load:.1f} before, {os.getloadavg()[0]:.1f} after); "
          f"sum of case times {sum(float(r['seconds']) for r in rows):.0f} s; "
          f"Newton iterations {sum(int(r['newton_iterations']) for r in rows)}")


if __name__ == "__main__":
    main()
