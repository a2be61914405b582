"""Timing of an MFPT curve on the batch engine: strides per second and the total time.

Run: ``PYTHONPATH=src python analysis/bench_robustness.py [WALKERS] [MAX_STEPS] [out.json]``
(default 334 walkers of at most 1000 steps). Prints one line per cell and a summary line
(and writes the JSON to ``out.json`` if given). ``bench_robustness.py --cell [WALKERS]``
times one cell (fp on, sigma 5 mm, default 200 walkers) in this process on 2 threads, in
wall and CPU time: on a shared machine the CPU time is the figure that does not depend on
the load (strides per CPU second; an idle 2-core machine runs about twice that per second).

The curve: case 2's gait on Gaussian foothold heights (sigma 2, 5 and 10 mm), foot
placement on and frozen at the gait's values, ``WALKERS`` walkers per cell capped at
``MAX_STEPS`` steps (footholds; the walker takes two per stride), through
:func:`fowalk.robustness.mfpt.run_mfpt` (loky, 2 workers, blocks of 50 walkers). The
budget is ``6 x WALKERS x MAX_STEPS / 2`` strides (10^6 by default); walkers that fall
end early, so the strides simulated (counted from the steps taken) are fewer. The time
includes the orbit solves of the two settings (serial, in this process) and the worker
start-up. Timings on a shared machine are noisy (the load average is in the output).
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from fowalk.model.registry import preset
from fowalk.robustness.mfpt import gait_start, run_mfpt

SIGMAS = (0.002, 0.005, 0.01)
FPS = ("on", "frozen")


def cell(walkers: int = 200, max_steps: int = 1000) -> dict:
    """One cell (fp on, sigma 5 mm) in this process, 2 threads: wall and CPU seconds."""
    from fowalk.robustness.mfpt import mfpt_monte_carlo

    params = preset("case2")
    gait_start(params, "on")  # the orbit solve and the engine load, not timed
    w0, c0 = time.perf_counter(), time.process_time()
    e = mfpt_monte_carlo(params, 0.005, fp="on", n_walkers=walkers, max_steps=max_steps,
                         n_jobs=2)  # fmt: skip
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    strides = float(np.sum(e.steps)) / 2.0
    out = {"walkers": walkers, "strides": strides, "wall_s": wall, "cpu_s": cpu,
           "strides_per_s": strides / wall, "strides_per_cpu_s": strides / cpu,
           "load_average_1min": os.getloadavg()[0], "message": e.message}  # fmt: skip
    print(f"one cell: {strides:.0f} strides in {wall:.1f} s wall, {cpu:.1f} s CPU -> "
          f"{strides / wall:.0f} strides/s, {strides / cpu:.0f} strides per CPU s (including "
          f"the orbit solve); load {out['load_average_1min']:.1f}; {e.message}")  # fmt: skip
    return out


def main(argv: list[str]) -> int:
    if len(argv) > 1 and argv[1] == "--cell":
        cell(int(argv[2]) if len(argv) > 2 else 200)
        return 0
    walkers = int(argv[1]) if len(argv) > 1 else 334
    max_steps = int(argv[2]) if len(argv) > 2 else 1000
    params = preset("case2")
    t0 = time.perf_counter()
    for fp in FPS:  # the orbit solves, timed apart (run_mfpt repeats them)
        gait_start(params, fp)
    t_orbit = time.perf_counter() - t0
    t0 = time.perf_counter()
    est = run_mfpt(params, SIGMAS, fp=FPS, n_walkers=walkers, max_steps=max_steps, seed=0,
                   backend="loky", n_jobs=2, block=50)  # fmt: skip
    total = time.perf_counter() - t0
    cells = {}
    strides = 0.0
    for (fp, sigma), e in est.items():
        s = float(np.sum(e.steps)) / 2.0  # two footholds per stride
        strides += s
        cells[f"{fp} {sigma:g}"] = {"mfpt": e.mfpt, "interval": list(e.interval),
                                    "falls": e.falls, "walkers": e.walkers,
                                    "status": e.status.value, "strides": s}  # fmt: skip
        print(f"fp {fp:6s} sigma {1000 * sigma:4.1f} mm: {e.message}")
    budget = len(SIGMAS) * len(FPS) * walkers * max_steps / 2
    out = {"walkers": walkers, "max_steps": max_steps, "sigmas": list(SIGMAS), "fp": list(FPS),
           "budget_strides": budget, "strides": strides, "total_s": total,
           "orbit_s": t_orbit, "strides_per_s": strides / total,
           "load_average_1min": os.getloadavg()[0], "cells": cells}  # fmt: skip
    print(f"{budget:.3g} strides budgeted, {strides:.3g} simulated in {total:.1f} s -> "
          f"{strides / total:.0f} strides/s (orbit solves {t_orbit:.1f} s, counted in the "
          f"total again); load {out['load_average_1min']:.1f}")  # fmt: skip
    if len(argv) > 3:
        with open(argv[3], "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
