"""Multiple shooting on an event section: the period is free, the last event closes the orbit.

On an event section (the state just after an event) of a model whose field, guards and
resets do not read the clock along the orbit, the orbit is cut at its ``n`` events, the
last of which is the section's. The unknowns are

* ``x_k``, shape ``(n_dyn,)`` for ``k = 0 .. n-1``: the dynamic state at the start of
  segment ``k`` (``x_0`` on the section, just after its event);
* ``h_k`` (s) for ``k = 0 .. n-1``: segment durations (their sum is the free period).

The residuals, each a function of ``W`` on its own:

``dynamics_defect`` (shape ``((n-1) n_dyn,)``)
    ``x_{k+1} - R_k(F_k(x_k; h_k))`` for the events inside the stride;
``event_condition`` (shape ``(n,)``)
    the guard of each segment's event at its end, the section's event last;
``periodicity`` (shape ``(n_dyn,)``)
    ``x_0 - R_{n-1}(F_{n-1}(x_{n-1}; h_{n-1}))``: the state after the section's event is
    the one the stride started from.

There is no clock: the system is square, ``n n_dyn + n`` equations in as many unknowns
(the flow direction is fixed by the event conditions). The multipliers are those of the
return map in section coordinates, ``DP = C (dP_x/dx_0) E``, with ``P_x`` the map of the
dynamic state from one crossing to the next (the inner rootfinder solves the defects and
event conditions for ``x_1 .. x_{n-1}, h`` given ``x_0``; CasADi differentiates through
it), ``E = dx_0/dz`` the derivative of the section's lift (central differences, step
1e-6: the charts are smooth) and ``C = dz/dy`` that of its coordinates
(:meth:`fowalk.stability.saltation.SectionChart.coords_jacobian`).

A dynamic state entry that drifts from stride to stride (a forward position) has no
periodic value: a model with one must keep it out of the dynamic entries (``N_DYN``) or
use a strobe section.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from fowalk.maps.returnmap import mode_after, mode_before
from fowalk.stability.casadi_model import (
    event_of,
    flow_expr,
    guard_expr,
    reset_expr,
)
from fowalk.stability.orbits import Orbit
from fowalk.stability.saltation import _fd, section_chart
from fowalk.stability.shooting import Segment, ShootingProblem, _fixed_breaks

__all__ = ["EventShootingProblem"]


def _clock_reads(problem: EventShootingProblem) -> list[str]:
    """The functions of the mode sequence that read the time (empty: autonomous)."""
    nd, m = problem.nd, problem.model
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", nd)
    p = ca.DM(problem.p)
    yf = problem._full(x)
    out = []
    for seg in problem.segments:
        if ca.depends_on(flow_expr(m, seg.mode, t, yf, p), t):
            out.append(f"the field of mode {m.mode(seg.mode).name}")
        g, tr = event_of(m, seg.mode, *seg.event, problem.variant)
        gv = guard_expr(g, t, yf, p)
        if isinstance(gv, ca.SX) and ca.depends_on(gv, t):
            out.append(f"the guard {seg.event[0]!r}")
        if ca.depends_on(reset_expr(m, g, tr, t, x, yf, p), t):
            out.append(f"the reset of {seg.event[0]!r}")
    return sorted(set(out))


class EventShootingProblem(ShootingProblem):
    """Multiple-shooting residuals of an orbit on an event section (module doc).

    Made by :class:`fowalk.stability.shooting.ShootingProblem` when the orbit's section is
    an event section; same parameters.

    Raises
    ------
    NotImplementedError
        The model reads the clock along the orbit (the period is then not free), or the
        section is not at an event of the log (the walker's apex), or two events coincide.
    StrideFailed
        The reference stride does not return to the section.
    """

    RESIDUALS = ("dynamics_defect", "event_condition", "periodicity")

    def __init__(
        self,
        orbit: Orbit,
        params: Any = None,
        *,
        rtol: float = 1e-12,
        plugin: str = "cvodes",
        jit: bool = False,
    ) -> None:
        self._setup(orbit, params, rtol, plugin, jit)
        self.chart = section_chart(self.section, self.params)
        if self.chart.event is None:
            raise NotImplementedError(
                "the section is not at an event of the mode sequence; multiple shooting needs "
                "a strobe section or an event section"
            )
        self.z_reference = np.asarray(orbit.z, dtype=float)
        self.dim = self.z_reference.size
        r = self.chart.stride(self.z_reference, 1e-11)
        self.reference = r
        self.t0 = float(r.t0)
        times = [r.t0] + [e.t for e in r.events]
        starts = [r.y0] + [e.y_after for e in r.events[:-1]]
        fixed = _fixed_breaks(self.model, self.p)
        segs, mode = [], self.chart.start(self.z_reference)[2]
        for k, ev in enumerate(r.events):
            if mode_before(self.model, ev) != mode:
                raise RuntimeError(f"event log out of order at t = {ev.t:.6f} s ({ev.name})")
            if k + 1 < len(r.events) and r.events[k + 1].t - ev.t < 1e-9:
                raise NotImplementedError("simultaneous events are not supported")
            breaks = fixed(times[k], times[k + 1], np.asarray(starts[k], dtype=float), mode)
            segs.append(Segment(mode, self.model.decode(mode), (ev.name, ev.leg), tuple(breaks)))
            mode = mode_after(self.model, ev)
        self.segments = tuple(segs)
        self.n_seg = len(segs)
        clock = _clock_reads(self)
        if clock:
            more = f" and {len(clock) - 1} more functions of the orbit" if len(clock) > 1 else ""
            raise NotImplementedError(
                f"{clock[0]}{more} read the clock: the period of an event-section orbit is "
                "then not free; use a strobe section"
            )
        self.nominal_times = times
        xs = [np.asarray(s[: self.nd], dtype=float) for s in starts]
        self.w_reference = self.pack(xs[0], xs[1:], np.diff(times))
        self._W = ca.MX.sym("W", self.n_unknowns)

    # ----------------------------------------------------------------------------------
    # unknowns
    # ----------------------------------------------------------------------------------
    @property
    def n_unknowns(self) -> int:
        return self.n_seg * self.nd + self.n_seg

    def pack(self, x0, xs, h) -> np.ndarray:
        """Stack ``x0 (n_dyn,)``, ``xs`` (``n_seg - 1`` states ``(n_dyn,)``), ``h (n_seg,)``."""
        return np.concatenate([np.ravel(x0)] + [np.ravel(x) for x in xs] + [np.ravel(h)])

    def unpack(self, W):
        """Inverse of :meth:`pack` (``x0`` first); numpy arrays and CasADi symbols."""
        n, nd = self.n_seg, self.nd
        xs = [W[k * nd : (k + 1) * nd] for k in range(n)]
        return xs[0], xs[1:], W[n * nd : n * nd + n]

    def _starts(self, W):
        x0, xs, h = self.unpack(W)
        t = [self.t0]
        for k in range(self.n_seg - 1):
            t.append(t[-1] + h[k])
        return [x0, *xs], t, h

    def dense_reference(self, sample_dt: float):
        """The reference stride again, sampled every ``sample_dt`` s (a SimResult)."""
        from fowalk.sim.api import simulate

        r = self.reference
        t0, y0, mode0 = self.chart.start(self.z_reference)
        return simulate(self.params, y0, mode0, engine="reference", t0=t0,
                        duration=float(r.t1 - r.t0), rtol=1e-11, atol=1e-11,
                        sample_dt=sample_dt)  # fmt: skip

    def section_z(self, W: np.ndarray) -> np.ndarray:
        """Section coordinates of the start state ``x_0`` of ``W``, shape ``(dim,)``."""
        y = np.array(self.reference.y0, dtype=float)
        y[: self.nd] = np.asarray(W[: self.nd], dtype=float)
        return self.chart.coords(self.t0, y)

    # ----------------------------------------------------------------------------------
    # residuals
    # ----------------------------------------------------------------------------------
    def _closing(self, W, starts, t, h, ends):
        k = self.n_seg - 1
        return starts[0] - self.reset(k, t[k] + h[k], ends[k])

    def event_condition_expr(self, W):
        starts, t, h, ends = self._ends(W)
        return ca.vertcat(*[self.guard(k, t[k] + h[k], ends[k]) for k in range(self.n_seg)])

    def periodicity_expr(self, W):
        return self._closing(W, *self._ends(W))

    def clock_consistency(self, W: np.ndarray) -> np.ndarray:
        """No clock on an event section: an empty residual."""
        return np.zeros(0)

    def _event_scales(self) -> list[float]:
        from fowalk.stability.shooting import _guard_scale

        return [_guard_scale(self.model, seg.event[0], self.p) for seg in self.segments]

    def residual_expr(self, W):
        """All residuals stacked (``n_unknowns`` entries), event conditions scaled as in
        :meth:`fowalk.stability.shooting.ShootingProblem.residual_expr`."""
        scale = self._event_scales()
        starts, t, h, ends = self._ends(W)
        n = self.n_seg
        dyn = [starts[k + 1] - self.reset(k, t[k + 1], ends[k]) for k in range(n - 1)]
        ev = [self.guard(k, t[k] + h[k], ends[k]) / scale[k] for k in range(n)]
        return ca.vertcat(*dyn, *ev, self._closing(W, starts, t, h, ends))

    # ----------------------------------------------------------------------------------
    # the return map and its Jacobian
    # ----------------------------------------------------------------------------------
    def stride_map_function(self, *, abstol: float | None = None) -> tuple[ca.Function, np.ndarray]:
        """CasADi map of the dynamic state between crossings, ``x_0 -> P_x(x_0)``.

        Returns
        -------
        Pmap : casadi.Function
            ``Pmap(v_guess, x0) -> (P_x(x0) (n_dyn,), v (n_inner,))`` with
            ``v = (x_1..x_{n-1}, h)`` solved by a Newton rootfinder.
        v0 : ndarray, shape (n_inner,)
            The nominal inner unknowns (the reference stride).
        """
        nd, n = self.nd, self.n_seg
        x0 = ca.MX.sym("x0", nd)
        v = ca.MX.sym("v", self.n_unknowns - nd)
        W = ca.vertcat(x0, v)
        starts, t, h, ends = self._ends(W)
        scale = self._event_scales()
        dyn = [starts[k + 1] - self.reset(k, t[k + 1], ends[k]) for k in range(n - 1)]
        ev = [self.guard(k, t[k] + h[k], ends[k]) / scale[k] for k in range(n)]
        G = ca.Function("G", [v, x0], [ca.vertcat(*dyn, *ev)])
        rf = ca.rootfinder("inner", "newton", G, {"abstol": self.inner_abstol(abstol),
                                                  "max_iter": 30})  # fmt: skip
        vg = ca.MX.sym("vg", self.n_unknowns - nd)
        vs = rf(vg, x0)
        s2, t2, h2, e2 = self._ends(ca.vertcat(x0, vs))
        Px = self.reset(n - 1, t2[-1] + h2[-1], e2[-1])
        return ca.Function("P", [vg, x0], [Px, vs]), self.w_reference[nd:]

    def stride_jacobian(self, abstol: float | None, z: np.ndarray) -> np.ndarray:
        """``DP = C (dP_x/dx_0) E`` at section coordinates ``z``, shape ``(dim, dim)``."""
        nd = self.nd
        Pmap, v0 = self.stride_map_function(abstol=abstol)
        xs = ca.MX.sym("x0", nd)
        vg = ca.MX.sym("vg", v0.size)
        Px, _ = Pmap(vg, xs)
        t0, y0, _ = self.chart.start(z)
        J = np.array(ca.Function("DPx", [vg, xs], [ca.jacobian(Px, xs)])(v0, y0[:nd]))
        y1 = np.array(y0, dtype=float)  # the crossing reached from z (C is taken there)
        y1[:nd] = np.array(Pmap(v0, y0[:nd])[0]).ravel()

        def lift(zz: np.ndarray) -> np.ndarray:
            return self.chart.start(zz)[1][:nd]

        z = np.asarray(z, dtype=float)
        E = _fd(lift, z, 1e-6 * self.chart.scales)
        C, _ = self.chart.coords_jacobian(t0, y1, nd)  # autonomous: no time column
        return C @ J @ E
