"""Event-driven simulation of any hybrid model of the interface (reference engine: scipy
DOP853).

The integrator is stepped by hand (``scipy.integrate.DOP853``, the stepper behind
``solve_ivp``) so that the hybrid logic stays explicit:

* integration stops at every *breakpoint*, a time known in advance at which the vector
  field is not smooth (the model's ``next_break`` hook; the walker: clock-phase knots of
  the rest length and stiffness profiles, end of the push-off foot trajectory, end of the
  swing transfer, touchdown arming edges, end of the desired-speed ramp), so the
  high-order method never steps across a kink;
* after each step every active guard is checked at the step ends and at interior points
  of the dense output (several sign changes within one step are not missed); the first
  crossing is located with ``scipy.optimize.brentq`` on the dense output to ``1e-13`` s;
* a guard with an arming condition is watched while it is armed: the arming is evaluated
  at the start of each segment and, for the guards disarmed there, again at every
  accepted step end (an arming that depends on the state turns on between breakpoints); a
  guard that arms is watched from that step end on, one that arms already on or below
  zero fires at once (its zero was crossed while it was disarmed);
* guards crossing within ``EVENT_TIME_TOL`` of each other are simultaneous and are applied
  in one go; after a reset a unilateral-force guard that is already clearly negative fires
  at once, one that sits on zero is not re-triggered (it must become positive first);
* a guard of kind ``fell`` or ``nonphysical`` (the walker: a fall, a pulling contact
  under strict contact), too many events within the model's Zeno window and a solver
  failure end the run with an :class:`~fowalk.sim.results.Outcome` and a message.

The model enters only through :func:`fowalk.model.backend.bind` (``"python"`` backend): its
flow of the current mode (an int), the guards of the mode from the tables, the resets of
the transition table and the hooks.

One run is a :class:`ReferenceRun`, whose methods are the steps of the run; the compiled
engine (:mod:`fowalk.sim.engine.kernels`) has a kernel of the same name for each
(``record`` is ``_k_record``, ``locate`` is ``_k_locate``, ...), so that the two engines can
be read side by side.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
from scipy.integrate import DOP853
from scipy.optimize import brentq

from fowalk.model.backend import K_TRANSITION, KINDS, bind
from fowalk.model.registry import model_of
from fowalk.sim.ground import TERRAIN_MAX_ITER, TERRAIN_TOL, ground_for, start_slot_values
from fowalk.sim.results import (
    EVENT_TIME_TOL,
    ZERO_GUARD_TOL,
    Event,
    Outcome,
    SimResult,
    event_text,
    start_state,
)
from fowalk.util import progress as progress_bar

__all__ = ["ReferenceRun", "simulate_reference"]

#: Interior check points per step at which the guards are evaluated (as the kernel's).
N_CHECK = 3


def simulate_reference(
    params: Any,
    y0: np.ndarray | None = None,
    contacts0: Any = None,
    *,
    t0: float = 0.0,
    duration: float = 10.0,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_step: float = 0.02,
    sample_dt: float = 0.002,
    max_strides: int | None = None,
    progress: bool = False,
    ground: Any = None,
) -> SimResult:
    """Simulate a model from ``y0`` with the reference engine (scipy DOP853).

    Parameters
    ----------
    params : ModelParams
        The parameters; the model is :func:`fowalk.model.registry.model_of` of them (the
        walker family for :class:`~fowalk.model.params.WalkerParams`).
    y0 : ndarray, shape (n_state,), optional
        Initial state (default: that of ``model.start(params)``; the walker: standing).
    contacts0 : int or parts, optional
        Initial mode, an int or what ``model.encode`` takes (the walker: a contact pair);
        default: that of ``model.start(params)`` (the walker: both feet on the ground).
    t0, duration : float
        Start time and length (s) of the run. The clock is absolute time.
    rtol, atol : float
        DOP853 tolerances.
    max_step : float
        Largest step (s).
    sample_dt : float
        Spacing (s) of the uniform output grid (events are added to it).
    max_strides : int, optional
        Stop (status ``ok``) after this many stride events (``model.stride_event`` of
        ``model.stride_leg``; the walker: left touchdowns).
    progress : bool
        Show a progress bar on stderr (:func:`fowalk.util.progress`).
    ground : Ground, array-like or callable, optional
        The ground (:func:`fowalk.sim.ground.as_ground`: foothold heights, or a terrain
        ``z = f(x)``); None or flat: flat ground, run exactly as without.

    Returns
    -------
    SimResult

    Raises
    ------
    GroundError
        ``ground`` is not a valid profile.
    ModelError
        ``ground`` is not flat and the model declares no ``GROUND``.
    """
    g = ground_for(model_of(params), ground)
    y, mode = start_state(params, y0, contacts0)
    run = ReferenceRun(params, y, mode, float(t0), t0 + duration, rtol=rtol, atol=atol,
                       max_step=max_step, sample_dt=sample_dt, ground=g)  # fmt: skip
    if progress:  # no bar object at all otherwise: the step loop stays free of its updates
        with progress_bar(total=duration, desc="simulating", unit="s", enabled=True) as bar:
            run.run(max_strides, bar=bar)
    else:
        run.run(max_strides)
    return run.result()


class ReferenceRun:
    """One run of the reference engine: its state, its logs and its steps.

    :func:`simulate_reference` makes one and calls :meth:`run` and :meth:`result`. Each
    step method has a twin kernel in :mod:`fowalk.sim.engine.kernels`: ``_k_`` + its name,
    except :meth:`fun` (twin ``_k_f``) and :meth:`integrate_segment` and
    :meth:`handle_events` (marked blocks of ``_k_run``); :meth:`result` only packs the
    logs. Guards are global guard ids of the bound model (:func:`fowalk.model.backend.bind`).

    Parameters
    ----------
    params : ModelParams
    y : ndarray, shape (n_state,)
        Initial state at ``t0``.
    mode : int
        Initial mode.
    t0, t_end : float
        Start and end time (s) of the run.
    rtol, atol, max_step, sample_dt : float
        As in :func:`simulate_reference`.
    ground : Ground, optional
        A ground that is not flat (:func:`fowalk.sim.ground.ground_for`); None: flat.
    """

    def __init__(self, params: Any, y: np.ndarray, mode: int, t0: float, t_end: float, *,
                 rtol: float, atol: float, max_step: float, sample_dt: float,
                 ground: Any = None) -> None:  # fmt: skip
        self.params = params
        self.model = model_of(params)
        self.b = b = bind(self.model, "python")
        self.p = params.vector()
        self.ground = ground
        self.footholds = 0  # foothold transitions taken (k)
        self.z_k = 0.0  # height (m) of foothold k
        self.settle_iter = 0  # terrain iterations of the coming landing
        n_gs = int(b.GS_N[0])
        self.gs_idx = [int(i) for i in b.GS_IDX[:n_gs]]
        if ground is not None:  # the engine's own copy: the slots change during the run
            self.p = np.array(self.p, dtype=float)
            self.p[self.gs_idx] = start_slot_values(self.model, ground)
        self.variant = self.model.variant(self.p)
        self.breaks = np.asarray(b.breaks(self.p), dtype=float).tolist()
        self.rtol, self.atol, self.max_step, self.sample_dt = rtol, atol, max_step, sample_dt
        self.t0, self.t_end = t0, t_end
        # the running state
        self.t = t0
        self.y = y
        self.mode = int(mode)
        self.first_step: float | None = None  # step-size proposal carried between segments
        # Arming of each guard with an arming condition in the previous segment of the same
        # mode. A guard that starts armed (no arming window, as in the SLIP) has no edge.
        self.was_armed: dict[int, bool] = {}
        self.recent: deque[float] = deque()  # times of the event batches of the Zeno window
        self.zeno_T = float(b.zeno_period(self.p))
        self.max_events = float(b.max_events(self.p))
        self.next_sample = t0 + sample_dt
        self.n_steps = 0
        self.n_strides = 0
        self.status, self.message = Outcome.OK, f"reached t = {t_end:g} s"
        # the logs
        self.ts: list[np.ndarray] = [np.array([t0])]
        self.ys: list[np.ndarray] = [y[None, :]]
        self.ms: list[np.ndarray] = [np.array([self.mode])]
        self.events: list[Event] = []
        self.bar: Any = None

    # --- the vector field and the logs -------------------------------------------------
    def fun(self, t: float, y: np.ndarray) -> np.ndarray:
        """The vector field of the current mode (the function DOP853 integrates)."""
        return np.array(self.b.flow(t, y.tolist(), self.p, self.mode))

    def record(self, t: float, y: np.ndarray) -> None:
        """Store the sample ``(t, y, mode)`` (both sides of an event, the final state)."""
        self.ts.append(np.array([t]))
        self.ys.append(y[None, :].copy())
        self.ms.append(np.array([self.mode]))

    def record_grid(self, sol: Any, te: float) -> None:
        """Store the uniform output samples from ``next_sample`` up to ``te`` on ``sol``."""
        grid = np.arange(self.next_sample, te + 1e-15, self.sample_dt)
        if grid.size:
            self.ts.append(grid)
            self.ys.append(sol(grid).T)
            self.ms.append(np.full(grid.size, self.mode))
            self.next_sample = grid[-1] + self.sample_dt

    # --- guards ------------------------------------------------------------------------
    def guard(self, gid: int, t: float, y: Any) -> float:
        """The value of guard ``gid`` at ``(t, y)``."""
        return float(self.b.guard_fns[gid](t, y, self.p))

    def mode_guards(self) -> list[int]:
        """The guard ids watched in the current mode, in declaration order."""
        b, v, m = self.b, self.variant, self.mode
        return [int(g) for g in b.G_ID[v, m, : b.G_N[v, m]]]

    def chained(self, t: float, y: np.ndarray) -> list[tuple[int, float]]:
        """Guards that fire at once at ``(t, y)`` (after a reset, and at the start of a run).

        A unilateral contact already clearly violated lets go (``chain``), and an armed
        guard of kind nonphysical already clearly negative ends the run (the walker: a
        toe that already pulls under strict contact). At the start this is, e.g., a
        standing leg whose rest length is shorter than the leg (clock_phase0 in the
        retraction window).
        """
        out = []
        b, v, m = self.b, self.variant, self.mode
        for i, g in enumerate(self.mode_guards()):
            if b.G_CHAIN[v, m, i] or KINDS[b.G_KIND[v, m, i]] == "nonphysical":
                if not b.guard_armed(g, t, y, self.p):
                    continue
                gv = self.guard(g, t, y)
                if gv < -ZERO_GUARD_TOL:
                    out.append((g, gv))
        return out

    def arming_edges(self, t: float, y: np.ndarray, guards: list[int]) -> list[tuple[int, float]]:
        """Guards that become armed at ``t`` (a breakpoint) already on or below zero (the
        walker: a foot already on or below the ground): they fire at once (the crossing
        happened while disarmed)."""
        below = []
        b = self.b
        for g in guards:
            if b.armed_fns[g] is None:
                continue
            now = b.guard_armed(g, t, y, self.p)
            edge = now and not self.was_armed.get(g, now)
            self.was_armed[g] = now
            if edge and self.guard(g, t, y) <= 0.0:
                below.append((g, self.guard(g, t, y)))
        for g in [g for g in self.was_armed if g not in guards]:
            self.was_armed.pop(g)
        return below

    def armed_guards(self, t: float, y: np.ndarray, guards: list[int]) -> list[int]:
        """The guards armed at ``(t, y)``: those checked along the next segment."""
        return [g for g in guards if self.b.guard_armed(g, t, y, self.p)]

    def arming_at_step(self, t: float, y: np.ndarray, guards: list[int], armed: list[int],
                       g_prev: dict) -> list[tuple[int, float]]:  # fmt: skip
        """Arm the disarmed guards of the segment whose arming holds at the step end
        ``(t, y)``: each joins ``armed`` (in declaration order) with its value here as the
        previous value of the crossing test, so it is watched from this step on; returns
        those already on or below zero, which fire at once.

        Only guards with an arming condition can be disarmed, and the caller calls this
        only while one is (a mode without them, or with all of them armed, costs
        nothing). An arming that changes only at breakpoints (the walker's) is constant
        inside a segment, so this finds nothing there. A guard that arms on or below zero
        follows the arming-edge rule of :meth:`arming_edges`: its zero was crossed while
        it was disarmed, so it fires at once, at this step end; the arming is seen only at
        accepted step ends, so that time is up to one step after the arming itself.
        """
        below = []
        b = self.b
        newly = [g for g in guards if g not in g_prev and b.guard_armed(g, t, y, self.p)]
        for g in newly:
            self.was_armed[g] = True  # watched from here: no arming edge at the next segment
            gv = self.guard(g, t, y)
            g_prev[g] = gv
            if gv <= 0.0:
                below.append((g, gv))
        if newly:
            armed[:] = [g for g in guards if g in g_prev]
        return below

    def locate(self, guards: list[int], g_prev: dict, sol: Any, t_old: float,
               t_new: float) -> list[tuple[int, float]]:  # fmt: skip
        """Guards crossing (positive -> non-positive) in ``(t_old, t_new]``, sorted by time.

        Each guard is checked at :data:`N_CHECK` interior points and the step end; its
        first sign change is located with ``brentq`` on the dense output ``sol``.
        """
        out: list[tuple[int, float]] = []
        if not guards:
            return out
        grid = np.linspace(t_old, t_new, N_CHECK + 2)
        ygrid = sol(grid[1:]).T
        for g in guards:
            ga = g_prev[g]
            ta = t_old
            for tb, yb in zip(grid[1:], ygrid, strict=True):
                gb = self.guard(g, tb, yb)
                if ga > 0.0 and gb <= 0.0:
                    if gb == 0.0:
                        root = tb
                    else:
                        root = brentq(lambda s, g=g: self.guard(g, s, sol(s)), ta, tb,
                                      xtol=1e-13, rtol=1e-15)  # fmt: skip
                    out.append((g, root))
                    break
                ga, ta = gb, tb
        out.sort(key=lambda item: item[1])
        return out

    # --- events ------------------------------------------------------------------------
    def apply_reset(self, t: float, y: np.ndarray, g: int) -> tuple[int, np.ndarray, float]:
        """The transition of guard ``g`` at ``(t, y)``: the next mode, the reset state and
        the stored energy (J) the reset releases (the walker: lift-off of a loaded leg; a
        foot landing below the ground at an arming edge adds energy), which the ledger
        books."""
        b, v, m = self.b, self.variant, self.mode
        nxt = int(b.TR_NEXT[v, m, g])
        rid = int(b.TR_RESET[v, m, g])
        e_before = float(b.stored_energy(t, y, self.p, m))
        y_new = np.array(y, dtype=float, copy=True)
        b.reset_into(rid, t, y, self.p, y_new)
        return nxt, y_new, e_before - float(b.stored_energy(t, y_new, self.p, nxt))

    def zeno_window(self, t: float) -> int:
        """Add the event batch at ``t``, drop those older than the model's Zeno window
        (the walker: one stride time); returns how many are left (more than the model's
        ``max_events`` is a Zeno run)."""
        self.recent.append(t)
        while self.recent and self.recent[0] < t - self.zeno_T:
            self.recent.popleft()
        return len(self.recent)

    def switch_energy(self, t: float, y: np.ndarray, p_before: np.ndarray) -> float:
        """Stored energy (J) released by the model's scheduled parameter switch at ``t``
        (the walker: the end of the start-up gain schedule): the stored energy with the
        parameters before the switch minus that after."""
        b = self.b
        return float(b.stored_energy(t, y, p_before, self.mode)) - float(
            b.stored_energy(t, y, self.p, self.mode)
        )

    def event(self, t: float, g: int, mb: int, ma: int, yb: np.ndarray, ya: np.ndarray,
              gv: float, released: float = 0.0) -> Event:  # fmt: skip
        """A log entry for guard ``g`` (``-1``: the scheduled switch) from mode ``mb`` to
        ``ma``."""
        b = self.b
        name, leg = (b.switch_name, -1) if g < 0 else (b.names[g], b.legs[g])
        gs = None if self.ground is None else tuple(float(self.p[i]) for i in self.gs_idx)
        return Event(t, leg, name, b.decoded[mb], b.decoded[ma], yb, ya, gv, released, mb, ma,
                     gs)  # fmt: skip

    def handle_events(self, t: float, y: np.ndarray, fired: list[tuple[int, float]]) -> bool:
        """Apply the fired guards at ``t`` in one go, then the chained ones. Returns False if
        the run ends here (a guard of kind fell or nonphysical, Zeno)."""
        b = self.b
        pending = fired
        chain_count = 0
        while pending:
            for g, gv in pending:
                kind = b.guards[g].kind
                if kind != KINDS[K_TRANSITION]:
                    self.status = Outcome.FELL if kind == "fell" else Outcome.NONPHYSICAL
                    what = event_text(b, b.names[g], b.legs[g])
                    self.message = f"{self.status.value} at t = {t:.6f} s: {what}"
                    self.events.append(self.event(t, g, self.mode, self.mode, y, y, gv))
                    return False
            self.record(t, y)
            for g, gv in pending:
                before = self.mode
                self.mode, y_new, released = self.apply_reset(t, y, g)
                if b.IS_FOOTHOLD[g]:
                    self.footholds += 1
                if self.ground is not None:
                    self.assign_ground(g)
                self.events.append(self.event(t, g, before, self.mode, y, y_new, gv, released))
                if b.IS_STRIDE[g]:
                    self.n_strides += 1
                y = y_new
            self.record(t, y)
            n_recent = self.zeno_window(t)
            if n_recent > self.max_events:
                self.status = Outcome.ZENO
                self.message = f"zeno at t = {t:.6f} s: {n_recent} events within one stride time"
                return False
            pending = self.chained(t, y)
            chain_count += 1
            if chain_count > 10:
                self.status = Outcome.ZENO
                self.message = f"zeno at t = {t:.6f} s: endless chain of simultaneous events"
                return False
        self.y = y
        return True

    # --- uneven ground -----------------------------------------------------------------
    def assign_ground(self, g: int) -> None:
        """After the transition of guard ``g`` (its reset applied): a landing advances the
        foothold (``z_k`` is the landed slot's height), then the slots that ``g`` assigns
        get the next foothold's height (``z_{k+1}``, or ``z_{k+1} - z_k`` if relative; a
        terrain's next height is not known before the landing, which finds it: ``z_k``,
        or 0 if relative, until then)."""
        b, p, gr = self.b, self.p, self.ground
        leg = b.legs[g]
        if b.IS_FOOTHOLD[g]:
            self.settle_iter = 0
            if gr.is_terrain:
                for j, i in enumerate(self.gs_idx):
                    if b.GS_LEG[j] in (-1, leg):
                        self.z_k = float(p[i]) + (self.z_k if b.GS_REL[j] else 0.0)
                        break
            else:
                self.z_k = gr.height(self.footholds)
        for j, i in enumerate(self.gs_idx):
            if b.GS_ASSIGN[j, g]:
                if gr.is_terrain:
                    p[i] = 0.0 if b.GS_REL[j] else self.z_k
                else:
                    z1 = gr.height(self.footholds + 1)
                    p[i] = z1 - self.z_k if b.GS_REL[j] else z1

    def settle_terrain(self, fired: list[tuple[int, float]], armed: list[int], g_prev: dict,
                       sol: Any, t_old: float, y_old: np.ndarray,
                       t_new: float) -> list[tuple[int, float]] | None:  # fmt: skip
        """The landing heights of a terrain ``z = f(x)`` by iteration (docs/model.md
        "Uneven ground"): while the first crossing of the step is a landing, its height h
        (the leg's slots) is compared with f at the landing x (``foothold_x``): equal to
        :data:`~fowalk.sim.ground.TERRAIN_TOL`, the landing stands; else the slots take
        ``h' = f(x)`` and the step is searched again (``h' < h``: the foot has not landed
        yet, it may land later in the step or after it; ``h' > h``: it landed earlier in
        the step, unless it was already below ``h'`` at the step start: it met a rising
        face of the terrain, a fall). Returns the crossings, or None if the run ends."""
        b, p = self.b, self.p
        while fired and b.IS_FOOTHOLD[fired[0][0]]:
            g, te = fired[0]
            leg = b.legs[g]
            ye = sol(te)
            x = float(b.foothold_x(te, ye, p, leg))
            z = float(self.ground.terrain(x))
            change = rising = False
            for j, i in enumerate(self.gs_idx):
                if b.GS_LEG[j] in (-1, leg):
                    v = z - self.z_k if b.GS_REL[j] else z
                    if abs(v - p[i]) > TERRAIN_TOL:
                        change, rising = True, rising or v > p[i]
                        p[i] = v
            if not change:
                return fired
            self.settle_iter += 1
            if self.settle_iter > TERRAIN_MAX_ITER:
                self.status = Outcome.SOLVER_FAILURE
                self.message = (f"solver failure at t = {te:.6f} s: the terrain landing height "
                                f"did not converge in {TERRAIN_MAX_ITER} iterations (x = "
                                f"{x:.6f} m)")  # fmt: skip
                return None
            for a in armed:
                g_prev[a] = self.guard(a, t_old, y_old)
            if rising and g_prev[g] <= 0.0:
                self.status = Outcome.FELL
                self.message = (f"fell at t = {te:.6f} s: the swing foot met the terrain at "
                                f"x = {x:.6f} m below its height")  # fmt: skip
                self.t = te
                self.events.append(self.event(te, g, self.mode, self.mode, ye, ye, g_prev[g]))
                return None
            fired = self.locate(armed, g_prev, sol, t_old, t_new)
        return fired

    # --- the run -----------------------------------------------------------------------
    def integrate_segment(self, t: float, y: np.ndarray, tb: float, guards: list[int]) -> bool:
        """Integrate the smooth segment ``[t, tb]`` step by step, up to its end or its first
        event (handled here). Returns False if the run ends (an event or a solver failure)."""
        fs = None if self.first_step is None else min(self.first_step, tb - t)
        solver = DOP853(self.fun, t, y, tb, rtol=self.rtol, atol=self.atol,
                        max_step=self.max_step, first_step=fs)  # fmt: skip
        armed = self.armed_guards(t, y, guards)
        g_prev = {g: self.guard(g, t, y) for g in armed}
        waiting = len(guards) - len(armed)  # disarmed guards, re-armed at step ends
        while True:
            msg = solver.step()
            self.n_steps += 1
            if solver.status == "failed":
                self.status = Outcome.SOLVER_FAILURE
                self.message = f"solver failure at t = {solver.t}: {msg}"
                return False
            t_old, t_new = solver.t_old, solver.t
            self.first_step = max(t_new - t_old, 1e-6)
            if self.bar is not None:
                self.bar.update(min(t_new - self.t0, self.bar.total) - self.bar.n)
            sol = solver.dense_output()
            fired = self.locate(armed, g_prev, sol, t_old, t_new)
            if fired and self.ground is not None and self.ground.is_terrain:
                fired = self.settle_terrain(fired, armed, g_prev, sol, t_old, solver.y_old,
                                            t_new)  # fmt: skip
                if fired is None:
                    return False
            te = fired[0][1] if fired else t_new
            if self.next_sample <= te:  # uniform output samples up to the event or step end
                self.record_grid(sol, te)
            if fired:
                ye = sol(te)
                simultaneous = [(g, self.guard(g, te, ye)) for g, tg in fired
                                if tg - te <= EVENT_TIME_TOL]  # fmt: skip
                self.t = te
                return self.handle_events(te, ye, simultaneous)
            if solver.status == "finished":
                self.t = t_new
                self.y = solver.y.copy()
                return True
            for g in armed:
                g_prev[g] = self.guard(g, t_new, solver.y)
            if waiting:
                below = self.arming_at_step(t_new, solver.y, guards, armed, g_prev)
                waiting = len(guards) - len(armed)
                if below:
                    self.t = t_new
                    return self.handle_events(t_new, solver.y.copy(), below)

    def run(self, max_strides: int | None = None, *, bar: Any = None) -> None:
        """Run from ``t0`` to ``t_end``, or to the end of stride ``max_strides``, or to the
        outcome that ends it. ``bar``: a :func:`fowalk.util.progress` bar (simulated time)."""
        self.bar = bar
        p, b = self.p, self.b
        initial = self.chained(self.t, self.y)
        if initial and not self.handle_events(self.t, self.y, initial):
            return
        # A scheduled parameter switch (the walker: the start-up gain schedule switches the
        # stance stiffness at the end of the speed ramp, a breakpoint): the stored energy
        # jumps there, and the jump is booked.
        t_switch = float(b.switch_time(p))
        p_before = p.copy()
        b.switch_before(p, p_before)  # the same parameters with the switch not yet made
        while self.t < self.t_end - 1e-12:
            t, y, m = self.t, self.y, self.mode
            if abs(t - t_switch) <= 1e-9:
                p_before[self.gs_idx] = p[self.gs_idx]  # the ground as it is now
                released = self.switch_energy(t, y, p_before)
                self.events.append(self.event(t, -1, m, m, y, y, 0.0, released))
                t_switch = math.inf
            guards = self.mode_guards()
            tb = min(b.next_break(t, y, p, m, self.breaks), self.t_end)
            below = self.arming_edges(t, y, guards)
            if below:
                if not self.handle_events(t, y, below):
                    break
                continue
            if not self.integrate_segment(t, y, tb, guards):
                break
            if max_strides is not None and self.n_strides > max_strides:
                self.message = f"stopped after {max_strides} strides at t = {self.t:.6f} s"
                break
        else:
            self.t = self.t_end

    def result(self) -> SimResult:
        """The :class:`~fowalk.sim.results.SimResult` of the run (with the final sample)."""
        if self.status is Outcome.OK:
            self.record(self.t, self.y)
        tt = np.concatenate(self.ts)
        yy = np.concatenate(self.ys)
        mm = np.concatenate(self.ms).astype(np.int64)
        cc = self.b.decode_table[mm].astype(np.int8)
        return SimResult(self.status, self.message, tt, yy, cc, tuple(self.events),
                         self.params, self.n_steps, modes=mm, ground=self.ground,
                         footholds=self.footholds)  # fmt: skip
