"""The numba kernels of the compiled engine (plain Python source, compiled on first use).

The kernels are written as plain Python against module-level names: the bound model
(``flow``, the guard, arming and reset dispatch over global ids, the hooks), its integer
tables and the DOP853 tableau. :func:`compiled_kernels` copies every kernel with those names
rebound to one model (:func:`fowalk.model.backend.bind` with the numba backend, the tables of
the same binding) and wraps it in ``numba.njit``; the placeholders below make the source
importable without numba and runnable by the interpreter (``compiled_kernels(model,
"python")``, for debugging). Nothing here knows a model: a mode is an int, a guard a global
id, the transition table ``TR_NEXT``/``TR_RESET[variant, mode, gid]``.

The kernels mirror the reference engine (:class:`fowalk.sim.reference.ReferenceRun`) helper
for helper: ``_k_record`` is ``ReferenceRun.record``, ``_k_record_grid`` is
``record_grid``, ``_k_arming_edges`` is ``arming_edges``, ``_k_armed_guards`` is
``armed_guards``, ``_k_arming_at_step`` is ``arming_at_step``, ``_k_locate`` is
``locate``, ``_k_chained`` is ``chained``, ``_k_apply_reset`` is ``apply_reset``,
``_k_zeno_window`` is ``zeno_window``, ``_k_switch_energy`` is ``switch_energy``; the two
blocks of ``_k_run`` marked so are ``integrate_segment`` and ``handle_events``. What only
the kernel has: the integrator (a port of scipy's DOP853 and brentq) and the cubic Hermite
screen of the guard check points.

The compiled code of a model is cached on disk (:func:`fowalk.model.backend.numba_caching`)
in the model's own directory under one keyed by a hash of every module of fowalk
(:func:`fowalk.model.backend.model_cache_dir`), so an edit of the model, of a kernel or of
the tables' source never loads stale code, and one model's code is never served to another.
"""

from __future__ import annotations

import contextlib
import math
import types
from functools import cache
from typing import Any

import numpy as np

from fowalk.model.backend import K_FELL, K_NONPHYSICAL, K_TRANSITION
from fowalk.sim.engine.tables import (
    G_HEIGHTS,
    G_NONE,
    G_TERRAIN,
    R_END,
    R_GUARD,
    R_SOLVER,
    R_STRIDES,
    R_TERRAIN_FACE,
    R_TERRAIN_ITER,
    R_ZENO_CHAIN,
    R_ZENO_EVENTS,
    ST_FELL,
    ST_NONPHYSICAL,
    ST_OK,
    ST_SOLVER,
    ST_ZENO,
    dop853_tableau,
)
from fowalk.sim.ground import TERRAIN_MAX_ITER, TERRAIN_TOL
from fowalk.sim.results import EVENT_TIME_TOL, ZERO_GUARD_TOL

__all__ = ["compiled_kernels"]

# DOP853 controller constants (scipy.integrate._ivp.rk).
SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERR_EXP = -1.0 / 8.0

# Placeholders rebound at compile time (see compiled_kernels): the bound model, its tables
# and sizes, the DOP853 tableau. They make the kernel source importable and runnable in
# plain Python for debugging (``compiled_kernels(model, "python")``).
flow = guard_value = guard_armed = reset_into = guard_values = next_break = None
stored_energy = zeno_period = max_events_of = switch_time = switch_before = None
foothold_x = None
G_N = G_ID = G_LEG = G_KIND = G_CHAIN = G_ARMED = IN_MODE = TR_NEXT = TR_RESET = None
IS_STRIDE = IS_FOOTHOLD = GS_N = GS_IDX = GS_LEG = GS_REL = GS_ASSIGN = None
N_STATE = NG = N_GUARDS = VARIANT_PARAM = 0
DA = DB = DC = DE3 = DE5 = DD = None


def _k_f(t, y, p, mode, out):
    r = flow(t, y, p, mode)
    for i in range(N_STATE):
        out[i] = r[i]


def _k_f_row(t, y, p, mode, K, s):
    """``_k_f`` into row ``s`` of ``K`` (no array view is made: no reference counting)."""
    r = flow(t, y, p, mode)
    for i in range(N_STATE):
        K[s, i] = r[i]


def _k_chained(t, y, p, variant, mode, pc, pl, pk, pv):
    """Guards that fire at once at ``(t, y)`` (after a reset, and at the start of a run).

    A unilateral-force guard (``chain``) that is already clearly negative: the contact
    cannot hold. An armed guard of kind nonphysical already clearly negative ends the run
    (the walker: a pulling toe under strict contact). Fills the pending lists in guard
    order; returns their length.
    """
    n_p = 0
    for i in range(G_N[variant, mode]):
        kind = G_KIND[variant, mode, i]
        if G_CHAIN[variant, mode, i] != 0 or kind == K_NONPHYSICAL:
            g = G_ID[variant, mode, i]
            if G_ARMED[variant, mode, i] != 0 and not guard_armed(g, t, y, p):
                continue
            gv = guard_value(g, t, y, p, mode)
            if gv < -ZERO_GUARD_TOL:
                pc[n_p] = g
                pl[n_p] = G_LEG[variant, mode, i]
                pk[n_p] = kind
                pv[n_p] = gv
                n_p += 1
    return n_p


def _k_rms(a):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * a[i]
    return math.sqrt(s) / math.sqrt(a.shape[0])


def _k_initial_step(t0, y0, f0, t_bound, max_step, rtol, atol, p, mode, work, n_err):
    """scipy.integrate._ivp.common.select_initial_step for DOP853 (order 7); components
    ``>= n_err`` have an infinite atol (left out of the norms, see ``_k_step``)."""
    n = y0.shape[0]
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return 0.0
    sc = work[0]
    tmp = work[1]
    y1 = work[2]
    f1 = work[3]
    for i in range(n):
        sc[i] = atol + abs(y0[i]) * rtol if i < n_err else np.inf
    for i in range(n):
        tmp[i] = y0[i] / sc[i]
    d0 = _k_rms(tmp)
    for i in range(n):
        tmp[i] = f0[i] / sc[i]
    d1 = _k_rms(tmp)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(n):
        y1[i] = y0[i] + h0 * f0[i]
    _k_f(t0 + h0, y1, p, mode, f1)
    for i in range(n):
        tmp[i] = (f1[i] - f0[i]) / sc[i]
    d2 = _k_rms(tmp) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100 * h0, h1, interval, max_step)


def _k_stages(t, y, h, p, mode, K, tmp, s0, s1):
    """Runge-Kutta stages ``s0 .. s1 - 1`` of a DOP853 step of size ``h`` from ``(t, y)``
    into the rows of ``K`` (rows below ``s0`` already filled); skips the tableau's zeros."""
    n = y.shape[0]
    for s in range(s0, s1):
        for i in range(n):
            tmp[i] = y[i]
        for j in range(s):
            a = DA[s, j] * h
            if a != 0.0:
                for i in range(n):
                    tmp[i] += a * K[j, i]
        _k_f_row(t + DC[s] * h, tmp, p, mode, K, s)


def _k_step(t, y, f, h_abs, t_bound, rtol, atol, max_step, p, mode, K, y_new, tmp, acc,
            n_err):  # fmt: skip
    """One accepted DOP853 step (scipy's RungeKutta._step_impl and DOP853 error norm).

    Returns ``(ok, t_new, h_abs_next)``; ``y_new`` and ``K`` (rows 0..12) are filled. The
    linear combinations run with the state index innermost (vectorised) and skip the zero
    entries of the tableau; they equal scipy's ``np.dot`` forms up to rounding. Only the
    components ``< n_err`` enter the error norm (scipy's norm with an infinite atol for the
    others: their terms are zero, the normalisation stays ``N_STATE``).
    """
    n = y.shape[0]
    min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
    if h_abs > max_step:
        h_abs = max_step
    elif h_abs < min_step:
        h_abs = min_step
    rejected = False
    while True:
        if h_abs < min_step:
            return False, t, h_abs
        t_new = t + h_abs
        if t_new - t_bound > 0:
            t_new = t_bound
        h = t_new - t
        h_abs = abs(h)
        for i in range(n):
            K[0, i] = f[i]
        _k_stages(t, y, h, p, mode, K, tmp, 1, 12)
        for i in range(n):
            y_new[i] = y[i]
        for j in range(12):
            a = DB[j] * h
            if a != 0.0:
                for i in range(n):
                    y_new[i] += a * K[j, i]
        _k_f_row(t + h, y_new, p, mode, K, 12)
        for i in range(n):
            acc[0, i] = 0.0
            acc[1, i] = 0.0
        for j in range(13):
            a5 = DE5[j]
            a3 = DE3[j]
            for i in range(n):
                acc[0, i] += a5 * K[j, i]
                acc[1, i] += a3 * K[j, i]
        e5 = 0.0
        e3 = 0.0
        for i in range(n_err):
            sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
            a5 = acc[0, i] / sc
            a3 = acc[1, i] / sc
            e5 += a5 * a5
            e3 += a3 * a3
        if e5 == 0.0 and e3 == 0.0:
            err = 0.0
        else:
            err = abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)
        if err < 1.0:
            if err == 0.0:
                factor = MAX_FACTOR
            else:
                factor = min(MAX_FACTOR, SAFETY * err**ERR_EXP)
            if rejected:
                factor = min(1.0, factor)
            return True, t_new, h_abs * factor
        h_abs *= max(MIN_FACTOR, SAFETY * err**ERR_EXP)
        rejected = True


def _k_dense_prep(t_old, y_old, y, h, p, mode, K, F, tmp):
    """DOP853 dense output coefficients ``F`` (7 rows) of the last step (3 extra stages)."""
    n = y.shape[0]
    _k_stages(t_old, y_old, h, p, mode, K, tmp, 13, 16)
    for i in range(n):
        dy = y[i] - y_old[i]
        F[0, i] = dy
        F[1, i] = h * K[0, i] - dy
        F[2, i] = 2.0 * dy - h * (K[12, i] + K[0, i])
    for k in range(4):
        for i in range(n):
            F[3 + k, i] = 0.0
        for j in range(16):
            a = DD[k, j] * h
            if a != 0.0:
                for i in range(n):
                    F[3 + k, i] += a * K[j, i]


def _k_dense(F, y_old, t_old, h, t, out):
    """Evaluate the dense output at ``t`` into the 1-D array ``out``."""
    _k_dense_row(F, y_old, t_old, h, t, out.reshape(1, out.shape[0]), 0)


def _k_dense_row(F, y_old, t_old, h, t, out, row):
    """Evaluate the dense output at ``t`` (scipy's Dop853DenseOutput) into row ``row`` of
    ``out``, without making an array view of the row (output samples are written here)."""
    x = (t - t_old) / h
    for i in range(N_STATE):
        out[row, i] = 0.0
    for k in range(6, -1, -1):
        w = x if (6 - k) % 2 == 0 else 1.0 - x
        for i in range(N_STATE):
            out[row, i] = (out[row, i] + F[k, i]) * w
    for i in range(N_STATE):
        out[row, i] += y_old[i]


def _k_hermite(y_old, K, y_new, h, out):
    """Cubic Hermite interpolant of a step (ends ``y_old``, ``y_new``; slopes ``K[0]``,
    ``K[12]``) at a quarter, half and three quarters of it, into ``out[1:4]``."""
    for k in range(1, 4):
        x = 0.25 * k
        h00 = (1.0 + 2.0 * x) * (1.0 - x) * (1.0 - x)
        h10 = x * (1.0 - x) * (1.0 - x) * h
        h01 = x * x * (3.0 - 2.0 * x)
        h11 = x * x * (x - 1.0) * h
        for i in range(N_STATE):
            out[k, i] = h00 * y_old[i] + h10 * K[0, i] + h01 * y_new[i] + h11 * K[12, i]


def _k_dense_checks(t_old, y_old, y_new, h, p, mode, K, F, tmp, tg, yg):
    """Build the step's dense output ``F`` and evaluate it at the interior check points
    ``tg[1:4]`` into ``yg[1:4]``. (The row views are made here, in a kernel without
    reference counting, rather than in ``_k_run``.)"""
    _k_dense_prep(t_old, y_old, y_new, h, p, mode, K, F, tmp)
    for k in range(1, 4):
        _k_dense(F, y_old, t_old, h, tg[k], yg[k])


def _k_check_vals(tg, yg, p, mode, n_a, a_gid, gk, k0, k1):
    """Guard values at the check points ``k0 .. k1 - 1`` (``tg[k]``, ``yg[k]``) into
    ``gk[k]`` (the model's ``guard_values`` hook, or each guard in turn)."""
    for k in range(k0, k1):
        guard_values(tg[k], yg[k], p, mode, n_a, a_gid, gk[k])


def _k_gdense(gid, mode, t, p, F, y_old, t_old, h, tmp):
    _k_dense(F, y_old, t_old, h, t, tmp)
    return guard_value(gid, t, tmp, p, mode)


def _k_brentq(gid, mode, p, F, y_old, t_old, h, tmp, xa, xb, xtol, rtol):
    """scipy.optimize.brentq (its C code, maxiter 100) on a guard along the dense output."""
    xpre = xa
    xcur = xb
    xblk = 0.0
    fblk = 0.0
    spre = 0.0
    scur = 0.0
    fpre = _k_gdense(gid, mode, xpre, p, F, y_old, t_old, h, tmp)
    fcur = _k_gdense(gid, mode, xcur, p, F, y_old, t_old, h, tmp)
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    for _ in range(100):
        if fpre != 0.0 and fcur != 0.0 and ((fpre < 0.0) != (fcur < 0.0)):
            xblk = xpre
            fblk = fpre
            spre = xcur - xpre
            scur = spre
        if abs(fblk) < abs(fcur):
            xpre = xcur
            xcur = xblk
            xblk = xpre
            fpre = fcur
            fcur = fblk
            fblk = fpre
        delta = (xtol + rtol * abs(xcur)) / 2.0
        sbis = (xblk - xcur) / 2.0
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = _k_gdense(gid, mode, xcur, p, F, y_old, t_old, h, tmp)
    return xcur


def _k_log_event(e_t, e_i, e_yb, e_ya, e_v, n_e, t, leg, gid, mode_b, mode_a, yb, ya, gv,
                 released):  # fmt: skip
    """Append event ``n_e`` to the event log (grown as needed); returns the five arrays.

    Row layout: ``e_i`` = (leg, guard id, mode before, mode after; the id ``N_GUARDS`` is
    the scheduled switch), ``e_v`` = (guard value, released stored energy J), ``e_yb`` /
    ``e_ya`` the state before / after.
    """
    e_t = _k_reserve1(e_t, n_e + 1)
    e_i = _k_reserve2(e_i, n_e + 1)
    e_yb = _k_reserve2(e_yb, n_e + 1)
    e_ya = _k_reserve2(e_ya, n_e + 1)
    e_v = _k_reserve2(e_v, n_e + 1)
    e_t[n_e] = t
    e_i[n_e, 0] = leg
    e_i[n_e, 1] = gid
    e_i[n_e, 2] = mode_b
    e_i[n_e, 3] = mode_a
    e_yb[n_e] = yb
    e_ya[n_e] = ya
    e_v[n_e, 0] = gv
    e_v[n_e, 1] = released
    return e_t, e_i, e_yb, e_ya, e_v


def _k_reserve1(a, n):
    """``a`` with room for ``n`` rows (at least doubled when it grows)."""
    if n <= a.shape[0]:
        return a
    b = np.empty(max(2 * a.shape[0] + 16, n), a.dtype)
    b[: a.shape[0]] = a
    return b


def _k_reserve2(a, n):
    if n <= a.shape[0]:
        return a
    b = np.empty((max(2 * a.shape[0] + 16, n), a.shape[1]), a.dtype)
    b[: a.shape[0]] = a
    return b


def _k_record(a_t, a_y, a_m, n, t, y, mode):
    """Store row ``n`` = ``(t, y, mode)`` of a sample or section log, grown as needed
    (``ReferenceRun.record``); returns the three arrays."""
    a_t = _k_reserve1(a_t, n + 1)
    a_y = _k_reserve2(a_y, n + 1)
    a_m = _k_reserve1(a_m, n + 1)
    a_t[n] = t
    a_y[n] = y
    a_m[n] = mode
    return a_t, a_y, a_m


def _k_record_grid(s_t, s_y, s_m, n_s, next_sample, te, sample_dt, F, y_old, t_old, h, mode):
    """The uniform output samples from ``next_sample`` up to ``te`` on the step's dense output
    (``ReferenceRun.record_grid``); returns the sample arrays, their length and the next
    sample time.

    The times are those of ``np.arange(next_sample, te + 1e-15, sample_dt)``, element for
    element (numpy's ``start + k * delta`` with ``delta = (start + step) - start``).
    """
    delta = (next_sample + sample_dt) - next_sample
    cnt = int(math.ceil((te + 1e-15 - next_sample) / sample_dt))
    last = next_sample
    if cnt > 0:
        s_t = _k_reserve1(s_t, n_s + cnt)
        s_y = _k_reserve2(s_y, n_s + cnt)
        s_m = _k_reserve1(s_m, n_s + cnt)
    for k in range(cnt):
        if k == 0:
            ts = next_sample
        elif k == 1:
            ts = next_sample + sample_dt
        else:
            ts = next_sample + k * delta
        s_t[n_s] = ts
        _k_dense_row(F, y_old, t_old, h, ts, s_y, n_s)
        s_m[n_s] = mode
        n_s += 1
        last = ts
    if cnt > 0:
        next_sample = last + sample_dt
    return s_t, s_y, s_m, n_s, next_sample


def _k_arming_edges(t, y, p, variant, mode, was_armed, pc, pl, pk, pv):
    """Guards with an arming condition that become armed at ``t`` already on or below zero
    (``ReferenceRun.arming_edges``; the walker: a touchdown with the foot already on or
    below the ground): they fire at once. Fills the pending lists; returns their length.

    ``was_armed[gid]``: the arming in the previous segment of the same mode (-1: none yet;
    a guard that starts armed has no arming edge); reset for the guards not in the mode.
    """
    n_p = 0
    for i in range(G_N[variant, mode]):
        if G_ARMED[variant, mode, i] == 0:
            continue
        g = G_ID[variant, mode, i]
        now = 1 if guard_armed(g, t, y, p) else 0
        edge = now == 1 and was_armed[g] == 0
        was_armed[g] = now
        if edge:
            gv = guard_value(g, t, y, p, mode)
            if gv <= 0.0:
                pc[n_p] = g
                pl[n_p] = G_LEG[variant, mode, i]
                pk[n_p] = G_KIND[variant, mode, i]
                pv[n_p] = gv
                n_p += 1
    for g in range(N_GUARDS):
        if IN_MODE[variant, mode, g] == 0:
            was_armed[g] = -1
    return n_p


def _k_armed_guards(t, y, p, variant, mode, a_gid, a_leg, a_kind):
    """The guards of ``mode`` armed at ``(t, y)`` (``ReferenceRun.armed_guards``) into
    ``a_gid``, ``a_leg``, ``a_kind``; returns their number."""
    n_a = 0
    for i in range(G_N[variant, mode]):
        g = G_ID[variant, mode, i]
        if G_ARMED[variant, mode, i] == 0 or guard_armed(g, t, y, p):
            a_gid[n_a] = g
            a_leg[n_a] = G_LEG[variant, mode, i]
            a_kind[n_a] = G_KIND[variant, mode, i]
            n_a += 1
    return n_a


def _k_arming_at_step(t, y, p, variant, mode, n_a, a_gid, a_leg, a_kind, g_prev, was_armed,
                      pc, pl, pk, pv):  # fmt: skip
    """Arm the disarmed guards of ``mode`` whose arming holds at the step end ``(t, y)``
    (``ReferenceRun.arming_at_step``): each is inserted into the armed lists ``a_gid``,
    ``a_leg``, ``a_kind`` (kept in declaration order) with its value here in ``g_prev``, so
    it is watched from this step on; those already on or below zero go into the pending
    lists and fire at once (the arming-edge rule of ``_k_arming_edges``: the zero was
    crossed while disarmed; the located time is this step end, up to one step after the
    arming itself, which is seen only at accepted step ends). Returns the new number of
    armed guards and the number pending.

    The armed list is a subsequence of the mode's guards in declaration order, so one pass
    over the mode's guards with a cursor ``pos`` into it finds the disarmed ones (only
    guards with an arming condition can be).
    """
    n_p = 0
    pos = 0
    for i in range(G_N[variant, mode]):
        g = G_ID[variant, mode, i]
        if pos < n_a and a_gid[pos] == g:
            pos += 1
            continue
        if not guard_armed(g, t, y, p):
            continue
        was_armed[g] = 1  # watched from here: no arming edge at the next segment start
        gv = guard_value(g, t, y, p, mode)
        for k in range(n_a, pos, -1):
            a_gid[k] = a_gid[k - 1]
            a_leg[k] = a_leg[k - 1]
            a_kind[k] = a_kind[k - 1]
            g_prev[k] = g_prev[k - 1]
        a_gid[pos] = g
        a_leg[pos] = G_LEG[variant, mode, i]
        a_kind[pos] = G_KIND[variant, mode, i]
        g_prev[pos] = gv
        n_a += 1
        pos += 1
        if gv <= 0.0:
            pc[n_p] = g
            pl[n_p] = G_LEG[variant, mode, i]
            pk[n_p] = G_KIND[variant, mode, i]
            pv[n_p] = gv
            n_p += 1
    return n_a, n_p


def _k_suspect(n_a, g_prev, gk):
    """Whether the Hermite screen of a step's check points calls for the dense output: a
    sign change at a check point, or an interior value below both end values."""
    for j in range(n_a):
        ga = g_prev[j]
        lo = min(g_prev[j], gk[4, j])
        for k in range(1, 5):
            gb = gk[k, j]
            if (ga > 0.0 and gb <= 0.0) or (k < 4 and gb < lo):
                return True
            ga = gb
    return False


def _k_locate(n_a, a_gid, g_prev, gk, tg, mode, p, F, y_old, t_old, h, tmp, fired_j,
              fired_t):  # fmt: skip
    """Guards crossing (positive to non-positive) in the step ``(tg[0], tg[4]]``
    (``ReferenceRun.locate``): the first sign change over the check points ``tg[1:5]``,
    located by ``_k_brentq`` on the dense output. The guard indices and times go into
    ``fired_j``, ``fired_t`` sorted by time (stable); returns their number."""
    n_f = 0
    for j in range(n_a):
        ga = g_prev[j]
        ta = t_old
        for k in range(1, 5):
            gb = gk[k, j]
            if ga > 0.0 and gb <= 0.0:
                if gb == 0.0:
                    root = tg[k]
                else:
                    root = _k_brentq(a_gid[j], mode, p, F, y_old, t_old, h, tmp, ta, tg[k],
                                     1e-13, 1e-15)  # fmt: skip
                # stable insertion by time
                m = n_f
                while m > 0 and fired_t[m - 1] > root:
                    fired_t[m] = fired_t[m - 1]
                    fired_j[m] = fired_j[m - 1]
                    m -= 1
                fired_t[m] = root
                fired_j[m] = j
                n_f += 1
                break
            ga = gb
            ta = tg[k]
    return n_f


def _k_apply_reset(te, yy, p, variant, gid, mode, y_pre):
    """The transition of guard ``gid`` in ``mode`` at ``(te, yy)`` (``ReferenceRun.apply_reset``):
    ``yy`` is reset in place (the slots of the transition's reset), its value before is
    copied into ``y_pre``. Returns the next mode and the stored energy (J) the reset
    releases (the walker: lift-off of a loaded leg; a foot landing below the ground adds)."""
    nxt = TR_NEXT[variant, mode, gid]
    rid = TR_RESET[variant, mode, gid]
    for i in range(N_STATE):
        y_pre[i] = yy[i]
    e_before = stored_energy(te, y_pre, p, mode)
    if rid >= 0:
        reset_into(rid, te, y_pre, p, yy)
    return nxt, e_before - stored_energy(te, yy, p, nxt)


def _k_zeno_window(recent, head, n_recent, te, T):
    """Add the event batch at ``te`` to the ring buffer ``recent`` of batch times and drop
    those older than one stride time ``T`` (``ReferenceRun.zeno_window``); returns the new
    ``head`` and count."""
    recent[(head + n_recent) % recent.shape[0]] = te
    n_recent += 1
    while n_recent > 0 and recent[head] < te - T:
        head = (head + 1) % recent.shape[0]
        n_recent -= 1
    return head, n_recent


def _k_switch_energy(t, y, p, p_before, mode):
    """Stored energy (J) released by the scheduled parameter switch at ``t``
    (``ReferenceRun.switch_energy``): the stored energy with the parameters before the
    switch (``p_before``) minus the energy after."""
    return stored_energy(t, y, p_before, mode) - stored_energy(t, y, p, mode)


def _k_height(gz, k):
    """``z_k`` (m) of the foothold table ``gz = (0, z_1, .., z_M)``: the last beyond it."""
    return gz[min(k, gz.shape[0] - 1)]


def _k_ground_start(p, gmode, gz):
    """The ground slots at the start (``fowalk.sim.ground.start_slot_values``): 0 if
    absolute, ``z_1 - z_0`` if relative (0 for a terrain)."""
    for s in range(GS_N[0]):
        rel = GS_REL[s] != 0 and gmode == G_HEIGHTS
        p[GS_IDX[s]] = _k_height(gz, 1) if rel else 0.0


def _k_ground_assign(gid, leg, p, k, z_k, gmode, gz):
    """After the transition of ``gid`` (``ReferenceRun.assign_ground``; ``k`` footholds
    landed, counting this one): a landing sets ``z_k``, then the slots that ``gid``
    assigns get ``z_{k+1}`` (relative: ``- z_k``; a terrain: ``z_k``, or 0, until the
    landing finds it). Returns ``z_k``."""
    if IS_FOOTHOLD[gid] != 0:
        if gmode == G_HEIGHTS:
            z_k = _k_height(gz, k)
        else:
            for s in range(GS_N[0]):
                if GS_LEG[s] == -1 or GS_LEG[s] == leg:
                    z_k = p[GS_IDX[s]] + (z_k if GS_REL[s] != 0 else 0.0)
                    break
    for s in range(GS_N[0]):
        if GS_ASSIGN[s, gid] != 0:
            if gmode == G_HEIGHTS:
                z1 = _k_height(gz, k + 1)
                p[GS_IDX[s]] = z1 - z_k if GS_REL[s] != 0 else z1
            else:
                p[GS_IDX[s]] = 0.0 if GS_REL[s] != 0 else z_k
    return z_k


def _k_log_ground(e_g, n, p):
    """Row ``n`` of the ground-slot log (grown as needed): the slots after event ``n``."""
    e_g = _k_reserve2(e_g, n + 1)
    for s in range(GS_N[0]):
        e_g[n, s] = p[GS_IDX[s]]
    return e_g


def _k_settle(n_f, fired_j, fired_t, n_a, a_code, a_leg, g_prev, gk, tg, yg, mode, p, F,
              y_old, t_old, h, tmp, yy, z_k, gx, gz, it):  # fmt: skip
    """The terrain iteration of a step's first landing (``ReferenceRun.settle_terrain``;
    the terrain is the table ``np.interp(x, gx, gz)``). Returns the crossings' number,
    0 (go on) or a reason (``R_TERRAIN_FACE``, ``R_TERRAIN_ITER``), the landing x and the
    iteration count."""
    x = 0.0
    while n_f > 0:
        j0 = fired_j[0]
        g = a_code[j0]
        if IS_FOOTHOLD[g] == 0:
            break
        leg = a_leg[j0]
        _k_dense(F, y_old, t_old, h, fired_t[0], yy)
        x = foothold_x(fired_t[0], yy, p, leg)
        z = np.interp(x, gx, gz)  # allocates (a 0-d array): _k_settle runs with the NRT
        change = False
        rising = False
        for s in range(GS_N[0]):
            if GS_LEG[s] == -1 or GS_LEG[s] == leg:
                v = z - z_k if GS_REL[s] != 0 else z
                if abs(v - p[GS_IDX[s]]) > TERRAIN_TOL:
                    change = True
                    rising = rising or v > p[GS_IDX[s]]
                    p[GS_IDX[s]] = v
        if not change:
            break
        it += 1
        if it > TERRAIN_MAX_ITER:
            return n_f, R_TERRAIN_ITER, x, it
        guard_values(t_old, y_old, p, mode, n_a, a_code, g_prev)
        if rising and g_prev[j0] <= 0.0:
            return n_f, R_TERRAIN_FACE, x, it
        _k_check_vals(tg, yg, p, mode, n_a, a_code, gk, 1, 5)
        n_f = _k_locate(n_a, a_code, g_prev, gk, tg, mode, p, F, y_old, t_old, h, tmp,
                        fired_j, fired_t)  # fmt: skip
    return n_f, 0, x, it


def _k_run(p, breaks, y0, mode0, t0, t_end, rtol, atol, max_step, sample_dt, max_strides,
           record, max_sections, n_err, gmode, gx, gz):  # fmt: skip
    """The event-driven simulation (``ReferenceRun.run``, mirrored).

    ``max_strides < 0``: no stride limit; ``max_sections > 0``: also stop once that many
    section states (the initial one plus one per stride event, ``IS_STRIDE``) are stored.
    ``record``: store the uniform output samples and both sides of every event.
    ``n_err``: the state components under error control (``N_STATE``: all, as the
    reference engine; fewer: the model's dynamic entries ``N_DYN``, the walker's ledger
    quadratures left out). ``gmode``: the ground (``G_NONE``: flat, ``p`` untouched;
    ``G_HEIGHTS``: footholds ``gz = (0, z_1, .., z_M)``; ``G_TERRAIN``: the table ``gx,
    gz``); the ground slots live in a copy of ``p``.
    """
    n = N_STATE
    if gmode != G_NONE:
        p = p.copy()
        _k_ground_start(p, gmode, gz)
    n_fh = 0  # foothold transitions taken
    z_k = 0.0  # height (m) of the current foothold
    it = 0  # terrain iterations of the coming landing
    e_g = np.empty((64 if record and gmode != G_NONE else 1, max(GS_N[0], 1)))
    variant = int(p[VARIANT_PARAM]) if VARIANT_PARAM >= 0 else 0
    T = zeno_period(p)
    max_events = max_events_of(p)
    # --- work arrays ---------------------------------------------------------------
    K = np.empty((16, n))
    F = np.empty((7, n))
    y = y0.copy()
    y_old = np.empty(n)
    y_new = np.empty(n)
    f = np.empty(n)
    tmp = np.empty(n)
    yy = np.empty(n)
    y_pre = np.empty(n)  # an event's state before its reset
    work = np.empty((4, n))
    tg = np.empty(5)
    yg = np.empty((5, n))
    g_prev = np.empty(NG)
    gk = np.empty((5, NG))  # guard values at the check points of a step
    a_code = np.empty(NG, np.int64)  # the armed guards of a segment: id, leg, kind
    a_leg = np.empty(NG, np.int64)
    a_kind = np.empty(NG, np.int64)
    fired_j = np.empty(NG, np.int64)
    fired_t = np.empty(NG)
    pc = np.empty(2 * NG, np.int64)  # pending guards: id, leg, kind; value
    pl = np.empty(2 * NG, np.int64)
    pk = np.empty(2 * NG, np.int64)
    pv = np.empty(2 * NG)
    recent = np.empty(int(max_events) + 4)
    was_armed = np.full(N_GUARDS, -1, np.int64)
    n_recent = 0
    head = 0
    # --- outputs --------------------------------------------------------------------
    cap_s = 1024 if record else 1
    s_t = np.empty(cap_s)
    s_y = np.empty((cap_s, n))
    s_c = np.empty(cap_s, np.int64)
    n_s = 0
    e_t = np.empty(64)
    e_i = np.empty((64, 4), np.int64)  # leg, guard id, mode before, mode after
    e_yb = np.empty((64, n))
    e_ya = np.empty((64, n))
    e_v = np.empty((64, 2))  # guard value, released energy
    n_e = 0
    cap_sec = max_sections if max_sections > 0 else 16
    sec_t = np.empty(cap_sec)
    sec_y = np.empty((cap_sec, n))
    sec_c = np.empty(cap_sec, np.int64)
    sec_t, sec_y, sec_c = _k_record(sec_t, sec_y, sec_c, 0, t0, y, mode0)
    n_sec = 1

    mode = mode0
    t = t0
    status = ST_OK
    reason = R_END
    n_steps = 0
    n_strides = 0
    first_step = -1.0
    next_sample = t0 + sample_dt
    info = 0.0  # extra number for the message (events in one stride)
    if record:
        s_t, s_y, s_c = _k_record(s_t, s_y, s_c, 0, t, y, mode)
        n_s = 1
    finished_loop = True
    # A unilateral contact already violated at the start lets go at once (and an armed
    # nonphysical guard already below zero ends the run): events at t0, first pass below.
    n_p = _k_chained(t, y, p, variant, mode, pc, pl, pk, pv)
    initial = n_p > 0
    # A scheduled parameter switch (the walker: the start-up gain schedule at the end of the
    # speed ramp, a breakpoint); the jump of the stored energy is logged and booked there, as
    # the reference engine does (p_before: the same parameters with the switch not yet made).
    t_switch = switch_time(p)
    p_before = p.copy()
    switch_before(p, p_before)
    while initial or t < t_end - 1e-12:
        if abs(t - t_switch) <= 1e-9:
            for s in range(GS_N[0] if gmode != G_NONE else 0):
                p_before[GS_IDX[s]] = p[GS_IDX[s]]  # the ground as it is now
            e_t, e_i, e_yb, e_ya, e_v = _k_log_event(
                e_t, e_i, e_yb, e_ya, e_v, n_e, t, -1, N_GUARDS, mode, mode, y, y, 0.0,
                _k_switch_energy(t, y, p, p_before, mode)
            )  # fmt: skip
            n_e += 1
            if record and gmode != G_NONE:
                e_g = _k_log_ground(e_g, n_e - 1, p)
            t_switch = np.inf
        tb = min(next_break(t, y, p, mode, breaks), t_end)
        if initial:
            initial = False
        else:
            n_p = _k_arming_edges(t, y, p, variant, mode, was_armed, pc, pl, pk, pv)
        from_below = n_p > 0
        te = t
        if from_below:
            for i in range(n):
                yy[i] = y[i]
        else:
            # ---- integrate one smooth segment [t, tb] (ReferenceRun.integrate_segment) ----
            _k_f(t, y, p, mode, f)
            if first_step < 0.0:
                h_abs = _k_initial_step(t, y, f, tb, max_step, rtol, atol, p, mode, work,
                                        n_err)  # fmt: skip
            else:
                h_abs = min(first_step, tb - t)
            n_a = _k_armed_guards(t, y, p, variant, mode, a_code, a_leg, a_kind)
            guard_values(t, y, p, mode, n_a, a_code, g_prev)
            n_wait = G_N[variant, mode] - n_a  # disarmed guards, re-armed at step ends
            seg_t = t
            while True:
                ok, t_new, h_next = _k_step(seg_t, y, f, h_abs, tb, rtol, atol, max_step, p,
                                            mode, K, y_new, tmp, work, n_err)  # fmt: skip
                n_steps += 1
                if not ok:
                    status = ST_SOLVER
                    reason = R_SOLVER
                    info = seg_t
                    break
                t_old = seg_t
                for i in range(n):
                    y_old[i] = y[i]
                h = t_new - t_old
                if t_new != tb:
                    # step-size proposal carried into the next segment; a step cut short
                    # by the breakpoint does not shrink it (scipy restarts from the cut
                    # step, which only costs steps)
                    first_step = max(h_next, 1e-6)
                elif first_step < 0.0:
                    first_step = max(h, 1e-6)
                # guard crossings at the step end and three interior points
                dt4 = (t_new - t_old) / 4.0
                for k in range(1, 5):
                    tg[k] = k * dt4 + t_old
                tg[4] = t_new
                for i in range(n):
                    yg[4, i] = y_new[i]  # the step end itself (sol(t_new) up to rounding)
                # The 7th-order dense output costs 3 more field evaluations. It is built
                # when output samples fall in the step, or when the screen below is
                # suspicious; otherwise the interior check points are screened on the
                # cubic Hermite interpolant of the step's ends (free: y and f at both
                # ends). The screen differs from the dense output by O(h^4): measured on
                # case2 at rtol 1e-9, up to 2e-6 m in height and 4e-5 m/s at h = 0.02 s.
                # Suspicious (_k_suspect): a sign change at a check point, or an interior
                # value below both end values (a dip that may cross zero between the
                # ends). Then the dense output is built and the interior values are
                # recomputed on it, so the guard crossings are those of the reference
                # engine except for a dip whose ends are within the screen's error of its
                # bottom.
                dense_ok = record and next_sample <= t_new
                if dense_ok:
                    _k_dense_checks(t_old, y_old, y_new, h, p, mode, K, F, tmp, tg, yg)
                else:
                    _k_hermite(y_old, K, y_new, h, yg)
                _k_check_vals(tg, yg, p, mode, n_a, a_code, gk, 1, 5)
                if not dense_ok and _k_suspect(n_a, g_prev, gk):
                    dense_ok = True
                    _k_dense_checks(t_old, y_old, y_new, h, p, mode, K, F, tmp, tg, yg)
                    _k_check_vals(tg, yg, p, mode, n_a, a_code, gk, 1, 4)
                n_f = _k_locate(n_a, a_code, g_prev, gk, tg, mode, p, F, y_old, t_old, h, tmp,
                                fired_j, fired_t)  # fmt: skip
                if gmode == G_TERRAIN and n_f > 0:
                    n_f, why, info, it = _k_settle(n_f, fired_j, fired_t, n_a, a_code, a_leg,
                                                   g_prev, gk, tg, yg, mode, p, F, y_old, t_old,
                                                   h, tmp, yy, z_k, gx, gz, it)  # fmt: skip
                    if why != 0:
                        status = ST_FELL if why == R_TERRAIN_FACE else ST_SOLVER
                        reason = why
                        t = fired_t[0]
                        if why == R_TERRAIN_FACE:
                            j0 = fired_j[0]
                            e_t, e_i, e_yb, e_ya, e_v = _k_log_event(
                                e_t, e_i, e_yb, e_ya, e_v, n_e, t, a_leg[j0], a_code[j0],
                                mode, mode, yy, yy, g_prev[j0], 0.0
                            )  # fmt: skip
                            n_e += 1
                            if record:
                                e_g = _k_log_ground(e_g, n_e - 1, p)
                        break
                te = fired_t[0] if n_f > 0 else t_new
                if record and next_sample <= te:
                    s_t, s_y, s_c, n_s, next_sample = _k_record_grid(
                        s_t, s_y, s_c, n_s, next_sample, te, sample_dt, F, y_old, t_old, h, mode
                    )  # fmt: skip
                if n_f > 0:
                    _k_dense(F, y_old, t_old, h, te, yy)
                    n_p = 0
                    for m in range(n_f):
                        if fired_t[m] - te <= EVENT_TIME_TOL:
                            j = fired_j[m]
                            pc[n_p] = a_code[j]
                            pl[n_p] = a_leg[j]
                            pk[n_p] = a_kind[j]
                            pv[n_p] = guard_value(a_code[j], te, yy, p, mode)
                            n_p += 1
                    break
                # no event in this step
                for i in range(n):
                    y[i] = y_new[i]
                    f[i] = K[12, i]
                seg_t = t_new
                h_abs = h_next
                if t_new - tb >= 0:
                    break
                for j in range(n_a):
                    g_prev[j] = gk[4, j]  # = guard(t_new, y_new), evaluated above
                if n_wait > 0:
                    n_a, n_p = _k_arming_at_step(t_new, y, p, variant, mode, n_a, a_code,
                                                 a_leg, a_kind, g_prev, was_armed, pc, pl,
                                                 pk, pv)  # fmt: skip
                    n_wait = G_N[variant, mode] - n_a
                    if n_p > 0:  # armed on or below zero: fire at once at the step end
                        te = t_new
                        for i in range(n):
                            yy[i] = y[i]
                        break
            if status != ST_OK:
                finished_loop = False
                break
            if n_p == 0:
                t = seg_t
        if n_p > 0:
            # ---- handle events at te with state yy (ReferenceRun.handle_events) --------
            chain_count = 0
            ended = False
            while n_p > 0:
                for m in range(n_p):
                    if pk[m] != K_TRANSITION:
                        status = ST_FELL if pk[m] == K_FELL else ST_NONPHYSICAL
                        reason = R_GUARD
                        e_t, e_i, e_yb, e_ya, e_v = _k_log_event(
                            e_t, e_i, e_yb, e_ya, e_v, n_e, te, pl[m], pc[m], mode, mode, yy, yy,
                            pv[m], 0.0
                        )  # fmt: skip
                        n_e += 1
                        if record and gmode != G_NONE:
                            e_g = _k_log_ground(e_g, n_e - 1, p)
                        ended = True
                        break
                if ended:
                    break
                if record:
                    s_t, s_y, s_c = _k_record(s_t, s_y, s_c, n_s, te, yy, mode)
                    n_s += 1
                for m in range(n_p):
                    leg = pl[m]
                    code = pc[m]
                    mb = mode
                    mode, released = _k_apply_reset(te, yy, p, variant, code, mode, y_pre)
                    n_fh += IS_FOOTHOLD[code]
                    if gmode != G_NONE:
                        z_k = _k_ground_assign(code, leg, p, n_fh, z_k, gmode, gz)
                        if IS_FOOTHOLD[code] != 0:
                            it = 0
                    e_t, e_i, e_yb, e_ya, e_v = _k_log_event(
                        e_t, e_i, e_yb, e_ya, e_v, n_e, te, leg, code, mb, mode, y_pre, yy, pv[m],
                        released
                    )  # fmt: skip
                    n_e += 1
                    if record and gmode != G_NONE:
                        e_g = _k_log_ground(e_g, n_e - 1, p)
                    if IS_STRIDE[code] != 0:
                        n_strides += 1
                        if max_sections <= 0 or n_sec < max_sections:
                            sec_t, sec_y, sec_c = _k_record(sec_t, sec_y, sec_c, n_sec, te, yy,
                                                            mode)  # fmt: skip
                            n_sec += 1
                if record:
                    s_t, s_y, s_c = _k_record(s_t, s_y, s_c, n_s, te, yy, mode)
                    n_s += 1
                # Zeno: more event batches within the window (one stride time) than allowed
                head, n_recent = _k_zeno_window(recent, head, n_recent, te, T)
                if n_recent > max_events:
                    status = ST_ZENO
                    reason = R_ZENO_EVENTS
                    info = float(n_recent)
                    ended = True
                    break
                # chained events: unilateral contacts violated right after the reset
                n_p = _k_chained(te, yy, p, variant, mode, pc, pl, pk, pv)
                chain_count += 1
                if chain_count > 10:
                    status = ST_ZENO
                    reason = R_ZENO_CHAIN
                    ended = True
                    break
            if ended:
                t = te
                finished_loop = False
                break
            t = te
            for i in range(n):
                y[i] = yy[i]
            if from_below:
                continue
        if max_strides >= 0 and n_strides > max_strides:
            reason = R_STRIDES
            finished_loop = False
            break
        if max_sections > 0 and n_sec >= max_sections:
            reason = R_STRIDES
            finished_loop = False
            break
    if finished_loop:
        t = t_end
    if status == ST_OK and record:
        s_t, s_y, s_c = _k_record(s_t, s_y, s_c, n_s, t, y, mode)
        n_s += 1
    return (
        status,
        reason,
        t,
        y,
        mode,
        n_steps,
        n_strides,
        info,
        s_t[:n_s],
        s_y[:n_s],
        s_c[:n_s],
        e_t[:n_e],
        e_i[:n_e],
        e_yb[:n_e],
        e_ya[:n_e],
        e_v[:n_e],
        sec_t[:n_sec],
        sec_y[:n_sec],
        sec_c[:n_sec],
        n_fh,
        e_g[: n_e if record and gmode != G_NONE else 0],
    )


def _k_batch(pmat, bmat, y0s, m0, t0, t_end, rtol, atol, max_step, n_sec, n_err, out_t, out_y,
             out_m, out_status, out_n, gmode, gmat, out_fh, lo, hi):  # fmt: skip
    """``_k_run`` for rows ``lo..hi-1`` of ``y0s`` (sections only); compiled ``nogil``.
    ``gmat``: the foothold table ``(0, z_1, .., z_M)`` of each run (one row: shared)."""
    p_step = 0 if pmat.shape[0] == 1 else 1
    g_step = 0 if gmat.shape[0] == 1 else 1
    gx = np.zeros(1)
    for b in range(lo, hi):
        ip = b * p_step
        res = _k_run(pmat[ip], bmat[ip], y0s[b], m0[b], t0, t_end, rtol, atol, max_step, 1.0,
                     -1, False, n_sec, n_err, gmode, gx, gmat[b * g_step])  # fmt: skip
        out_status[b] = res[0]
        out_fh[b] = res[19]
        st = res[16]
        sy = res[17]
        sm = res[18]
        m = st.shape[0]
        out_n[b] = m
        for k in range(m):
            out_t[b, k] = st[k]
            out_m[b, k] = sm[k]
            for i in range(sy.shape[1]):
                out_y[b, k, i] = sy[k, i]


_KERNEL_NAMES = (
    "_k_f",
    "_k_f_row",
    "_k_chained",
    "_k_rms",
    "_k_initial_step",
    "_k_stages",
    "_k_step",
    "_k_dense_prep",
    "_k_dense",
    "_k_hermite",
    "_k_dense_row",
    "_k_reserve1",
    "_k_log_event",
    "_k_reserve2",
    "_k_dense_checks",
    "_k_check_vals",
    "_k_gdense",
    "_k_brentq",
    "_k_record",
    "_k_record_grid",
    "_k_arming_edges",
    "_k_armed_guards",
    "_k_arming_at_step",
    "_k_suspect",
    "_k_locate",
    "_k_apply_reset",
    "_k_zeno_window",
    "_k_switch_energy",
    "_k_height",
    "_k_ground_start",
    "_k_ground_assign",
    "_k_log_ground",
    "_k_settle",
    "_k_run",
    "_k_batch",
)
#: The kernels that allocate arrays (the rest are compiled without the NRT).
_NRT_KERNELS = frozenset(("_k_reserve1", "_k_reserve2", "_k_log_event", "_k_record",
                          "_k_record_grid", "_k_log_ground", "_k_settle", "_k_run",
                          "_k_batch"))  # fmt: skip
#: Kernel global -> name in the bound model's namespace.
_MODEL_NAMES = {"flow": "flow", "guard_value": "guard_value", "guard_armed": "guard_armed",
                "reset_into": "reset_into", "guard_values": "guard_values",
                "next_break": "next_break", "stored_energy": "stored_energy",
                "zeno_period": "zeno_period", "max_events_of": "max_events",
                "switch_time": "switch_time", "switch_before": "switch_before",
                "foothold_x": "foothold_x"}  # fmt: skip
_TABLES = ("G_N", "G_ID", "G_LEG", "G_KIND", "G_CHAIN", "G_ARMED", "IN_MODE", "TR_NEXT",
           "TR_RESET", "IS_STRIDE", "IS_FOOTHOLD", "GS_N", "GS_IDX", "GS_LEG", "GS_REL",
           "GS_ASSIGN")  # fmt: skip


def compiled_kernels(model: Any = None, backend_name: str = "numba") -> types.SimpleNamespace:
    """The kernel functions bound to ``model`` (default: the first built-in model, the
    walker) for ``backend_name`` (made once per model and backend).

    ``"numba"``: njit-compiled (lazily, on first call) with ``nogil=True``, so that threads
    run ``_k_batch`` blocks in parallel, and cached in the model's own directory.
    ``"python"``: the same source run by the interpreter (slow; for debugging).
    """
    if model is None:
        from fowalk.sim.results import _default_model

        model = _default_model()
    return _compiled(model, backend_name)


@cache
def _compiled(model: Any, backend_name: str) -> types.SimpleNamespace:
    from fowalk.model.backend import _rebind, bind, numba_caching

    ns = bind(model, backend_name)
    # This module's globals (the codes of tables.py imported above, the tolerances), with
    # the placeholders replaced: the kernels must be defined in this module.
    glb: dict[str, Any] = dict(globals())
    for k, name in _MODEL_NAMES.items():
        glb[k] = getattr(ns, name)
    for name in _TABLES:
        glb[name] = np.ascontiguousarray(getattr(ns, name))
    glb.update(N_STATE=int(ns.n_state), NG=max(8, int(ns.ng_max)), N_GUARDS=max(len(ns.guards), 1),
               VARIANT_PARAM=int(ns.variant_param))  # fmt: skip
    glb.update(dop853_tableau())
    out = {}
    numba_ = backend_name == "numba"
    ctx = numba_caching(model.source_key) if numba_ else contextlib.nullcontext(False)
    with ctx as cached:
        for name in _KERNEL_NAMES:
            g = _rebind(globals()[name], glb)
            if backend_name == "numba":
                import numba

                # error_model="numpy": a division by zero gives inf/nan as in scipy's C
                # brentq (the physics keeps backend's Python semantics, like the reference).
                # Kernels that allocate nothing run without reference counting (see
                # backend.build): an atomic incref/decref per array argument and call.
                g = numba.njit(error_model="numpy", nogil=True, cache=cached,
                               _nrt=name in _NRT_KERNELS)(g)  # fmt: skip
            glb[name] = g
            out[name] = g
    out["bound"] = ns
    return types.SimpleNamespace(**out)


compiled_kernels.cache_info = _compiled.cache_info  # type: ignore[attr-defined]
