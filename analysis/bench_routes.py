"""The engine routes on one stride: numba DOP853 against CasADi integrators.

    PYTHONPATH=src python analysis/bench_routes.py [--preset case2] [--rtol 1e-9] [--json]

:func:`bench_routes` times one stride of a preset's gait on the compiled engine and on
CasADi's integrators (CVODES, and the explicit Runge-Kutta with and without JIT); the
figures are in ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import numpy as np

from fowalk.bench import machine_info
from fowalk.model.equations import S
from fowalk.model.params import preset


def bench_routes(name: str = "case2", rtol: float = 1e-9, *, repeats: int = 3) -> dict[str, Any]:
    """Two engine routes on the same stride: numba DOP853 against CasADi integrators.

    One stride of the preset's gait (started on it, :func:`fowalk.model.params.on_gait`). The
    numba engine (:func:`fowalk.sim.engine.strides_fast`) integrates it with the whole hybrid
    logic: breakpoints, guard checks, event location, resets. The CasADi routes are given
    the stride's mode sequence and event times from the reference engine and integrate only
    the smooth pieces (:meth:`fowalk.stability.shooting.ShootingProblem.flow`), so they are timed on
    less work than a CasADi engine would do: the event location and the hybrid logic
    between calls are left out. Routes: ``cvodes`` (Adams), ``erk`` (CasADi's adaptive
    Runge-Kutta 5(4), which also offers events) and ``erk_jit`` (the same wrapped in a
    function compiled to C with the system compiler; left out without one).

    Returns
    -------
    dict
        ``<route>_s_per_stride`` (minimum over ``repeats``), ``<route>_defect`` (largest
        absolute difference of X, Y, VX, VY (m, m/s) at the piece ends against the reference
        stride at rtol 1e-11), ``numba_s_per_stride`` (one clock period, from the
        section state), ``numba_defect`` (``abs(Y, VX, VY after one period - start)``: the orbit
        is periodic), ``numba_sections_s_per_stride`` (the same period with
        :func:`fowalk.sim.engine.strides_fast`), ``erk_jit_compile_s``, the settings and the
        machine.
    """
    import shutil

    import casadi as ca

    from fowalk.maps.returnmap import crossing_index
    from fowalk.maps.section import strobe_section
    from fowalk.model.params import on_gait
    from fowalk.sim import engine
    from fowalk.stability.orbits import find_orbit
    from fowalk.stability.shooting import ShootingProblem

    p = on_gait(preset(name))
    sec = strobe_section(p)
    orbit = find_orbit(p, sec)
    out: dict[str, Any] = {"preset": name, "rtol": rtol}

    def timed(f) -> tuple[float, Any]:
        best, val = math.inf, None
        for _ in range(repeats):
            t = time.perf_counter()
            val = f()
            best = min(best, time.perf_counter() - t)
        return best, val

    routes = ["cvodes", "erk"] + (["erk_jit"] if shutil.which("cc") or shutil.which("gcc") else [])
    for route in routes:
        prob = ShootingProblem(orbit, rtol=rtol, plugin="cvodes" if route == "cvodes" else "erk",
                               jit=route == "erk_jit")  # fmt: skip
        starts, t, h = prob._starts(prob.w_reference)
        xs = [ca.DM(x) for x in starts]
        tc = time.perf_counter()
        for seg in prob.segments:  # built (and, for erk_jit, compiled) before the timing
            prob.integrator(seg.mode)
        if route == "erk_jit":
            out["erk_jit_compile_s"] = time.perf_counter() - tc
        wall, ends = timed(
            lambda prob=prob, xs=xs, t=t, h=h: [
                prob.flow(k, xs[k], float(t[k]), float(h[k])) for k in range(prob.n_seg)
            ]
        )
        ref = [np.asarray(prob.reference.events[k].y_before[:4]) for k in range(prob.n_seg - 1)]
        d = [np.abs(np.asarray(ends[k]).ravel()[:4] - ref[k]).max() for k in range(prob.n_seg - 1)]
        out[f"{route}_s_per_stride"] = wall
        out[f"{route}_defect"] = float(max(d))
        out["segments"] = prob.n_seg

    engine.compile_engine()
    t0, T = sec.time(crossing_index(p)), sec.period
    y0 = sec.to_state(orbit.z)
    wall, r = timed(
        lambda: engine.simulate_fast(
            p, y0, sec.contacts, t0=t0, duration=T, rtol=rtol, atol=rtol, sample_dt=T
        )  # fmt: skip
    )
    out["numba_s_per_stride"] = wall
    mass = [S.Y, S.VX, S.VY]  # X advances by the stride length
    out["numba_defect"] = float(np.abs(r.y_final[mass] - y0[mass]).max())
    # the same period in the section-only kernel (no time series, no Python objects)
    pv = p.vector()
    out["numba_sections_s_per_stride"], _ = timed(
        lambda: engine.strides_fast(pv, p.model, y0, sec.contacts, t0, 10, rtol=rtol, max_time=T)
    )
    out.update(machine_info())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="case2")
    ap.add_argument("--rtol", type=float, default=1e-9)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = bench_routes(args.preset, args.rtol)
    if args.json:
        print(json.dumps(res))
        return
    print(f"numba strides_fast {1e3 * res['numba_sections_s_per_stride']:8.3f} ms per stride")
    for route in ("numba", "cvodes", "erk", "erk_jit"):
        if f"{route}_s_per_stride" in res:
            print(f"{route:8s} {1e3 * res[f'{route}_s_per_stride']:8.3f} ms per stride, "
                  f"max |state - reference| {res[f'{route}_defect']:.1e}")  # fmt: skip


if __name__ == "__main__":
    main()
