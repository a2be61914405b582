"""How far the section kernels' ``max_step`` can go: a tolerance study.

Usage: ``PYTHONPATH=src python analysis/max_step_study.py [--n 1000] [--grid 48]
[--steps 0.02,0.03,0.04] [--json OUT]``. The figures are recorded in
``docs/performance.md`` ("Faster batches").

* **The bench's initial conditions** (``fowalk bench``: case2 on its gait, ``n``
  perturbed copies of the first left-touchdown state, 10 strides, rtol 1e-9): each run of
  :func:`~fowalk.sim.engine.strides_fast` at each ``max_step`` against a tight reference
  (rtol = atol = 1e-12, ``max_step`` 0.005 s, so four times as many guard check points):
  the same event sequence (guard, leg, outcome), the largest difference of the mechanical
  section states and of the event times, and the steps per stride.
* **A basin's cells** (``--grid`` squared cells of case2, ``vx`` x ``y``, 20 strides, the
  batch engine through :func:`fowalk.sweeps.basins.run_sweep`): the cells whose class
  differs from the tight reference's (rtol 1e-11, ``max_step`` 0.01 s) and from the
  default's (rtol 1e-9, 0.02 s).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def bench_ics(n: int, steps: list[float]) -> dict:
    from fowalk.bench import _perturbed, walking_start
    from fowalk.model.registry import model_of
    from fowalk.sim import engine

    p, y0, c0, t0 = walking_start("case2")
    m = model_of(p)
    n_dyn = int(getattr(m.module, "N_DYN", m.n_err))
    sec = engine.strides_fast(p, None, y0, c0, t0, 2, rtol=1e-9, max_step=0.02)
    ys = _perturbed(m, sec.section_states[1], n, 0)
    cs, ts = int(sec.section_modes[1]), float(sec.section_times[1])

    def runs(rtol: float, ms: float) -> tuple[list, float]:
        t = time.perf_counter()
        out = [engine.strides_fast(p, None, y, cs, ts, 10, rtol=rtol, max_step=ms) for y in ys]
        return out, time.perf_counter() - t

    ref, _ = runs(1e-12, 0.005)
    res = {}
    for ms in steps:
        out, wall = runs(1e-9, ms)
        same = dy = dt = 0.0
        for a, b in zip(out, ref, strict=True):
            if a.outcome == b.outcome and np.array_equal(a.event_codes, b.event_codes):
                same += 1
                d = a.section_states[:, :n_dyn] - b.section_states[:, :n_dyn]
                dy = max(dy, float(np.abs(d).max()))
                dt = max(dt, float(np.abs(a.event_times - b.event_times).max()))
        strides = sum(len(r.section_times) - 1 for r in out)
        res[ms] = dict(
            same_events=int(same),
            runs=n,
            max_state_diff=dy,
            max_event_time_diff=dt,
            steps_per_stride=sum(r.n_steps for r in out) / strides,
            us_per_stride=1e6 * wall / strides,
        )
        print(f"max_step {ms}: {res[ms]}", flush=True)
    return res


def basin_cells(grid: int, steps: list[float]) -> dict:
    from fowalk.maps.section import strobe_section
    from fowalk.model.params import preset, with_overrides
    from fowalk.stability.orbits import find_orbit, initial_guess
    from fowalk.sweeps import basins

    on_gait = dict(clock_phase0=0.0, startup_speed_mps=1.2, startup_hold_s=0.0,
                   startup_ramp_s=0.0)  # fmt: skip
    p = with_overrides(preset("case2"), on_gait)
    sec = strobe_section(p)
    orbit = find_orbit(p, sec, initial_guess(p, sec, start="midstride", duration=15.0))

    def cls(rtol: float, ms: float) -> np.ndarray:
        spec = basins.BasinSpec(axes=("vx", "y"), grid=(grid, grid), strides=20, rtol=rtol,
                                max_step=ms)  # fmt: skip
        r = basins.run_sweep(spec, p, orbit=orbit, backend="serial", threads=2)
        return r.dataset["outcome"].values

    tight = cls(1e-11, 0.01)
    default = cls(1e-9, 0.02)
    res = {"tight_vs_default": int((tight != default).sum()), "cells": grid * grid}
    for ms in steps:
        c = cls(1e-9, ms)
        res[ms] = dict(vs_tight=int((c != tight).sum()), vs_default=int((c != default).sum()))
        print(f"basin max_step {ms}: {res[ms]}", flush=True)
    print(res, flush=True)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="bench ICs (0: skip)")
    ap.add_argument("--grid", type=int, default=48, help="basin cells per axis (0: skip)")
    ap.add_argument("--steps", default="0.02,0.025,0.03,0.035,0.04")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    steps = [float(s) for s in a.steps.split(",")]
    out = {"bench_ics": bench_ics(a.n, steps)} if a.n > 0 else {}
    if a.grid > 0:
        out["basin"] = basin_cells(a.grid, steps)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({k: {str(kk): vv for kk, vv in v.items()} for k, v in out.items()}, fh,
                      indent=2)  # fmt: skip


if __name__ == "__main__":
    main()
