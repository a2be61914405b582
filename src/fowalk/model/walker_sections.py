"""Sections, start states and map hooks of the walker family (:mod:`fowalk.model.walker`).

The sections are declared as interface specs (:class:`fowalk.model.interface.StrobeSection`,
:class:`~fowalk.model.interface.EventSection`), built per parameter set by the factories of
:data:`SECTIONS`; :mod:`fowalk.maps.section` turns them into the generic ``Section``.

Section coordinates are complete and minimal: the cyclic forward position is removed
(anchors are stored relative to the mass), and every quantity the future depends on is
kept: the stance foot's position, the swing leg's time since lift-off and lift-off angle
(the swing trajectory and the touchdown arming read them), and, under the
touchdown-neutral ankle reading, the stance leg's touchdown angle. Slots the future does
not read (the stance leg's timer in foot-flat, the swing leg's old anchor) are left out.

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
from fowalk.model.equations import FLAT, N_STATE, STANCE, SWING, TOE, Contact, S, slot
from fowalk.model.hybrid import initial_contacts, midstride_state, standing_state
from fowalk.model.interface import EventSection, StrobeSection
from fowalk.model.params import on_gait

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
    spring = sum(float(_py.spring_energy(t, yl, pv, leg, int(c))) for leg, c in enumerate(contacts))
    return 0.5 * m * (yl[S.VX] ** 2 + yl[S.VY] ** 2) + m * g * yl[S.Y] + spring


# ---------------------------------------------------------------------------------------
# Stroboscopic section
# ---------------------------------------------------------------------------------------
def strobe(params, *, phase: float = 0.3) -> StrobeSection:
    """Stroboscopic section at left-leg clock ``phase`` (left stance, right swing)."""
    if params.model == "bslip":
        raise ValueError(
            "model = 'bslip' has no clock; a stroboscopic section needs a clock-driven model "
            "(ankle, point-foot)"
        )
    if not 0.0 < phase < 1.0:
        raise ValueError(f"phase = {phase} is out of range (0, 1)")
    stance = FLAT if params.model == "ankle" else STANCE
    names = ["y", "vx", "vy", "heel_l_rel" if stance == FLAT else "foot_l_rel", "tau_r", "angle0_r"]
    units = ["m", "m/s", "m/s", "m", "s", "rad"]
    index = [S.Y, S.VX, S.VY, S.L_ANCHOR, S.R_TAU, S.R_ANGLE0]
    rel = [False, False, False, True, False, False]
    if params.model == "ankle" and params.ankle_reading == "touchdown-neutral":
        names.append("angle0_l")
        units.append("rad")
        index.append(S.L_ANGLE0)
        rel.append(False)
    names, index, rel = tuple(names), tuple(int(i) for i in index), tuple(rel)
    T, phase0 = params.stride_time_s, params.clock_phase0
    mode = _mode(stance, SWING)

    def time(n, z, p):
        return ((phase - phase0) % 1.0 + n) * T

    def lift(z, p, x: float = 0.0):
        return time(0, z, p), _slots_to_state(_check_shape(z, names), index, rel, x), mode

    def project(t, y, p):
        y = np.asarray(y, dtype=float)
        z = y[list(index)].copy()
        z[list(rel)] -= y[S.X]
        return z

    info = {"index": index, "relative": rel, "contacts": (stance, SWING), "phase0": phase0}
    return StrobeSection("strobe", lambda p: p.stride_time_s, phase, names, lift,
                         project=project, units=tuple(units), time=time, mode=mode,
                         info=info)  # fmt: skip


# ---------------------------------------------------------------------------------------
# Event sections
# ---------------------------------------------------------------------------------------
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
        return out
    out.append((f"{anchor[contact]}_{side}_rel", "m", slot(leg, 0), True))
    if contact == TOE:
        out.append((f"tau_{side}", "s", slot(leg, 1), False))
    if contact == FLAT and params.ankle_reading == "touchdown-neutral":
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
    differ only by the orbit's asymmetry, returned in ``info``). The orbit is unchanged:
    the massless swing leg only matters where it lands.
    """
    pv = params.vector()
    vals = {}
    for e in events:
        if e.name == "touchdown":
            vals["lr"[e.leg]] = float(_py.placement_target(e.t, e.y_before, pv))
    if not vals:
        raise RuntimeError("no touchdown in one period of the orbit: nothing to freeze")
    dx = float(np.mean(list(vals.values())))
    info = {
        "touchdown_dx_m": vals,
        "frozen_dx_m": dx,
        "asymmetry_m": float(np.ptp(list(vals.values()))),
    }
    return dataclasses.replace(params, fp_feedback=False, fp_frozen_dx_m=dx), info
