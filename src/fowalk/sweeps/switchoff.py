"""The switch-off experiment (paper Fig. 11): freeze foot placement in the middle of a walk.

1. Walk ``before_s`` (30 s) with foot-placement feedback, from the periodic gait (the
   stroboscopic fixed point, at a crossing after the start-up ramp) or from standing with
   the preset's start-up.
2. At the end of that run, change the parameters for real, ``dataclasses.replace(params,
   fp_feedback=False, fp_frozen_dx_m=v)``, and continue ``after_s`` (60 s) from the final
   state and contacts (``t0`` = the end time). ``v`` is the orbit's own touchdown value
   (:func:`fowalk.stability.orbits.frozen_placement`) and ``v -+ delta_m`` (default 1 cm), plus a
   control branch that keeps the feedback on. From standing (no orbit), ``v`` is the mean
   placement target of the last two touchdowns before the switch. Every reading's held
   value (``fp_frozen_reading``: the target ahead of the CoM, the step from the stance
   foot, the inter-leg angle) is set from the same touchdowns, and the offset moves the
   one the reading holds (:func:`held_placement`).
3. Each branch reports its new steady speed, or the fall and when. The steady speed is
   the mean over one period of the stride speeds (left touchdown to left touchdown) once
   they repeat with a period of 1 to 4 strides within ``2e-3`` m/s over two periods; a
   branch that has not settled reports the mean and spread of its last 6 strides.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from fowalk.model.equations import S
from fowalk.model.params import ParameterError, Range, WalkerParams
from fowalk.util import get_logger

__all__ = ["AFTER_S", "BEFORE_S", "DELTA_M", "DELTA_RANGE", "held_placement", "run_switch_off"]

#: Offset (m) of the two nearby frozen placements around the orbit's value.
DELTA_M = 0.01
#: Valid durations before and after the switch (s) and offsets (m); the command line's
#: options use the same objects.
BEFORE_S = Range(0.0, 1e4, "s", open_lo=True)
AFTER_S = Range(0.0, 1e4, "s", open_lo=True)
DELTA_RANGE = Range(0.0, 0.5, "m", open_lo=True)
SETTLE_TOL = 2e-3  # m/s: stride speeds that repeat to this are a steady gait
MAX_PERIOD = 4


def _simulate(engine: str, params: WalkerParams, y0, c0, *, t0: float, duration: float,
              rtol: float):  # fmt: skip
    from fowalk.sim.api import simulate

    return simulate(params, y0, c0, engine=engine, t0=t0, duration=duration, rtol=rtol, atol=rtol)


def _left_touchdowns(r) -> tuple[np.ndarray, np.ndarray]:
    td = r.events_of("touchdown", leg=0)
    return np.array([e.t for e in td]), np.array([e.y_after[S.X] for e in td])


def stride_speeds(r) -> tuple[np.ndarray, np.ndarray]:
    """Times (s, end of each stride) and mean speeds (m/s) between left touchdowns."""
    t, x = _left_touchdowns(r)
    if t.size < 2:
        return np.zeros(0), np.zeros(0)
    return t[1:], np.diff(x) / np.diff(t)


def steady_speed(v: np.ndarray, dt: np.ndarray | None = None) -> dict:
    """Steady speed of a stride-speed sequence (see the module docstring).

    With the stride durations ``dt`` the speed of a period is ``sum dx / sum dt`` (a gait
    with two left touchdowns per clock period has strides of unequal duration).
    """
    dt = np.ones_like(v) if dt is None else np.asarray(dt, dtype=float)
    for p in range(1, MAX_PERIOD + 1):
        if v.size < 3 * p:
            break
        last = v[-2 * p :]
        prev = v[-3 * p : -p]
        if np.all(np.abs(last - prev) <= SETTLE_TOL):
            sp = float(np.sum(v[-p:] * dt[-p:]) / np.sum(dt[-p:]))
            return {"settled": True, "period": p, "speed_mps": sp}
    tail = v[-6:] if v.size else v
    return {
        "settled": False,
        "period": None,
        "speed_mps": float(np.mean(tail)) if tail.size else None,
        "spread_mps": float(np.ptp(tail)) if tail.size else None,
    }


def _frozen_at_touchdowns(r, params: WalkerParams, n: int = 2) -> dict:
    """The held values (:func:`fowalk.model.walker_sections.freeze`'s ``info``) of the
    last ``n`` touchdowns of run ``r``: what the law gave there, under every reading."""
    from fowalk.model.walker_sections import freeze

    td = r.events_of("touchdown")[-n:]
    if not td:
        raise RuntimeError("no touchdown before the switch: nothing to freeze")
    return freeze(params, td)[1]


def held_placement(params: WalkerParams, info: dict, offset_m: float) -> WalkerParams:
    """``params`` with placement frozen at the held values ``info`` (``frozen_dx_m``,
    ``frozen_step_m``, ``frozen_interleg_rad``), the one the reading holds moved by
    ``offset_m`` (m).

    Every reading's value is set, so the branch at offset 0 lands the feet where the law
    did whichever value ``fp_frozen_reading`` (or ``fp_frozen_blend``) reads. The offset
    moves the value that is read: the target ahead of the CoM (``com``), the step from the
    stance foot (``stance-foot``; both under a blend) or the inter-leg angle by
    ``offset_m / leg_length_m`` (``leg-angle``: ``offset_m`` at the foot of a near-vertical
    leg).
    """
    reading = params.fp_frozen_reading
    blend = params.fp_frozen_blend != 0.0
    dx_off = offset_m if reading == "com" else 0.0
    step_off = offset_m if reading == "stance-foot" or blend else 0.0
    angle_off = offset_m / params.leg_length_m if reading == "leg-angle" else 0.0
    return dataclasses.replace(
        params,
        fp_feedback=False,
        fp_frozen_dx_m=float(info["frozen_dx_m"]) + dx_off,
        fp_frozen_step_m=float(info["frozen_step_m"]) + step_off,
        fp_frozen_interleg_rad=float(info["frozen_interleg_rad"]) + angle_off,
    )


def _branch_name(params: WalkerParams, dx: float, offset: float) -> str:
    if params.fp_frozen_reading == "com" and params.fp_frozen_blend == 0.0:
        return f"frozen {dx:.4f} m ({100 * offset:+.0f} cm)"
    return f"frozen {params.fp_frozen_reading} ({100 * offset:+.0f} cm)"


def _held_values(info: dict) -> dict[str, float]:
    """The held values as the parameter fields they set."""
    return {f"fp_{k}": float(info[k]) for k in ("frozen_dx_m", "frozen_step_m",
                                                "frozen_interleg_rad")}  # fmt: skip


def _touchdown_anchors(r) -> np.ndarray:
    """Foot (heel) position relative to the mass at every touchdown of run ``r`` (m)."""
    return np.array([e.y_after[S.L_ANCHOR + 3 * e.leg] - e.y_after[S.X]
                     for e in r.events_of("touchdown")])  # fmt: skip


def _section_series(r, section) -> dict[str, np.ndarray]:
    """Section coordinates y, vx, vy at every stroboscopic crossing inside run ``r``."""
    t = r.t
    if t.size < 2:
        return {"t": np.zeros(0), "y": np.zeros(0), "vx": np.zeros(0), "vy": np.zeros(0)}
    n0 = math.ceil(t[0] / section.period - ((section.phase - section.phase0) % 1.0)) - 1
    ts = []
    n = max(n0, 0)
    while True:
        tn = section.time(n)
        if tn > t[-1]:
            break
        if tn >= t[0]:
            ts.append(tn)
        n += 1
    ts = np.array(ts)
    # the samples hold both sides of every event; keep the last sample at each time
    keep = np.append(np.diff(t) > 0, True)
    tt, yy = t[keep], r.y[keep]
    return {
        "t": ts,
        "y": np.interp(ts, tt, yy[:, S.Y]),
        "vx": np.interp(ts, tt, yy[:, S.VX]),
        "vy": np.interp(ts, tt, yy[:, S.VY]),
    }


def _run_branch(engine: str, name: str, p2: WalkerParams, r1, *, t0: float, after_s: float,
                rtol: float, sec) -> tuple[dict, dict]:  # fmt: skip
    """One branch after the switch, continued from the end of ``r1``: (report row, series)."""
    t_switch = float(r1.t[-1])
    r2 = _simulate(engine, p2, r1.y_final, r1.contacts_final, t0=t_switch, duration=after_s,
                   rtol=rtol)  # fmt: skip
    st, sp = stride_speeds(r2)
    b = {
        "branch": name,
        "fp_feedback": p2.fp_feedback,
        "fp_frozen_dx_m": None if p2.fp_feedback else p2.fp_frozen_dx_m,
        "status": r2.status.value,
        "message": r2.message,
        "strides": int(sp.size),
    }
    if r2.ok:
        b["steady"] = steady_speed(sp[1:], np.diff(st))
        b["fell_after_switch_s"] = None
    else:
        b["steady"] = None
        b["fell_at_s"] = float(r2.t[-1]) - t0
        b["fell_after_switch_s"] = float(r2.t[-1]) - t_switch
    series = {
        "stride_t": st, "stride_v": sp, "ok": r2.ok, "t_end": float(r2.t[-1]),
        "y_final": r2.y_final.copy(), "touchdown_anchor_rel": _touchdown_anchors(r2),
        **_section_series(r2, sec),
    }  # fmt: skip
    return b, series


def run_switch_off(
    params: WalkerParams,
    *,
    start: str = "auto",
    before_s: float = 30.0,
    after_s: float = 60.0,
    delta_m: float = DELTA_M,
    engine: str = "fast",
    rtol: float = 1e-9,
    label: str | None = None,
    progress: bool = False,
    orbit=None,
) -> tuple[dict, dict]:
    """Run the experiment; returns ``(report, series)`` (series: arrays for the figure).

    Parameters
    ----------
    params : WalkerParams
        With foot-placement feedback (a preset).
    start : {"auto", "orbit", "standing"}
        ``auto``: the orbit if one is found, else standing.
    before_s, after_s : float
        Seconds before and after the switch.
    delta_m : float
        Offset (m) of the two nearby frozen placements.
    orbit : Orbit, optional
        The gait of ``params`` (default: :func:`fowalk.stability.orbits.find_orbit`). The
        walk starts on the orbit's own section (its crossing after the start-up ramp),
        and the section series are sampled on it if it is a strobe section.
    """
    from fowalk.maps.returnmap import section_start
    from fowalk.maps.section import strobe_section
    from fowalk.stability.orbits import find_orbit, frozen_placement

    if start not in ("auto", "orbit", "standing"):
        raise ParameterError(f"start = {start!r} is not valid; choose auto, orbit or standing")
    for name, v, valid in (("before", before_s, BEFORE_S), ("after", after_s, AFTER_S),
                           ("delta", delta_m, DELTA_RANGE)):  # fmt: skip
        if not (math.isfinite(v) and valid.contains(v)):
            raise ParameterError(f"{name} = {v!r} is out of range; valid range {valid}")
    if not params.fp_feedback:
        raise ParameterError("fp_feedback = false: the experiment starts with feedback on")
    if engine not in ("reference", "fast"):
        raise ParameterError(f"engine = {engine!r} is not valid; choose reference or fast")

    def say(msg: str) -> None:
        if progress:
            get_logger(__name__).info("switch-off: %s", msg)

    t_wall = time.perf_counter()
    sec = strobe_section(params)
    report: dict[str, Any] = {
        "preset": label,
        "model": params.model,
        "engine": engine,
        "before_s": before_s,
        "after_s": after_s,
        "delta_m": delta_m,
    }
    if start in ("auto", "orbit"):
        say("finding the periodic gait")
        try:
            orbit = find_orbit(params, engine=engine) if orbit is None else orbit
        except RuntimeError as exc:
            report["orbit"] = {"found": False, "message": str(exc)}
        else:
            report["orbit"] = {"found": bool(orbit.converged), "message": orbit.message,
                               "speed_mps": float(orbit.speed_mps)}  # fmt: skip
            if not orbit.converged:
                orbit = None
        if orbit is None and start == "orbit":
            report.update(start="orbit", status="no_orbit", branches=[])
            return report, {}
    if orbit is not None:
        # the orbit's own section: its z means nothing on another one
        t0, y0 = section_start(orbit.z, params, orbit.section)
        c0 = orbit.section.contacts
        if orbit.section.kind == "strobe":
            sec = orbit.section
        _, finfo = frozen_placement(orbit)
        report["orbit"]["frozen_dx_m"] = finfo["frozen_dx_m"]
        report["orbit"]["frozen_values"] = _held_values(finfo)
        report["start"] = "orbit"
    else:
        t0, y0, c0 = 0.0, None, None
        report["start"] = "standing"
    say(f"walking {before_s:g} s with feedback from the {report['start']} start")
    r1 = _simulate(engine, params, y0, c0, t0=t0, duration=before_s, rtol=rtol)
    t_switch = float(r1.t[-1])
    st1, sp1 = stride_speeds(r1)
    report["before"] = {
        "status": r1.status.value,
        "message": r1.message,
        "t_start_s": t0,
        "t_end_s": t_switch,
        "speed_last_strides_mps": steady_speed(sp1[1:], np.diff(st1)),
    }
    series: dict[str, Any] = {
        "t_start": t0,
        "t_switch": t_switch,
        "before": {
            "stride_t": st1,
            "stride_v": sp1,
            "y_final": r1.y_final.copy(),
            **_section_series(r1, sec),
        },
        "branches": {},
    }
    if not r1.ok:
        report.update(status="fell_before_switch", t_switch_s=None, branches=[])
        report["fell_at_s"] = t_switch - t0
        report["elapsed_s"] = time.perf_counter() - t_wall
        return report, series
    if orbit is not None:
        held, base_src = finfo, "orbit touchdown value"
    else:
        held, base_src = _frozen_at_touchdowns(r1, params), "last two touchdowns"
    base = float(held["frozen_dx_m"])
    report.update(status="switched", t_switch_s=t_switch, frozen_base_m=base,
                  frozen_base_source=base_src, frozen_reading=params.fp_frozen_reading,
                  frozen_values=_held_values(held))  # fmt: skip
    branches = [
        ("feedback on (control)", params),
        *[
            (_branch_name(params, base + d, d), held_placement(params, held, d))
            for d in (0.0, -delta_m, delta_m)
        ],
    ]
    out = []
    for name, p2 in branches:
        say(f"branch {name}: {after_s:g} s")
        b, s2 = _run_branch(engine, name, p2, r1, t0=t0, after_s=after_s, rtol=rtol, sec=sec)
        out.append(b)
        series["branches"][name] = s2
    report["branches"] = out
    report["elapsed_s"] = time.perf_counter() - t_wall
    return report, series
