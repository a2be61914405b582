"""Gait measures: derived time series, per-stride timing, forces, and the energy ledger.

A *stride* runs from one left touchdown (heel strike) to the next; percentages are of
that stride's duration (the gait cycle). Forces are reported for the left leg, like the
single-foot force-plate curves of human data, in body weights (BW).

Energy ledger of a stride (each term in J, derived in ``docs/model.md``)::

    dE_mech + dV_spring = W_act + W_kmod - W_damp + W_ankle - E_released

``E_mech = m v^2/2 + m g y``; ``V_spring`` is the elastic energy of the stance legs;
``W_act = int F dLd/dt`` the rest-length actuator's work; ``W_kmod = int k'/2 (Ld-L)^2``
the work of stiffness modulation; ``W_damp = int b (dLd/dt - dL/dt)^2`` the dissipation;
``W_ankle = int tau dtheta_a/dt``; ``E_released`` the spring energy a leg still holds when
its foot leaves the ground (a massless leg drops it at once). The work terms are
integrated with the state, so the residual checks that the force model, the kinematics and
the bookkeeping agree.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from fowalk.model.backend import build
from fowalk.model.equations import STANCE_FIELDS, SWING, S
from fowalk.model.params import P

__all__ = ["StrideMeasures", "derived_series", "flight_time", "stride_measures", "summary"]

_npb = build("numpy")
_py = build("python")


def derived_series(
    t: np.ndarray, y: np.ndarray, contacts: np.ndarray, p: np.ndarray
) -> dict[str, np.ndarray]:
    """Per-sample derived quantities, evaluated by the numpy build of the model equations.

    Parameters
    ----------
    t : ndarray, shape (N,)
    y : ndarray, shape (N, N_STATE)
    contacts : ndarray, shape (N, 2)
    p : ndarray, shape (N_PARAMS,)

    Returns
    -------
    dict of ndarray, shape (N,)
        For each leg ``l``/``r``: ``{leg}_<field>`` for the stance fields
        (:data:`fowalk.model.equations.STANCE_FIELDS`: ``fx, fy`` force on the mass = ground
        reaction force (N), ``F`` axial force (N), ``tau`` ankle moment (N m), ``L`` leg
        length (m), ``theta`` leg angle (rad), ``F_heel``, ``F_toe`` (N), ``cop_x`` (m),
        ``theta_a`` ankle angle (rad), ``theta_f`` foot angle (rad), powers (W)), NaN
        where not meaningful in swing (leg length and angle are the swing values). Also
        ``grf_x``, ``grf_y`` (N, both legs), ``energy`` (J, mechanical), ``speed_desired``.
    """
    n = t.shape[0]
    out: dict[str, np.ndarray] = {}
    yT = y.T
    for leg, name in ((0, "l"), (1, "r")):
        cols = {f: np.full(n, np.nan) for f in STANCE_FIELDS}
        for c in np.unique(contacts[:, leg]):
            mask = contacts[:, leg] == c
            tt, yy = t[mask], yT[:, mask]
            if c == SWING:
                ld, _ = _npb.rest_length(tt, p, leg)
                cols["L"][mask] = ld
                cols["theta"][mask] = _npb.swing_angle(tt, yy, p, leg)
                for f in ("fx", "fy", "F", "tau", "F_heel", "F_toe"):
                    cols[f][mask] = 0.0
                continue
            idx = np.flatnonzero(mask)
            other = contacts[idx, 1 - leg]
            for o in np.unique(other):
                sub = other == o
                r = _npb.stance_leg(tt[sub], yy[:, sub], p, leg, int(c), int(o))
                for f, v in zip(STANCE_FIELDS, r, strict=True):
                    cols[f][idx[sub]] = v
        for f in STANCE_FIELDS:
            out[f"{name}_{f}"] = cols[f]
        out[f"{name}_contact"] = contacts[:, leg].astype(int)
    out["grf_x"] = out["l_fx"] + out["r_fx"]
    out["grf_y"] = out["l_fy"] + out["r_fy"]
    m, g = p[P.M], p[P.G]
    out["energy"] = 0.5 * m * (y[:, S.VX] ** 2 + y[:, S.VY] ** 2) + m * g * y[:, S.Y]
    out["speed_desired"] = np.broadcast_to(_npb.desired_speed(t, p), t.shape).copy()
    return out


@dataclass(frozen=True)
class StrideMeasures:
    """Measures of one stride (left touchdown to left touchdown). Units in names."""

    t_start_s: float
    stride_time_s: float
    stride_length_m: float
    speed_mps: float
    heel_off_pct: float  # left heel-off (ankle model), NaN otherwise
    toe_off_pct: float  # left toe-off (ankle) or lift-off (point foot)
    opposite_toe_off_pct: float
    opposite_heel_strike_pct: float
    double_support_pct: float
    flight_pct: float
    grf_y_peak1_bw: float
    grf_y_peak1_pct: float
    grf_y_valley_bw: float
    grf_y_valley_pct: float
    grf_y_peak2_bw: float
    grf_y_peak2_pct: float
    grf_x_min_bw: float
    grf_x_min_pct: float
    grf_x_max_bw: float
    grf_x_max_pct: float
    com_excursion_m: float
    ankle_moment_peak_Nm_per_kg: float
    ankle_moment_peak_pct: float
    ankle_work_J: float  # both ankles over the stride
    min_toe_force_bw: float  # most negative (pulling) foot-flat toe force, left leg
    dE_mech_J: float
    dV_spring_J: float
    W_act_J: float
    W_kmod_J: float
    W_damp_J: float
    W_ankle_J: float
    E_released_J: float
    ledger_residual: float  # |balance| / energy scale of the stride
    impulse_residual: float  # |int GRF dt - (0, m g T)| / (m g T)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def _spring_total(t: float, y: np.ndarray, contacts, p: np.ndarray) -> float:
    cs = [int(c) for c in contacts]
    return float(sum(_py.spring_energy(t, y, p, leg, cs[leg], cs[1 - leg]) for leg in (0, 1)))


def stride_measures(result) -> list[StrideMeasures]:
    """Measures of every complete stride of a :class:`~fowalk.sim.results.SimResult`."""
    p = result.params.vector()
    m, g = p[P.M], p[P.G]
    ev = result.events
    tds = result.events_of("touchdown", leg=0)
    index = {id(e): i for i, e in enumerate(ev)}
    d = result.derived
    t = result.t
    out = []
    for a, b in zip(tds[:-1], tds[1:], strict=False):
        T = b.t - a.t
        inside = [e for e in ev if a.t < e.t < b.t or (e.t == b.t and e is not b)]

        def pct(leg: int, names: tuple[str, ...], inside=inside, a=a, T=T) -> float:
            for e in inside:
                if e.leg == leg and e.name in names:
                    return 100.0 * (e.t - a.t) / T
            return float("nan")

        ya, yb = a.y_after, b.y_after
        sel = (t >= a.t) & (t <= b.t)
        ts = t[sel]
        ph = 100.0 * (ts - a.t) / T
        fy = d["l_fy"][sel] / (m * g)
        fx = d["l_fx"][sel] / (m * g)
        # stance of the reference leg: from heel strike until its lift-off
        lo = pct(0, ("toe_off", "liftoff"))
        st = ph <= (lo if np.isfinite(lo) else 100.0)
        fy_st, ph_st = fy[st], ph[st]
        half = ph_st <= (np.nanmax(ph_st) / 2.0 if ph_st.size else 0)
        i1 = int(np.argmax(np.where(half, fy_st, -np.inf)))
        i2 = int(np.argmax(np.where(~half, fy_st, -np.inf))) if (~half).any() else i1
        lo_i, hi_i = sorted((i1, i2))
        iv = lo_i + int(np.argmin(fy_st[lo_i : hi_i + 1])) if hi_i > lo_i else i1
        tau = d["l_tau"][sel] / m
        itau = int(np.nanargmax(tau))
        ftoe = np.where(d["l_contact"][sel] == 1, d["l_F_toe"][sel], np.inf)
        # contacts: time both legs on the ground, time both in the air
        ds, fl = _contact_times(result, a.t, b.t)
        dE = 0.5 * m * (yb[S.VX] ** 2 + yb[S.VY] ** 2 - ya[S.VX] ** 2 - ya[S.VY] ** 2) + m * g * (
            yb[S.Y] - ya[S.Y]
        )
        # the springs with the ground in force after each touchdown (on uneven ground the
        # stance feet stand on their footholds; flat: ``p`` itself)
        dV = _spring_total(b.t, yb, b.contacts_after, result.pvec_after(b)) - _spring_total(
            a.t, ya, a.contacts_after, result.pvec_after(a)
        )
        w_act = yb[S.W_ACT] - ya[S.W_ACT]
        w_damp = yb[S.W_DAMP] - ya[S.W_DAMP]
        w_kmod = yb[S.W_KMOD] - ya[S.W_KMOD]
        w_ankle = yb[S.W_ANKLE] - ya[S.W_ANKLE]
        # energy booked by the resets after a's (its own is in the start state) up to and
        # including b's (the end state is b's post-reset state)
        ia, ib = index[id(a)], index[id(b)]
        rel = sum(e.released_J for e in ev[ia + 1 : ib + 1])
        balance = dE + dV - (w_act + w_kmod - w_damp + w_ankle - rel)
        scale = abs(w_act) + abs(w_damp) + abs(w_kmod) + abs(w_ankle) + abs(rel) + abs(dE)
        imp = np.array([yb[S.IMP_X] - ya[S.IMP_X], yb[S.IMP_Y] - ya[S.IMP_Y]])
        imp_res = float(np.linalg.norm(imp - np.array([0.0, m * g * T])) / (m * g * T))
        out.append(
            StrideMeasures(
                t_start_s=a.t,
                stride_time_s=T,
                stride_length_m=yb[S.X] - ya[S.X],
                speed_mps=(yb[S.X] - ya[S.X]) / T,
                heel_off_pct=pct(0, ("heel_off",)),
                toe_off_pct=lo,
                opposite_toe_off_pct=pct(1, ("toe_off", "liftoff")),
                opposite_heel_strike_pct=pct(1, ("touchdown",)),
                double_support_pct=100.0 * ds / T,
                flight_pct=100.0 * fl / T,
                grf_y_peak1_bw=float(fy_st[i1]),
                grf_y_peak1_pct=float(ph_st[i1]),
                grf_y_valley_bw=float(fy_st[iv]),
                grf_y_valley_pct=float(ph_st[iv]),
                grf_y_peak2_bw=float(fy_st[i2]),
                grf_y_peak2_pct=float(ph_st[i2]),
                grf_x_min_bw=float(fx.min()),
                grf_x_min_pct=float(ph[int(np.argmin(fx))]),
                grf_x_max_bw=float(fx.max()),
                grf_x_max_pct=float(ph[int(np.argmax(fx))]),
                com_excursion_m=float(result.y[sel, S.Y].max() - result.y[sel, S.Y].min()),
                ankle_moment_peak_Nm_per_kg=float(tau[itau]),
                ankle_moment_peak_pct=float(ph[itau]),
                ankle_work_J=float(w_ankle),
                min_toe_force_bw=float(min(ftoe.min(), 0.0) / (m * g))
                if np.isfinite(ftoe.min())
                else 0.0,
                dE_mech_J=float(dE),
                dV_spring_J=float(dV),
                W_act_J=float(w_act),
                W_kmod_J=float(w_kmod),
                W_damp_J=float(w_damp),
                W_ankle_J=float(w_ankle),
                E_released_J=float(rel),
                ledger_residual=float(abs(balance) / max(scale, 1e-12)),
                impulse_residual=imp_res,
            )
        )
    return out


def _contact_times(result, t0: float, t1: float) -> tuple[float, float]:
    """Time (s) in ``[t0, t1]`` with both legs on the ground, and with both in the air."""
    ds = fl = 0.0
    contacts = tuple(int(c) for c in result.contacts[0])
    t_prev = float(result.t[0])
    marks = [(e.t, tuple(int(c) for c in e.contacts_after)) for e in result.events]
    marks.append((float(result.t[-1]), None))
    for te, after in marks:
        lo, hi = max(t_prev, t0), min(te, t1)
        if hi > lo:
            if contacts[0] != SWING and contacts[1] != SWING:
                ds += hi - lo
            elif contacts[0] == SWING and contacts[1] == SWING:
                fl += hi - lo
        if after is not None:
            contacts = after
        t_prev = te
    return ds, fl


def flight_time(result) -> float:
    """Total time (s) of the run with both legs in swing."""
    return _contact_times(result, float(result.t[0]), float(result.t[-1]))[1]


def summary(result, *, last: int = 5) -> dict:
    """Headline numbers of a run: outcome, speed and timing over the last strides, checks.

    ``mean_speed`` and ``timing_pct`` average the last ``last`` strides; ``ledger_residual``
    is the worst stride's; ``impulse_residual`` is the last stride's.
    """
    strides = stride_measures(result)
    tail = strides[-last:]

    def mean(key: str) -> float | None:
        vals = [getattr(s, key) for s in tail]
        v = float(np.nanmean(vals)) if vals and np.isfinite(vals).any() else None
        return v

    uses_toe = result.params.model == "ankle"
    return {
        "status": result.status.value,
        "message": result.message,
        "model": result.params.model,
        "engine": result.engine,
        "duration_s": float(result.t[-1] - result.t[0]),
        "n_strides": len(strides),
        "mean_speed": mean("speed_mps"),
        "stride_time_s": mean("stride_time_s"),
        "stride_length_m": mean("stride_length_m"),
        "timing_pct": {
            "heel_off": mean("heel_off_pct") if uses_toe else None,
            "toe_off": mean("toe_off_pct"),
            "opposite_toe_off": mean("opposite_toe_off_pct"),
            "opposite_heel_strike": mean("opposite_heel_strike_pct"),
            "double_support": mean("double_support_pct"),
        },
        "flight_time": flight_time(result),
        "grf_bw": {
            k: mean(k)
            for k in (
                "grf_y_peak1_bw",
                "grf_y_valley_bw",
                "grf_y_peak2_bw",
                "grf_x_min_bw",
                "grf_x_max_bw",
            )
        },
        "com_excursion_m": mean("com_excursion_m"),
        "ankle_moment_peak_Nm_per_kg": mean("ankle_moment_peak_Nm_per_kg"),
        "ankle_work_J": mean("ankle_work_J"),
        "min_toe_force_bw": min((s.min_toe_force_bw for s in strides), default=None),
        "ledger_residual": max((s.ledger_residual for s in strides), default=None),
        "impulse_residual": strides[-1].impulse_residual if strides else None,
    }
