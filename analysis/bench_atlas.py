"""Timing of a two-parameter atlas map: cells per second and the total time.

Run: ``PYTHONPATH=src python analysis/bench_atlas.py [N] [MAP] [out.json]`` (default 64 and
``pushoff``). Prints one line (and writes the JSON of :func:`fowalk.bench.bench_atlas` to
``out.json`` if given).

The map: case 2's 1.2 m/s gait (``fp_offset_m`` holding the speed) over N x N cells of a
named map (:data:`fowalk.atlas.maps.MAPS`; ``pushoff``: push-off angle 15-60 deg x push-off
duration 0.1-0.4 T, the a-priori ranges), loky on 2 workers: the serial seed column, then
the rows. Every cell: Newton from its neighbour, the multipliers with feedback, the frozen
map's under the three frozen-placement readings, the monitors and the admissibility. The
target is 64 x 64 within 300 s on 2 cores. Timings on a shared machine are noisy (the load
average is in the output).
"""

from __future__ import annotations

import json
import sys

from fowalk.bench import ATLAS_TARGET_S, bench_atlas


def main(argv: list[str]) -> int:
    n = int(argv[1]) if len(argv) > 1 else 64
    name = argv[2] if len(argv) > 2 else "pushoff"
    r = bench_atlas(map=name, n=n)
    met = "met" if r["target_met"] else ("NOT met" if n >= 64 else "n/a below 64 x 64")
    print(f"{name} {n}x{n}: {r['cells']} cells in {r['total_s']:.1f} s -> "
          f"{r['cells_per_s']:.2f} cells/s ({r['s_per_cell_per_worker']:.3f} s per cell per "
          f"worker, seed column {r['seed_column_s']:.1f} s, {r['workers']} workers); "
          f"status {r['status_counts']}; load {r['load_average_1min']:.1f}; "
          f"target {ATLAS_TARGET_S:g} s: {met}")  # fmt: skip
    if len(argv) > 3:
        with open(argv[3], "w") as fh:
            json.dump(r, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
