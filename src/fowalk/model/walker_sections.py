"""Sections, start states and map hooks of the walker family (:mod:`fowalk.model.walker`).

The sections are declared as interface specs (:class:`fowalk.model.interface.StrobeSection`,
:class:`~fowalk.model.interface.EventSection`), built per parameter set by the factories of
:data:`SECTIONS`; :mod:`fowalk.maps.section` turns them into the generic ``Section``.

Section coordinates are complete and minimal: the cyclic forward position is removed
(anchors are stored relative to the mass), and every quantity the future depends on is
kept: the stance foot's position, the swing leg's time since lift-off and lift-off angle
(the swing trajectory and the touchdown arming read them), and, where the foot-flat
ankle reads it (``WalkerParams.touchdown_neutral_weight > 0``: the touchdown-neutral
reading or a positive ``ankle_neutral_blend``), the stance leg's touchdown angle. Slots the
future does not read (the stance leg's timer in foot-flat, the swing leg's old anchor) are
left out.

``strobe`` (clock-driven models, the default)
    the state at a fixed clock phase of the left leg in single support. No event sits on
    it, so its dimension is fixed and the return time is exactly one clock period.
``touchdown`` (clock-driven models)
    the state just after the left leg's touchdown reset. The system is non-autonomous, so
    the left clock phase at the crossing is a coordinate (``phase_l``, wrapped to
    ``[-0.25, 0.75)``) and the return time varies. What the event fixes is left out: the
    left timer is zero, and the left anchor and touchdown angle follow from the touchdown
    geometry (the swing ankle, at rest length ``L_d(t)`` along the swing angle, is on the
    ground: ``anchor - x = sqrt(L_d^2 - y^2)``, ``angle0 = atan2(anchor - x, y)``). The
    right leg's contact at the crossing is part of the section (``right=`` or ``mode=``).
``apex`` (bslip)
    left single support where ``vy`` crosses zero downward. The bslip field does not read
    the clock (checked), so there is no phase coordinate; ``vy = 0`` is left out and the
    forward speed is replaced by the total energy ``E = m (vx^2 + vy^2)/2 + m g y +
    k (L0 - L)^2/2`` (J), which the conservative model keeps: one multiplier is exactly 1.

The chart data of each section (state index and relative flag of every coordinate, the
contact pair, the derived slots) is in the spec's ``info``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from fowalk.model.backend import build
from fowalk.model.equations import (
    FLAT,
    N_STATE,
    STANCE,
    STANCE_FIELDS,
    SWING,
    TOE,
    Contact,
    S,
    slot,
)
from fowalk.model.hybrid import initial_contacts, midstride_state, standing_state
from fowalk.model.interface import EventSection, StrobeSection
from fowalk.model.params import P, on_gait

__all__ = [
    "ENERGY",
    "GEYER_APEX_SPEED",
    "GEYER_ENERGY_J",
    "PHASE",
    "SECTIONS",
    "apex",
    "energy",
    "freeze",
    "mirror",
    "mirror_mode",
    "orbit_monitors",
    "settle_periods",
    "start",
    "starts",
    "strobe",
    "touchdown",
]

#: ``info["index"]`` codes of coordinates that are not state slots.
PHASE = -1  # left-leg clock phase at the crossing (1), wrapped to [-0.25, 0.75)
ENERGY = -2  # total energy (J): kinetic + potential + stance-spring
#: System energy of the bslip walking orbit of Geyer, Seyfarth & Blickhan (2006), J.
GEYER_ENERGY_J = 816.0
#: Apex forward speed (m/s) of the symmetric guess at that energy (Geyer et al.: ~1.1 m/s).
GEYER_APEX_SPEED = 1.1

_py = build("python")
_NC = len(Contact)


def _mode(cl: int, cr: int) -> int:
    return _NC * int(cl) + int(cr)


def _columns(rows: list[tuple]) -> tuple[tuple, tuple, tuple, tuple]:
    names, units, index, rel = zip(*rows, strict=True)
    return tuple(names), tuple(units), tuple(int(i) for i in index), tuple(bool(r) for r in rel)


def _slots_to_state(z, index, relative, x: float) -> np.ndarray:
    """A state with the slot coordinates of ``z`` (relative ones shifted by ``x``), mass at
    ``x``, every other slot zero (the future does not read them)."""
    y = np.zeros(N_STATE)
    y[S.X] = x
    for k, (i, rel) in enumerate(zip(index, relative, strict=True)):
        if i >= 0:
            y[i] = z[k] + (x if rel else 0.0)
    return y


def _check_shape(z, names) -> np.ndarray:
    z = np.asarray(z, dtype=float)
    if z.shape != (len(names),):
        raise ValueError(f"z has shape {z.shape}; expected ({len(names)},) for {names}")
    return z


def energy(params, y: np.ndarray, contacts, t: float = 0.0) -> float:
    """Kinetic + potential + stance-spring energy (J) of state ``y`` in ``contacts``."""
    pv = params.vector()
    m, g = params.mass_kg, params.gravity_mps2
    yl = list(np.asarray(y, dtype=float))
    cs = [int(c) for c in contacts]
    spring = sum(float(_py.spring_energy(t, yl, pv, leg, cs[leg], cs[1 - leg])) for leg in (0, 1))
    return 0.5 * m * (yl[S.VX] ** 2 + yl[S.VY] ** 2) + m * g * yl[S.Y] + spring


# ---------------------------------------------------------------------------------------
# Stroboscopic section
# ---------------------------------------------------------------------------------------
def _contact_pair(params, mode) -> tuple[Contact, Contact]:
    """The contact pair ``(left, right)`` of ``mode``, checked against the model's contacts."""
    valid = (SWING, FLAT, TOE) if params.model == "ankle" else (SWING, STANCE)
    m = int(mode)
    pair = divmod(m, _NC) if 0 <= m < _NC * _NC else None
    if pair is None or not all(c in valid for c in pair):
        names = ", ".join(f"{_mode(a, b)} ({Contact(a).name}_{Contact(b).name})"
                          for a in valid for b in valid)  # fmt: skip
        raise ValueError(f"mode = {mode!r} is not a contact pair of model {params.model!r}; "
                         f"valid modes: {names}")  # fmt: skip
    return Contact(pair[0]), Contact(pair[1])


def strobe(params, *, phase: float = 0.3, mode: int | None = None) -> StrobeSection:
    """Stroboscopic section at left-leg clock ``phase``, clock-driven models.

    Parameters
    ----------
    params : WalkerParams
    phase : float
        Left-leg clock phase of the crossing, in (0, 1).
    mode : int, optional
        The contact pair on the section (``4 left + right``, :class:`fowalk.model.walker.Mode`).
        Default: left stance, right swing, the pair the presets' gaits are in at phase 0.3.

    Notes
    -----
    The default pair (``mode`` None or that pair's mode) keeps its historical layout
    ``(y, vx, vy, heel_l_rel | foot_l_rel, tau_r, angle0_r[, angle0_l])``: the fixed points,
    claim tables and files written so far are in it (it keeps the swing slots even where the
    future does not read them: multipliers 0). Any other pair has ``(y, vx, vy)`` followed by
    each leg's slots in that contact (the slots the future reads, as on the touchdown
    section: anchor of a foot on the ground, relative to the mass; push-off timer; swing
    timer and lift-off angle; touchdown angle where the ankle reads it,
    ``touchdown_neutral_weight > 0``). The
    stride map's multipliers do not depend on the section's phase or pair (the maps at two
    phases are conjugate by the flow between them), up to zeros where the dimension differs.
    """
    if params.model == "bslip":
        raise ValueError(
            "model = 'bslip' has no clock; a stroboscopic section needs a clock-driven model "
            "(ankle, point-foot)"
        )
    if not 0.0 < phase < 1.0:
        raise ValueError(f"phase = {phase} is out of range (0, 1)")
    stance = FLAT if params.model == "ankle" else STANCE
    contacts = (stance, SWING) if mode is None else _contact_pair(params, mode)
    if contacts == (stance, SWING):
        rows = [("y", "m", S.Y, False), ("vx", "m/s", S.VX, False), ("vy", "m/s", S.VY, False),
                ("heel_l_rel" if stance == FLAT else "foot_l_rel", "m", S.L_ANCHOR, True),
                ("tau_r", "s", S.R_TAU, False), ("angle0_r", "rad", S.R_ANGLE0, False)]  # fmt: skip
        if params.model == "ankle" and params.touchdown_neutral_weight > 0.0:
            rows.append(("angle0_l", "rad", S.L_ANGLE0, False))
        if _reads_liftoff_speed(params):
            rows.append(("vlo_r", "m/s", S.R_ANCHOR, False))  # the swing leg's sample
    else:
        rows = [("y", "m", S.Y, False), ("vx", "m/s", S.VX, False), ("vy", "m/s", S.VY, False)]
        rows += [*_leg_slots(params, 0, contacts[0]), *_leg_slots(params, 1, contacts[1])]
    names, units, index, rel = _columns(rows)
    T, phase0 = params.stride_time_s, params.clock_phase0
    mode = _mode(*contacts)

    def time(n, z, p):
        return ((phase - phase0) % 1.0 + n) * T

    def lift(z, p, x: float = 0.0):
        return time(0, z, p), _slots_to_state(_check_shape(z, names), index, rel, x), mode

    def project(t, y, p):
        y = np.asarray(y, dtype=float)
        z = y[list(index)].copy()
        z[list(rel)] -= y[S.X]
        return z

    info = {"index": index, "relative": rel, "contacts": contacts, "phase0": phase0}
    return StrobeSection("strobe", lambda p: p.stride_time_s, phase, names, lift,
                         project=project, units=units, time=time, mode=mode,
                         info=info)  # fmt: skip


# ---------------------------------------------------------------------------------------
# Event sections
# ---------------------------------------------------------------------------------------
def _reads_liftoff_speed(params) -> bool:
    """Whether the placement law reads the swing leg's lift-off velocity (kept in its
    anchor slot, ``equations.placement_speed``): then that slot is a section coordinate,
    with feedback on or frozen (frozen, the law is not read and the coordinate's multiplier
    is 0, but both maps of one orbit share its section)."""
    return bool(params.vector()[P.FP_V_W] > 0.0)


def _leg_slots(params, leg: int, contact: Contact) -> list[tuple]:
    """``(name, unit, index, relative)`` of the slots of ``leg`` the future reads."""
    side = "lr"[leg]
    anchor = {FLAT: "heel", TOE: "toe", STANCE: "foot"}
    out = []
    if contact == SWING:
        slow_swing = not params.swing_instant
        if slow_swing or params.arm_delay_s > 0.0:
            out.append((f"tau_{side}", "s", slot(leg, 1), False))
        if slow_swing:
            out.append((f"angle0_{side}", "rad", slot(leg, 2), False))
        if _reads_liftoff_speed(params):
            out.append((f"vlo_{side}", "m/s", slot(leg, 0), False))
        return out
    out.append((f"{anchor[contact]}_{side}_rel", "m", slot(leg, 0), True))
    if contact == TOE:
        out.append((f"tau_{side}", "s", slot(leg, 1), False))
    if contact == FLAT and params.touchdown_neutral_weight > 0.0:
        out.append((f"angle0_{side}", "rad", slot(leg, 2), False))
    return out


def _energy_scales(index, params):
    e = params.mass_kg * params.gravity_mps2 * params.leg_length_m
    return np.array([e if i == ENERGY else 1.0 for i in index])


def _project(index, rel, contacts, kind):
    def project(t, y, p):
        y = np.asarray(y, dtype=float)
        pv = p.vector()
        z = np.empty(len(index))
        for k, (i, r) in enumerate(zip(index, rel, strict=True)):
            if i == PHASE:
                if t is None:
                    raise ValueError(f"the {kind} section's phase_l needs the time t")
                z[k] = _py.stance_phase(float(t), pv, 0)
            elif i == ENERGY:
                z[k] = energy(p, y, contacts, 0.0 if t is None else t)
            else:
                z[k] = y[i] - (y[S.X] if r else 0.0)
        return z

    return project


def touchdown(
    params, *, right: Contact | int | None = None, mode: int | None = None
) -> EventSection:
    """Section just after the left leg's touchdown (post-reset), clock-driven models.

    Parameters
    ----------
    params : WalkerParams
    right : Contact, optional
        The right leg's contact at the crossing (default: foot flat for the ankle model,
        stance for the point foot, i.e. double support).
    mode : int, optional
        The mode on the section instead (its right contact is taken; the left one is the
        landing leg's stance contact).
    """
    if params.model == "bslip":
        raise ValueError(
            "model = 'bslip' has no clock phase to put on a touchdown section; use the apex "
            "section for bslip"
        )
    left = FLAT if params.model == "ankle" else STANCE
    if mode is not None:
        cl, right = divmod(int(mode), _NC)
        if cl != left:
            raise ValueError(f"mode = {mode!r}: the left leg lands in {left.name}, not "
                             f"{Contact(cl).name}")  # fmt: skip
    right = left if right is None else Contact(int(right))
    if right not in (SWING, left) and not (params.model == "ankle" and right == TOE):
        raise ValueError(f"right = {right!r} is not a contact of model {params.model!r}")
    rows = [("phase_l", "1", PHASE, False), ("y", "m", S.Y, False), ("vx", "m/s", S.VX, False),
            ("vy", "m/s", S.VY, False), *_leg_slots(params, 1, right)]  # fmt: skip
    names, units, index, rel = _columns(rows)
    anchor = "heel_l_rel" if left == FLAT else "foot_l_rel"
    T, phase0 = params.stride_time_s, params.clock_phase0
    k_phase = index.index(PHASE)
    contacts = (left, right)

    def time(n, z, p):
        if z is None:
            raise ValueError("the touchdown section's crossing time needs z (phase_l)")
        return (n + float(z[k_phase]) - phase0) * T

    def lift(z, p, x: float = 0.0):
        z = _check_shape(z, names)
        y = _slots_to_state(z, index, rel, x)
        t = time(0, z, p)
        ld, _ = _py.rest_length(t, p.vector(), 0)
        ax = math.sqrt(max(ld * ld - y[S.Y] ** 2, 0.0))  # foot ahead of the mass
        y[S.L_ANCHOR] = x + ax
        y[S.L_TAU] = 0.0
        y[S.L_ANGLE0] = math.atan2(ax, y[S.Y])
        return t, y, _mode(left, right)

    info = {"index": index, "relative": rel, "contacts": contacts, "phase0": phase0,
            "period": T, "derived": (anchor, "tau_l", "angle0_l")}  # fmt: skip
    return EventSection("touchdown", "touchdown", names, lift, leg=0,
                        project=_project(index, rel, contacts, "touchdown"), units=units,
                        time=time, max_time=lambda p: 3.0 * p.stride_time_s,
                        mode=_mode(left, right), info=info)  # fmt: skip


def _clock_dependence(p) -> list[str]:
    """Fields through which the bslip field would read the clock (empty: autonomous)."""
    bad = []
    if p.retraction_m != 0.0:
        bad.append(f"retraction_m = {p.retraction_m}")
    if not p.k_td_Npm == p.k_ss_Npm == p.k_po_Npm:
        bad.append("k_td_Npm, k_ss_Npm, k_po_Npm differ")
    if not p.zeta_td == p.zeta_ss == p.zeta_po:
        bad.append("zeta_td, zeta_ss, zeta_po differ")
    if not p.swing_instant:
        bad.append("swing_instant = false")
    if p.arm_block_end_phase > p.arm_block_start_phase:
        bad.append("non-empty touchdown arming window")
    if p.fp_feedback and p.startup_ramp_s + p.startup_hold_s > 0.0:
        bad.append("fp_feedback with a desired-speed ramp")
    return bad


def _apex_guard(t, y, p):
    """Zero at the apex: ``vy`` crosses zero downward."""
    return y[S.VY]


def apex(params) -> EventSection:
    """Apex of left single support, ``vy`` crossing zero downward (bslip).

    Coordinates ``(y, energy, foot_l_rel)`` plus the swing leg's timer if touchdown
    arming reads it (``arm_delay_s > 0``).
    """
    if params.model != "bslip":
        raise ValueError(
            f"model = {params.model!r}: the apex section is for the autonomous bslip; use "
            "the strobe or touchdown section for the clock-driven models"
        )
    bad = _clock_dependence(params)
    if bad:
        raise ValueError(
            "the bslip field reads the clock (" + "; ".join(bad) + "), so an apex section "
            "would need a phase coordinate; restore the preset's values"
        )
    rows = [("y", "m", S.Y, False), ("energy", "J", ENERGY, False),
            ("foot_l_rel", "m", S.L_ANCHOR, True), *_leg_slots(params, 1, SWING)]  # fmt: skip
    names, units, index, rel = _columns(rows)
    contacts = (STANCE, SWING)
    T = params.stride_time_s
    k_e = index.index(ENERGY)

    def time(n, z, p):
        return n * T  # the bslip field does not read the clock: any time will do

    def lift(z, p, x: float = 0.0):
        z = _check_shape(z, names)
        y = _slots_to_state(z, index, rel, x)
        e = float(z[k_e])
        y[S.VY] = 0.0
        pot = energy(p, y, contacts, 0.0)  # vx = 0 so far: potential + spring
        ke = e - pot
        if ke < 0.0:
            raise ValueError(
                f"energy = {e:.6g} J is below the potential energy {pot:.6g} J at y = "
                f"{y[S.Y]:.6g} m: no apex state"
            )
        y[S.VX] = math.sqrt(2.0 * ke / p.mass_kg)
        return time(0, z, p), y, _mode(*contacts)

    def guess(p) -> np.ndarray:
        """Symmetric apex at GEYER_ENERGY_J: foot under the mass, vx = GEYER_APEX_SPEED."""
        from scipy.optimize import brentq

        def miss(yy: float) -> float:
            y = np.zeros(N_STATE)
            y[S.Y], y[S.VX] = yy, GEYER_APEX_SPEED
            return energy(p, y, contacts) - GEYER_ENERGY_J

        # the upper root: between the static equilibrium L0 - m g / k (minimum of the
        # energy at fixed speed) and the rest length
        L0 = p.leg_length_m
        y_ap = brentq(miss, L0 - p.weight_N / p.k_ss_Npm, L0)
        z = np.zeros(len(names))
        z[names.index("y")] = y_ap
        z[k_e] = GEYER_ENERGY_J
        return z

    info = {"index": index, "relative": rel, "contacts": contacts,
            "phase0": params.clock_phase0, "period": T, "derived": ("vy", "vx")}  # fmt: skip
    return EventSection("apex", "apex", names, lift, project=_project(index, rel, contacts, "apex"),
                        units=units, scales=lambda p: _energy_scales(index, p), time=time,
                        conserved=("energy",), guard=_apex_guard, guess=guess,
                        max_time=lambda p: 4.0 * p.stride_time_s, mode=_mode(*contacts),
                        info=info)  # fmt: skip


SECTIONS = {"strobe": strobe, "touchdown": touchdown, "apex": apex}


# ---------------------------------------------------------------------------------------
# Starts and map hooks
# ---------------------------------------------------------------------------------------
def start(params):
    """Standing: both feet down under the mass, at rest (the default start of a run)."""
    cl, cr = initial_contacts(params.model)
    return 0.0, standing_state(params.vector()), _mode(cl, cr)


def starts(params) -> dict:
    """The starts of orbit searches, in order: standing (the documented start-up), then
    mid-stride (:func:`fowalk.model.hybrid.midstride_state`, without the start-up speed
    ramp, which is for standing starts; after the ramp both give one map)."""
    t0, y0, (cl, cr) = midstride_state(params)
    return {"standing": start(params), "midstride": (t0, y0, _mode(cl, cr), on_gait(params))}


def settle_periods(params) -> int:
    """First section crossing (clock periods from t = 0) after the desired-speed ramp."""
    t_ramp = params.startup_hold_s + params.startup_ramp_s
    return int(math.ceil(t_ramp / params.stride_time_s)) + 1


def mirror(y: np.ndarray) -> np.ndarray:
    """The state with the left and right legs' slots swapped (shape ``(N_STATE,)``).

    The two legs are identical and their clocks half a period apart, so the flow from
    ``(t + T/2, mirror(y))`` is the mirror of the flow from ``(t, y)``.
    """
    out = np.array(y, dtype=float, copy=True)
    k = S.R_ANCHOR - S.L_ANCHOR
    left = slice(S.L_ANCHOR, S.L_ANCHOR + k)
    right = slice(S.R_ANCHOR, S.R_ANCHOR + k)
    out[left], out[right] = y[right], y[left]
    return out


def mirror_mode(mode: int) -> int:
    """The contact pair ``(left, right)`` of ``mode`` swapped."""
    cl, cr = divmod(int(mode), _NC)
    return _mode(cr, cl)


def freeze(params, events) -> tuple:
    """Parameters with foot placement frozen at the orbit's own touchdown value.

    The placement law is evaluated at each touchdown of one period of the orbit
    (``events``, its event log); the frozen target is their mean (the two legs' values
    differ only by the orbit's asymmetry, returned in ``info``). The same touchdowns give
    the frozen values of the other readings of ``fp_frozen_reading`` (the step from the
    stance leg's anchor, the inter-leg angle), so each reading lands the orbit's feet where
    the law did. The orbit is unchanged: the massless swing leg only matters where it lands.
    """
    pv = params.vector()
    vals, steps, angles = {}, {}, {}
    for e in events:
        if e.name == "touchdown":
            k, y = "lr"[e.leg], e.y_before
            dx = float(_py.placement_target_of(e.t, y, pv, e.leg))
            a = float(y[slot(1 - e.leg, 0)])
            ld = float(_py.rest_length(e.t, pv, e.leg)[0])
            th = math.asin(min(max(dx / params.leg_length_m, -0.95), 0.95))
            vals[k] = dx
            steps[k] = float(y[S.X]) + ld * math.sin(th) - a
            angles[k] = th - math.atan2(a - float(y[S.X]), float(y[S.Y]))
    if not vals:
        raise RuntimeError("no touchdown in one period of the orbit: nothing to freeze")
    dx = float(np.mean(list(vals.values())))
    step = float(np.mean(list(steps.values())))
    angle = float(np.mean(list(angles.values())))
    info = {
        "touchdown_dx_m": vals,
        "frozen_dx_m": dx,
        "asymmetry_m": float(np.ptp(list(vals.values()))),
        "frozen_reading": params.fp_frozen_reading,
        "frozen_step_m": step,
        "frozen_interleg_rad": angle,
    }
    frozen = dataclasses.replace(params, fp_feedback=False, fp_frozen_dx_m=dx,
                                 fp_frozen_step_m=step, fp_frozen_interleg_rad=angle)  # fmt: skip
    return frozen, info


# ---------------------------------------------------------------------------------------
# Orbit monitors (continuation: grazing and admissibility along a branch)
# ---------------------------------------------------------------------------------------
_npb = build("numpy")
_PHASE_NAME = {FLAT: "flat", TOE: "pushoff", STANCE: "stance", SWING: "swing"}
_I_F_HEEL = STANCE_FIELDS.index("F_heel")
_I_F_TOE = STANCE_FIELDS.index("F_toe")


def _run_samples(result) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
    """``(t, y, contacts, events)`` of a kept run: a ``SimResult``'s samples (both sides of
    every event among them), or for an event-section return (a ``Trace``, no samples) its
    start, both sides of each event and its end."""
    events = tuple(result.events)
    if hasattr(result, "t"):
        t = np.asarray(result.t, dtype=float)
        c = np.asarray(result.contacts, dtype=int).reshape(len(t), -1)
        return t, np.asarray(result.y, dtype=float), c, events
    c0 = events[0].contacts_before if events else result.contacts1
    rows = [(result.t0, result.y0, c0)]
    for e in events:
        rows += [(e.t, e.y_before, e.contacts_before), (e.t, e.y_after, e.contacts_after)]
    rows.append((result.t1, result.y1, result.contacts1))
    t = np.array([r[0] for r in rows], dtype=float)
    y = np.array([np.asarray(r[1], dtype=float) for r in rows])
    return t, y, np.array([[int(x) for x in r[2]] for r in rows], dtype=int), events


def _intervals(t0: float, t1: float, label0, events, key, cyclic: bool) -> list[tuple]:
    """``(label, duration)`` of the maximal intervals of ``[t0, t1]`` on which
    ``key(contacts)`` is constant, the label changing at the events' ``contacts_after``.
    On one period of an orbit (``cyclic``) an interval through the run's ends is one (the
    orbit's phase across the section)."""
    marks = [(t0, label0)]
    for e in events:
        if t0 <= e.t <= t1:
            marks.append((float(e.t), key(e.contacts_after)))
    out: list[list] = []
    for (ta, lab), (tb, _) in zip(marks, [*marks[1:], (t1, None)], strict=True):
        if out and out[-1][0] == lab:
            out[-1][1] += tb - ta
        else:
            out.append([lab, tb - ta])
    if cyclic and len(out) > 1 and out[0][0] == out[-1][0]:
        out[0][1] += out.pop()[1]
    return [(lab, float(d)) for lab, d in out]


def _runs(mask: np.ndarray, cyclic: bool) -> list[np.ndarray]:
    """Index runs of consecutive True samples; ``cyclic``: the last sample is the first one
    again (one period of an orbit), so a run through the ends is one run (that sample once)."""
    idx = np.flatnonzero(mask[:-1] if cyclic else mask)
    if idx.size == 0:
        return []
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    n = len(mask) - 1
    if cyclic and len(runs) > 1 and runs[0][0] == 0 and runs[-1][-1] == n - 1:
        runs[0] = np.concatenate([runs.pop(), runs[0]])
    return runs


def _exits(mask: np.ndarray, run: np.ndarray, cyclic: bool) -> bool:
    """The contact interval ``run`` ends in another contact (through its guard), not at
    the end of a run that is not one period."""
    n = len(mask) - 1 if cyclic else len(mask)
    nxt = int(run[-1]) + 1
    if cyclic:
        nxt %= n
    elif nxt >= n:
        return False
    return not bool(mask[nxt])


def _before_exit(f: np.ndarray, exits: bool) -> np.ndarray:
    """The samples of one contact interval that the minimum of a guarded force reads: the
    whole interval, or, if the interval ends at its guard's zero (``exits``), up to the
    last maximum before that final descent (the descent to the zero is the guard doing
    its job, not a minimum of the force)."""
    if not exits:
        return f
    j = len(f) - 1
    while j > 0 and f[j - 1] >= f[j]:
        j -= 1
    return f[: j + 1]


def orbit_monitors(params, result) -> dict[str, tuple[str, float]]:
    """Grazing and admissibility monitors of one period of a gait.

    Parameters
    ----------
    params : WalkerParams
    result : SimResult or Trace
        A kept one-period run of the orbit: a stroboscopic stride (``SimResult``; its
        samples and both sides of its events) or an event-section return (``Trace``; the
        states at its events only).

    Returns
    -------
    dict
        ``name -> (type, value)``, value positive on the side the orbit is on (grazing) or
        where it is admissible (inadmissible). Legs are ``l``, ``r``; absent phases are
        absent keys.

        Grazing, durations (s) of the contact phases that occur in the period, from the
        event times (the shortest interval where a phase occurs more than once; the phase
        across the section counts once): ``flat_l_s`` (touchdown to heel-off),
        ``pushoff_l_s`` (heel-off to toe-off), ``stance_l_s`` (point foot), ``swing_l_s``,
        ``double_support_s`` (both legs on the ground), ``flight_s`` (both in the air).
        Zero where the phase vanishes.

        Grazing, guarded forces (body weights): ``min_heel_force_l_bw`` (heel in foot-flat),
        ``min_pushoff_force_l_bw`` (toe in push-off), ``min_foot_force_l_bw`` (vertical
        force of a point foot). Their guards (heel-off, toe-off, lift-off) end the phase
        where the force reaches zero, so the minimum is taken before the phase's final
        descent to that zero; it reaches zero where the force touches zero earlier in the
        phase (a grazing of the guard: the phase ends early, the orbit jumps) or at its
        start (the phase vanishes).

        Inadmissible: ``min_toe_force_l_bw``, the vertical toe force in foot-flat (body
        weights; negative: the toe pulls the ground, which no guard stops unless
        ``strict_contact``); ``min_clearance_l_m``, the swing ankle's height (m) before its
        final descent to touchdown (negative: the swing foot is below the ground; the
        touchdown guard fires on a downward crossing only after the arming delay, so a foot
        that starts its swing below the ground stays there unseen); ``no_flight_s``, the
        shortest double-support interval (s), or minus the longest flight interval if the
        period has one (a walking gait has no flight; the value passes zero continuously
        where double support gives way to flight).

    Notes
    -----
    The forces are :func:`fowalk.model.equations.stance_leg`'s heel and toe normal forces
    (the numbers of :func:`fowalk.sim.measures.derived_series`) on the run's own samples,
    so their minima are as fine as the run's sampling: a stroboscopic stride kept by the
    return map samples only its events and ends; a minimum inside a phase needs a
    sampled run (``sample_dt`` of a simulation), and is then the sampled minimum, which is
    continuous in the parameters (the sample times move with the orbit).
    """
    t, y, c, events = _run_samples(result)
    t0, t1 = float(t[0]), float(t[-1])
    periodic = tuple(c[0]) == tuple(c[-1])
    out: dict[str, tuple[str, float]] = {}
    for leg, side in enumerate("lr"):
        labels = _intervals(t0, t1, int(c[0, leg]), events, lambda cc, k=leg: int(cc[k]), periodic)
        for lab, d in labels:
            key = f"{_PHASE_NAME[Contact(lab)]}_{side}_s"
            out[key] = ("grazing", min(d, out[key][1]) if key in out else d)
    support = _intervals(t0, t1, int(np.sum(c[0] != SWING)), events,
                         lambda cc: sum(int(x) != SWING for x in cc), periodic)  # fmt: skip
    ds = [d for n, d in support if n == 2]
    fl = [d for n, d in support if n == 0]
    if ds:
        out["double_support_s"] = ("grazing", min(ds))
    if fl:
        out["flight_s"] = ("grazing", min(fl))
    out["no_flight_s"] = ("inadmissible", -max(fl) if fl else (min(ds) if ds else 0.0))
    pv = params.vector()
    mg = params.mass_kg * params.gravity_mps2
    for leg, side in enumerate("lr"):
        for contact in (FLAT, TOE, STANCE):
            mask = c[:, leg] == contact
            runs = _runs(mask, periodic)
            if not runs:
                continue
            # the forces of each sample with the other leg's contact of that sample
            r = np.full((len(STANCE_FIELDS), int(mask.sum())), np.nan)
            other = c[mask, 1 - leg]
            for o in np.unique(other):
                sub = other == o
                ro = _npb.stance_leg(t[mask][sub], y[mask][sub].T, pv, leg, int(contact), int(o))
                for i, v in enumerate(ro):
                    r[i, sub] = v
            pos = np.cumsum(mask) - 1  # sample index -> its index among the masked ones
            heel = np.asarray(r[_I_F_HEEL], dtype=float) / mg
            toe = np.asarray(r[_I_F_TOE], dtype=float) / mg
            exits = [_exits(mask, run, periodic) for run in runs]
            guarded = heel if contact == FLAT else toe
            low = min(float(np.min(_before_exit(guarded[pos[run]], ex)))
                      for run, ex in zip(runs, exits, strict=True))  # fmt: skip
            name = {FLAT: "heel", TOE: "pushoff", STANCE: "foot"}[contact]
            out[f"min_{name}_force_{side}_bw"] = ("grazing", low)
            if contact == FLAT:
                out[f"min_toe_force_{side}_bw"] = ("inadmissible", float(np.min(toe)))
        mask = c[:, leg] == SWING
        runs = _runs(mask, periodic)
        if runs:
            pos = np.cumsum(mask) - 1
            _, height = _npb.swing_ankle(t[mask], y[mask].T, pv, leg)
            height = np.asarray(height, dtype=float) * np.ones(int(mask.sum()))
            low = min(float(np.min(_before_exit(height[pos[run]], _exits(mask, run, periodic))))
                      for run in runs)  # fmt: skip
            out[f"min_clearance_{side}_m"] = ("inadmissible", low)
    return out
