"""The same study table from 1 local worker, 2 local workers and a local Ray instance.

Run: ``PYTHONPATH=src python benchmarks/check_study_determinism.py [--spec
studies/population_1000.toml] [--n 200]``

Runs the first ``--n`` samples of the study three times (``--workers 1``, ``--workers 2``,
``--ray`` with a local instance of 2 CPUs) into a temporary folder and compares the three
``results.csv`` cell by cell, except the timing columns (:data:`TIMING_COLUMNS`: wall time,
real-time factor, controller step time, which measure the machine). Prints the number of rows,
of compared cells, of differing cells (must be 0) and each run's wall time.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(REPO / "studies" / "population_1000.toml"))
    ap.add_argument("--n", type=int, default=200)
    args = ap.parse_args()
    from cocarry.system.study import TIMING_COLUMNS, load_study, run_study

    spec = load_study(args.spec).with_changes(n=args.n)
    tables = {}
    with tempfile.TemporaryDirectory() as d:
        for label, kw in (("1 worker", {"workers": 1}), ("2 workers", {"workers": 2}),
                          ("Ray (local, 2 CPUs)", {"ray": True, "workers": 2})):
            t0 = time.perf_counter()
            run_study(spec, Path(d) / label.split()[0], progress=True, report=False, **kw)
            print(f"{label}: {spec.n_runs} runs in {time.perf_counter() - t0:.1f} s")
            with open(Path(d) / label.split()[0] / "results.csv") as f:
                tables[label] = list(csv.DictReader(f))
    ref = tables["1 worker"]
    cols = [c for c in ref[0] if c not in TIMING_COLUMNS]
    bad = 0
    for label, t in tables.items():
        diff = sum(a[c] != b[c] for a, b in zip(ref, t, strict=True) for c in cols)
        print(f"{label}: {len(t)} rows, {len(t) * len(cols)} cells compared, {diff} differ")
        bad += diff + (len(t) != len(ref))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
