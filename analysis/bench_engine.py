"""Benchmark the compiled engine against the reference engine.

Usage: ``PYTHONPATH=src python analysis/bench_engine.py [--preset case2] [--rtol 1e-9]
[--n-batch 1000] [--strides 10] [--max-step 0.02] [--section-max-step S] [--json]``
(``--section-max-step``: a larger step for the section-only runs and the batch alone).
The figures are recorded in ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import json

from fowalk.bench import bench_engine


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="case2")
    ap.add_argument("--rtol", type=float, default=1e-9)
    ap.add_argument("--n-batch", type=int, default=1000)
    ap.add_argument("--strides", type=int, default=10)
    ap.add_argument("--n-jobs", type=int, default=-1)
    ap.add_argument("--max-step", type=float, default=0.02, help="largest step (s), both engines")
    ap.add_argument(
        "--section-max-step",
        type=float,
        default=None,
        help="largest step (s) of strides_fast and the batch (default: --max-step)",
    )
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    a = ap.parse_args()
    res = bench_engine(a.preset, a.rtol, a.n_batch, a.strides, n_jobs=a.n_jobs, max_step=a.max_step,
                       section_max_step=a.section_max_step)  # fmt: skip
    if a.json:
        print(json.dumps(res, indent=2))
        return
    for k, v in res.items():
        print(f"{k:>24s}  {v:.4g}" if isinstance(v, float) else f"{k:>24s}  {v}")


if __name__ == "__main__":
    main()
