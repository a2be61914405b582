"""The model equations, written once for every backend.

Every function here reads its math from the module-level names ``sin, cos, sqrt, atan2,
asin, floor, where, fmin, fmax`` and nothing else. :mod:`fowalk.model.backend` rebinds those
names to build the same functions for plain Python floats (the reference engine), numpy
arrays (vectorised post-processing), numba (the compiled engine) and CasADi symbols (orbit
solvers and sensitivities). Hence the rules for this file:

* no ``math.``/``np.`` calls, no ``if`` on a value (use ``where``); ``if`` on the integer
  contact state is fine, it is a constant for CasADi and a runtime int for numba;
* functions return floats or tuples of floats, never arrays;
* parameters come from the runtime vector ``p`` indexed by :class:`fowalk.model.params.P`.

Conventions (``docs/model.md`` derives them from the paper's Eqs. 2-4):
``theta`` is the leg angle from the vertical, positive when the ankle is ahead of the mass;
``u = (-sin theta, cos theta)`` points from the ankle to the mass and ``n = (-cos theta,
-sin theta)``; the leg pushes the mass with ``F u + (tau/L) n``; ``tau > 0`` is a
plantarflexor moment.
"""

from __future__ import annotations

import enum

# The math names, rebound by fowalk.model.backend (defaults: numpy, which also works on
# floats), as every model module takes them.
from fowalk.model.mathnames import asin, atan2, cos, floor, fmax, fmin, sin, sqrt, where  # noqa: F401
from fowalk.model.params import P


class S(enum.IntEnum):
    """Index of the hybrid state vector ``y``.

    ``X..VY`` are the point mass. Each leg has three slots held constant by the flow and
    set by the resets: ``ANCHOR`` (heel x in foot-flat, toe x in push-off, foot x for a
    point foot; in swing, under a sampled placement velocity, the forward velocity at
    lift-off), ``TAU`` (time since the leg's last contact transition, ``dTAU/dt = 1``),
    ``ANGLE0`` (leg angle at the last touchdown or lift-off). The trailing ``W_*`` and
    ``IMP_*`` entries are running integrals (energy ledger, ground impulse); they do not
    influence the dynamics.
    """

    X = 0
    Y = 1
    VX = 2
    VY = 3
    L_ANCHOR = 4
    L_TAU = 5
    L_ANGLE0 = 6
    R_ANCHOR = 7
    R_TAU = 8
    R_ANGLE0 = 9
    W_ACT = 10  # leg actuator work, int F * dLd/dt
    W_DAMP = 11  # damper dissipation, int b (dLd/dt - dL/dt)^2  (>= 0)
    W_KMOD = 12  # work of stiffness modulation, int 1/2 dk/dt (Ld - L)^2
    W_ANKLE = 13  # ankle work, int tau * dtheta_a/dt
    IMP_X = 14  # int GRF_x dt over both legs
    IMP_Y = 15  # int GRF_y dt over both legs


N_STATE = len(S)
N_PHYS = 10  # entries of S that the dynamics depend on
LEG_STRIDE = 3  # R_ANCHOR - L_ANCHOR


class Contact(enum.IntEnum):
    """Contact state of one leg."""

    SWING = 0
    FLAT = 1  # heel and toe on the ground (ankle model)
    TOE = 2  # toe only: push-off (ankle model)
    STANCE = 3  # point foot on the ground (point-foot model, bslip)


#: Tolerance (s, or fraction of a period) of the touchdown arming edges.
ARM_EPS = 1e-9

SWING = Contact.SWING
FLAT = Contact.FLAT
TOE = Contact.TOE
STANCE = Contact.STANCE


def slot(leg, k):
    """Index of per-leg slot ``k`` (0 anchor, 1 tau, 2 angle0) of ``leg`` (0 left, 1 right)."""
    return S.L_ANCHOR + LEG_STRIDE * leg + k


def ground_height(p, leg):
    """Height (m) of the foothold of ``leg`` (runtime slot ``GROUND_L``/``GROUND_R``, 0 on
    flat ground): the one it stands on, or in swing the one it will land on."""
    return p[P.GROUND_L + leg]


def clip(x, lo, hi):
    return fmin(fmax(x, lo), hi)


# -------------------------------------------------------------------------------------
# Clock-driven inputs
# -------------------------------------------------------------------------------------
def clock_phase(t, p, leg):
    """Leg clock phase in ``[0, 1)``; the right leg runs half a period behind the left."""
    s = t / p[P.T] + p[P.PHASE0] + 0.5 * leg
    return s - floor(s)


def stance_phase(t, p, leg):
    """Clock phase wrapped to ``[-0.25, 0.75)``: a touchdown just before the wrap is < 0."""
    s = t / p[P.T] + p[P.PHASE0] + 0.5 * leg + 0.25
    return s - floor(s) - 0.25


def poly5(u, p, i0):
    """``sum_k c_k u^k`` and its derivative, with ``c_k = p[i0 + k]`` (Horner)."""
    v = p[i0 + 5]
    d = 5.0 * p[i0 + 5]
    for k in range(4, 0, -1):
        v = v * u + p[i0 + k]
        d = d * u + k * p[i0 + k]
    v = v * u + p[i0]
    return v, d


def rest_length(t, p, leg):
    """Desired (rest) leg length ``L_d`` (m) and its rate (m/s), paper Eq. 1 and Fig. 3.

    ``L_d = L0`` for phases before ``RET_START``; then two quintic pieces stitched with
    continuous jerk retract the leg by ``A`` at ``RET_STITCH`` and return it to ``L0`` at
    phase 1 with zero slope and curvature (coefficients: :func:`params.retraction_coefficients`).
    """
    s = clock_phase(t, p, leg)
    s0 = p[P.RET_START]
    sm = p[P.RET_STITCH]
    h1 = sm - s0
    h2 = 1.0 - sm
    u1 = clip((s - s0) / h1, 0.0, 1.0)
    u2 = clip((s - sm) / h2, 0.0, 1.0)
    q1, dq1 = poly5(u1, p, P.RET1)
    q2, dq2 = poly5(u2, p, P.RET2)
    shape = where(s < s0, 0.0, where(s < sm, q1, q2))
    dshape = where(s < s0, 0.0, where(s < sm, dq1 / h1, dq2 / h2))  # per unit phase
    return p[P.L0] - p[P.A] * shape, -p[P.A] * dshape / p[P.T]


def profile3(s, s1, s2, v0, v1, v2):
    """Piecewise-linear profile on the stance phase and its slope (per unit phase).

    ``v0`` up to phase 0 (touchdown), linear to ``v1`` at ``s1``, linear to ``v2`` at
    ``s2``, then held: the "gradual" TD -> SS -> PO change of the paper's Table 1.
    """
    g1 = (v1 - v0) / s1
    g2 = (v2 - v1) / (s2 - s1)
    val = where(s <= 0.0, v0, where(s <= s1, v0 + g1 * s, where(s <= s2, v1 + g2 * (s - s1), v2)))
    slope = where(s <= 0.0, 0.0, where(s <= s1, g1, where(s <= s2, g2, 0.0)))
    return val, slope


def startup_blend(t, p):
    """Weight (1) of the start-up gain schedule.

    With ``WalkerParams.startup_profiles = "case2"`` the stance profiles and the placement
    gain ``k_v`` are Table 1 Case 2's (the start-up that walks from standing) until the
    desired-speed ramp ends, then the preset's own: ``w = 1`` before, 0 after; otherwise
    ``w = 0``. The switch time is a breakpoint of the integration, and the simulator books
    the jump of the stored spring energy there in the energy ledger; between breakpoints
    ``w`` is constant.
    """
    on = where(p[P.STARTUP_C2] > 0.5, 1.0, 0.0)
    return on * where(t < p[P.V_HOLD] + p[P.V_RAMP], 1.0, 0.0)


def blend(w, own, case2):
    """A gain under the start-up schedule: ``own + w (case2 - own)``."""
    return own + w * (case2 - own)


def leg_stiffness(t, p, leg):
    """Leg stiffness ``k`` (N/m), its time rate (N/m/s) and damping ``b = 2 zeta sqrt(k m)``
    of the clock-phase profiles (``stiffness_timing_blend = 0``).

    The stance profiles of ``k`` and ``zeta`` interpolate knot values blended by the
    start-up weight ``w`` (:func:`blend`). ``w`` is constant between breakpoints, so
    ``dk/dt = (dk/ds) / T``.
    """
    s = stance_phase(t, p, leg)
    w = startup_blend(t, p)
    s1, s2 = p[P.PH_SS], p[P.PH_PO]
    k, dk = profile3(
        s,
        s1,
        s2,
        blend(w, p[P.K_TD], p[P.C2_K_TD]),
        blend(w, p[P.K_SS], p[P.C2_K_SS]),
        blend(w, p[P.K_PO], p[P.C2_K_PO]),
    )
    z, _ = profile3(
        s,
        s1,
        s2,
        blend(w, p[P.Z_TD], p[P.C2_Z_TD]),
        blend(w, p[P.Z_SS], p[P.C2_Z_SS]),
        blend(w, p[P.Z_PO], p[P.C2_Z_PO]),
    )
    return k, dk / p[P.T], 2.0 * z * sqrt(k * p[P.M])


def ankle_stiffness(t, p, leg):
    """Foot-flat ankle stiffness (N m/rad) of the clock-phase profile: TD value, rising to
    SS by ``PH_SS``, then held."""
    s = stance_phase(t, p, leg)
    w = startup_blend(t, p)
    ka_td = blend(w, p[P.KA_TD], p[P.C2_KA_TD])
    ka_ss = blend(w, p[P.KA_SS], p[P.C2_KA_SS])
    ka, _ = profile3(s, p[P.PH_SS], p[P.PH_PO], ka_td, ka_ss, ka_ss)
    return ka


def fsm_weights(t, y, p, leg, contact, other):
    """One-hot weights ``(w_td, w_ss, w_po)`` of the leg's contact phase (the paper's
    finite-state machine) for own contact ``contact`` and the other leg's ``other``.

    Push-off values from own heel-off (``TOE``); stance values in single support (the
    other leg swinging); in double support the leading leg (the one that touched down
    last) has its touchdown values until the other leg lifts off, the trailing leg its
    stance values (a point foot, which has no heel-off: its push-off values). The leading
    leg is the other one's push-off partner (``other == TOE``), or, both feet down
    (``FLAT``/``STANCE``), the one in the first half of its stance phase (``sigma <
    0.25``; the legs' phases are half a period apart, and ``sigma = 0.25`` of one leg is
    the other's stance-phase wrap, a breakpoint of the integration). The weights are
    therefore constant within a mode between breakpoints and change at the events.
    """
    # The leading leg of a flat-flat double support is read off the clock rather than off
    # the legs' times since touchdown (TAU): a vector field that reads TAU has other
    # Jacobian sparsity, and CasADi's Jacobian, hence the default saltation multipliers,
    # would change in the last bits. On every gait whose double support lies within
    # |sigma| < 0.25 of the leading leg's touchdown both readings agree.
    zero = 0.0 * y[S.X]
    if contact == TOE:
        return zero, zero, zero + 1.0
    if other == SWING:
        return zero, zero + 1.0, zero
    if other == TOE:
        lead = zero + 1.0
    else:
        lead = where(stance_phase(t, p, leg) < 0.25, 1.0, 0.0) + zero
    if contact == STANCE:
        return lead, zero, 1.0 - lead
    return lead, 1.0 - lead, zero


def stance_stiffness(t, y, p, leg, contact, other):
    """Leg stiffness ``k`` (N/m), its rate (N/m/s) and damping ``b = 2 zeta sqrt(k m)``
    (N s/m) of a stance leg, as timed by ``stiffness_timing_blend`` ``c``: ``k`` and
    ``zeta`` are ``(1 - c)`` times the clock-phase profiles (:func:`leg_stiffness`) plus
    ``c`` times the contact-phase values (:func:`fsm_weights`). The contact-phase part is
    constant within a mode (its switches are at the events, where the reset books the jump
    of the stored energy), so only the clock part contributes to ``dk/dt``. ``c = 0`` gives
    the clock profiles and ``c = 1`` the contact-phase values bit for bit.
    """
    # The clock part is leg_stiffness's expression graph itself (the same nodes), so that
    # with c = 0 even the CasADi derivatives are the same numbers.
    s = stance_phase(t, p, leg)
    w = startup_blend(t, p)
    s1, s2 = p[P.PH_SS], p[P.PH_PO]
    k_td = blend(w, p[P.K_TD], p[P.C2_K_TD])
    k_ss = blend(w, p[P.K_SS], p[P.C2_K_SS])
    k_po = blend(w, p[P.K_PO], p[P.C2_K_PO])
    z_td = blend(w, p[P.Z_TD], p[P.C2_Z_TD])
    z_ss = blend(w, p[P.Z_SS], p[P.C2_Z_SS])
    z_po = blend(w, p[P.Z_PO], p[P.C2_Z_PO])
    k_clk, dk = profile3(s, s1, s2, k_td, k_ss, k_po)
    z_clk, _ = profile3(s, s1, s2, z_td, z_ss, z_po)
    a, b_, e = fsm_weights(t, y, p, leg, contact, other)
    c = p[P.TIMING_FSM]
    k = (1.0 - c) * k_clk + c * (a * k_td + b_ * k_ss + e * k_po)
    z = (1.0 - c) * z_clk + c * (a * z_td + b_ * z_ss + e * z_po)
    return k, (1.0 - c) * (dk / p[P.T]), 2.0 * z * sqrt(k * p[P.M])


def stance_ankle_stiffness(t, y, p, leg, contact, other):
    """Foot-flat ankle stiffness (N m/rad) as timed by ``stiffness_timing_blend`` ``c``:
    ``(1 - c)`` times the clock-phase profile (:func:`ankle_stiffness`) plus ``c`` times
    the contact-phase value (TD while loading, SS otherwise; :func:`fsm_weights`)."""
    ka_clk = ankle_stiffness(t, p, leg)
    w = startup_blend(t, p)
    a, _, _ = fsm_weights(t, y, p, leg, contact, other)
    ka_td = blend(w, p[P.KA_TD], p[P.C2_KA_TD])
    ka_ss = blend(w, p[P.KA_SS], p[P.C2_KA_SS])
    c = p[P.TIMING_FSM]
    return (1.0 - c) * ka_clk + c * (a * ka_td + (1.0 - a) * ka_ss)


def smoothstep5(u):
    """Quintic smoothstep ``10u^3 - 15u^4 + 6u^5`` on ``u`` clipped to [0, 1], and slope."""
    v = clip(u, 0.0, 1.0)
    return v * v * v * (10.0 + v * (-15.0 + 6.0 * v)), 30.0 * v * v * (1.0 - v) * (1.0 - v)


def pushoff_profile(u, kappa):
    """Push-off foot-angle shape on the normalised time ``u = tau / t_po`` and its slope
    ``d/du``: the quintic smoothstep of the time warp ``w = u + kappa u (1 - u)`` (``u``
    clipped to [0, 1]).

    ``w(0) = 0``, ``w(1) = 1`` and ``dw/du = 1 + kappa (1 - 2u) >= 0`` for ``|kappa| <= 1``:
    the foot rises monotonically from rest to its final angle in ``t_po`` whatever the shape;
    ``kappa > 0`` brings the rotation forward, ``kappa < 0`` delays it. With ``kappa = 0``
    the warp is ``u + 0 = u`` and its slope ``1 + 0 = 1`` exactly, so the result is
    :func:`smoothstep5` bit for bit.
    """
    v = clip(u, 0.0, 1.0)
    w = v + kappa * v * (1.0 - v)
    dw = 1.0 + kappa * (1.0 - 2.0 * v)
    s, ds = smoothstep5(w)
    return s, ds * dw


def foot_angle(tau, p):
    """Feedforward push-off foot angle (rad) and rate, ``tau`` s after heel-off (Fig. 5):
    ``theta_po`` times :func:`pushoff_profile` of ``tau / t_po``."""
    s, ds = pushoff_profile(tau / p[P.T_PO], p[P.PO_SHAPE])
    return p[P.TH_PO] * s, p[P.TH_PO] * ds / p[P.T_PO]


def desired_speed(t, p):
    """Desired forward speed (m/s): start-up value, held, then a linear ramp to target."""
    r = clip((t - p[P.V_HOLD]) / fmax(p[P.V_RAMP], 1e-12), 0.0, 1.0)
    return p[P.V_START] + (p[P.V_TARGET] - p[P.V_START]) * r


def placement_law(t, v, p):
    """Swing-heel target ahead of the mass for the forward velocity ``v`` (m/s),
    ``dX = kv v + ke (v - vd) + c`` (m), or the frozen value."""
    kv = blend(startup_blend(t, p), p[P.FP_KV], p[P.C2_FP_KV])
    law = kv * v + p[P.FP_KE] * (v - desired_speed(t, p)) + p[P.FP_C]
    return where(p[P.FP_ON] > 0.5, law, p[P.FP_FROZEN])


def placement_target(t, y, p):
    """Swing-heel target ahead of the mass (m) at the instantaneous forward velocity
    (:func:`placement_law`)."""
    return placement_law(t, y[S.VX], p)


def placement_speed(t, y, p, leg):
    """The forward velocity (m/s) the placement law reads for the swing leg ``leg``:
    ``(1 - w) v + w v_lo`` with ``w = FP_V_W`` and ``v_lo`` the velocity at that leg's
    lift-off, which :func:`reset_liftoff` keeps in the leg's anchor slot (a swing leg has
    no anchor). ``w = 0`` is the instantaneous velocity, ``w = 1`` the lift-off one."""
    w = p[P.FP_V_W]
    return (1.0 - w) * y[S.VX] + w * y[slot(leg, 0)]


def placement_target_of(t, y, p, leg):
    """Swing-heel target ahead of the mass (m) for the swing leg ``leg``: the law at
    :func:`placement_speed` (with ``FP_V_W = 0`` the same number as
    :func:`placement_target`)."""
    return placement_law(t, placement_speed(t, y, p, leg), p)


def swing_duration(t, y, p, leg):
    """Duration (s) of the swing-angle transfer: from lift-off to clock phase ``SW_END``."""
    s_lo = clock_phase(t - y[slot(leg, 1)], p, leg)
    d = p[P.SW_END] - s_lo
    d = d - floor(d + 0.5)  # wrap to [-0.5, 0.5): late lift-off means a short swing
    return fmax(d * p[P.T], p[P.SW_MIN])


def swing_target(t, y, p, leg):
    """Target angle (rad) of the swing leg ``leg``: ``asin(dX/L0)``, or a frozen reading.

    With feedback, and frozen under ``fp_frozen_reading = "com"`` (blend 0), ``dX`` is
    :func:`placement_target_of`. The stance-foot reading fixes the heel's landing point at
    ``FP_FROZEN_STEP`` ahead of the other leg's anchor ``a``: the swing ankle is at
    ``x + L_d sin(theta)``, so ``dX = L0 (a + step - x) / L_d`` lands it there exactly;
    the blend mixes the two ``dX``. The leg-angle reading fixes the angle between the legs:
    ``theta = atan2(a - x, y) + FP_FROZEN_INTERLEG`` (the other leg's angle from its anchor
    on the ground, heel in foot-flat, plus the frozen difference).
    """
    dx_law = placement_target_of(t, y, p, leg)
    a = y[slot(1 - leg, 0)]
    ld, _ = rest_length(t, p, leg)
    dx_step = p[P.L0] * (a + p[P.FP_FROZEN_STEP] - y[S.X]) / ld
    w = p[P.FP_FROZEN_W]
    dx = where(p[P.FP_ON] > 0.5, dx_law, (1.0 - w) * dx_law + w * dx_step)
    th = asin(clip(dx / p[P.L0], -0.95, 0.95))
    th_leg = atan2(a - y[S.X], y[S.Y] - ground_height(p, 1 - leg)) + p[P.FP_FROZEN_INTERLEG]
    return where(p[P.FP_ON] > 0.5, th, where(p[P.FP_FROZEN_ANGLE] > 0.5, th_leg, th))


def swing_angle(t, y, p, leg):
    """Swing leg angle (rad): quintic in time from the lift-off angle to :func:`swing_target`."""
    target = swing_target(t, y, p, leg)
    tau = y[slot(leg, 1)]
    s, _ = smoothstep5(tau / fmax(swing_duration(t, y, p, leg), 1e-9))
    s = where(p[P.SW_INSTANT] > 0.5, 1.0, s)
    th0 = y[slot(leg, 2)]
    return th0 + (target - th0) * s


def swing_ankle(t, y, p, leg):
    """Swing ankle position ``(x, height)`` (m): rest length along the swing angle."""
    ld, _ = rest_length(t, p, leg)
    th = swing_angle(t, y, p, leg)
    return y[S.X] + ld * sin(th), y[S.Y] - ld * cos(th)


# -------------------------------------------------------------------------------------
# Stance legs (paper Eqs. 1-4)
# -------------------------------------------------------------------------------------
def ankle_point(t, y, p, leg, contact):
    """Ankle position, velocity and the foot angle ``(ax, ay, vax, vay, th_f, dth_f)``.

    The foot stands on its foothold, at height :func:`ground_height` (``z + 0.0`` is ``z``
    exactly, so flat ground changes no number)."""
    anchor = y[slot(leg, 0)]
    z = ground_height(p, leg)
    if contact == TOE:
        # The toe is fixed at (anchor, z); the foot, rotated by th_f, puts the ankle at
        # toe + L_f (-cos th_f, sin th_f).
        thf, dthf = foot_angle(y[slot(leg, 1)], p)
        lf = p[P.LF]
        return (
            anchor - lf * cos(thf),
            lf * sin(thf) + z,
            lf * dthf * sin(thf),
            lf * dthf * cos(thf),
            thf,
            dthf,
        )
    # foot flat (ankle at the heel) or a point foot
    return anchor, 0.0 * anchor + z, 0.0 * anchor, 0.0 * anchor, 0.0 * anchor, 0.0 * anchor


def stance_leg(t, y, p, leg, contact, other=0):
    """Everything a stance leg does, as a tuple (see the ``STANCE_FIELDS`` names).

    ``contact`` is the leg's contact state and ``other`` the other leg's (default 0,
    ``SWING``); only the contact-phase stiffness timing reads it (:func:`stance_stiffness`),
    so with ``stiffness_timing_blend = 0`` it does not change any number.

    Returns ``(fx, fy, F, tau, L, dL, theta, dtheta, F_heel, F_toe, cop_x, theta_a,
    th_f, P_act, P_damp, P_kmod, P_ankle)``: the force on the mass (N), the axial force
    of Eq. 1 (N), the ankle moment (N m), leg length (m) and rate, leg angle (rad) and
    rate, heel and toe normal forces (N), centre of pressure x (m), ankle angle (rad),
    foot angle (rad), and the powers (W) the energy ledger integrates.
    """
    ax, ay, vax, vay, thf, dthf = ankle_point(t, y, p, leg, contact)
    dx = y[S.X] - ax
    dy = y[S.Y] - ay
    L = sqrt(dx * dx + dy * dy)
    ux = dx / L
    uy = dy / L
    # u = (-sin th, cos th) and n = (-cos th, -sin th)
    sth = -ux
    cth = uy
    # th = atan2(sth, cth), written with one asin: the same angle on every quadrant
    # (cth < 0: pi - asin, with the sign of sth), and in libm asin costs a third of
    # atan2, which was a fifth of the compiled engine's time (docs/performance.md). The
    # clip keeps a horizontal leg, where rounding can give |sth| = 1 + 1 ulp, in domain.
    a = asin(clip(sth, -1.0, 1.0))
    th = where(cth >= 0.0, a, where(sth >= 0.0, 3.141592653589793, -3.141592653589793) - a)
    rvx = y[S.VX] - vax
    rvy = y[S.VY] - vay
    dL = ux * rvx + uy * rvy
    dth = (-cth * rvx - sth * rvy) / L
    ld, dld = rest_length(t, p, leg)
    k, dk, b = stance_stiffness(t, y, p, leg, contact, other)
    F = k * (ld - L) + b * (dld - dL)  # Eq. 1
    lf = p[P.LF]
    if contact == FLAT:
        # Ankle as a spring against dorsiflexion; theta_a = pi/2 + theta, so the tex
        # comment's k_a (pi/2 - theta_a) is -k_a theta; the alternative reading measures
        # it from the touchdown angle stored in ANGLE0, and the blend b in between
        # (P.ANKLE_TD_NEUTRAL: the neutral angle b theta_td).
        ka = stance_ankle_stiffness(t, y, p, leg, contact, other)
        tau_bil = -ka * (th - p[P.ANKLE_TD_NEUTRAL] * y[slot(leg, 2)])
        # A toe that would pull (tau_bil < 0: F_t = tau/L_f < 0) lifts instead: the foot
        # turns about the heel, which is the ankle, so nothing else moves; the massless
        # foot then carries no moment, and the toe lands where tau_bil turns positive
        # (its height L_f sin(theta - theta_neutral) is zero there). TOE_UNI = u blends
        # the pulling side from the bilateral spring (u = 0: (1 - 0) tau_bil = tau_bil
        # exactly) to the unilateral one (u = 1).
        tau = where(tau_bil >= 0.0, tau_bil, (1.0 - p[P.TOE_UNI]) * tau_bil)
        f_toe = tau / lf  # Eq. 2, moment balance about the heel
        f_heel = F * cth - tau * (sth / L + 1.0 / lf)  # Eq. 2
        cop = ax + lf * f_toe / fmax(f_heel + f_toe, 1e-9) + 0.0 * f_heel
    elif contact == TOE:
        # Eq. 3: moment balance of the massless foot about the toe, and Eq. 4. cos and
        # sin of (th_f + theta) by the angle-sum formulas: the same numbers up to
        # rounding, and no trigonometry of theta, so a compiled caller that does not
        # read the theta field drops its evaluation.
        c = cos(thf) * cth - sin(thf) * sth
        s = sin(thf) * cth + cos(thf) * sth
        tau = F * lf * c / (1.0 + lf / L * s)
        f_heel = 0.0 * F
        f_toe = F * cth - tau * sth / L
        cop = y[slot(leg, 0)] + 0.0 * F
    else:
        tau = 0.0 * F
        f_heel = 0.0 * F
        f_toe = F * cth
        cop = ax + 0.0 * F
    fx = -F * sth - tau / L * cth
    fy = F * cth - tau / L * sth
    tha = 1.5707963267948966 + th + thf
    dtha = dth + dthf
    # Power bookkeeping. The force on the mass does F dL + tau dtheta_a of work per unit
    # time (leg length rate taken relative to the moving ankle; the massless foot passes
    # tau dth_f on, Eq. 3), and F dL = F dLd - k (Ld - L)(dLd - dL) - b (dLd - dL)^2.
    e = dld - dL
    p_act = F * dld
    p_damp = b * e * e
    p_kmod = 0.5 * dk * (ld - L) * (ld - L)
    p_ankle = tau * dtha
    return (
        fx,
        fy,
        F,
        tau,
        L,
        dL,
        th,
        dth,
        f_heel,
        f_toe,
        cop,
        tha,
        thf,
        p_act,
        p_damp,
        p_kmod,
        p_ankle,
    )


STANCE_FIELDS = (
    "fx",
    "fy",
    "F",
    "tau",
    "L",
    "dL",
    "theta",
    "dtheta",
    "F_heel",
    "F_toe",
    "cop_x",
    "theta_a",
    "theta_f",
    "P_act",
    "P_damp",
    "P_kmod",
    "P_ankle",
)


def spring_energy(t, y, p, leg, contact, other=0):
    """Elastic energy ``k (Ld - L)^2 / 2`` (J) stored in a stance leg (0 in swing)."""
    if contact == SWING:
        return 0.0 * y[S.X]
    r = stance_leg(t, y, p, leg, contact, other)
    ld, _ = rest_length(t, p, leg)
    k, _, _ = stance_stiffness(t, y, p, leg, contact, other)
    return 0.5 * k * (ld - r[4]) * (ld - r[4])


# -------------------------------------------------------------------------------------
# Vector field
# -------------------------------------------------------------------------------------
def rhs(t, y, p, cl, cr):
    """Time derivative of the state (tuple of ``N_STATE`` entries) with contacts ``cl, cr``."""
    fx = 0.0 * y[S.X]
    fy = 0.0 * y[S.X]
    pa = 0.0 * y[S.X]
    pd = 0.0 * y[S.X]
    pk = 0.0 * y[S.X]
    pn = 0.0 * y[S.X]
    for leg, c, o in ((0, cl, cr), (1, cr, cl)):
        if c != SWING:
            r = stance_leg(t, y, p, leg, c, o)
            fx = fx + r[0]
            fy = fy + r[1]
            pa = pa + r[13]
            pd = pd + r[14]
            pk = pk + r[15]
            pn = pn + r[16]
    m = p[P.M]
    zero = 0.0 * y[S.X]
    one = zero + 1.0
    return (
        y[S.VX],
        y[S.VY],
        fx / m,
        fy / m - p[P.G],
        zero,
        one,
        zero,
        zero,
        one,
        zero,
        pa,
        pd,
        pk,
        pn,
        fx,
        fy,
    )


# -------------------------------------------------------------------------------------
# Guards (event functions). Each is positive before its event; events fire on a
# crossing from positive to non-positive (solve_ivp's direction = -1). The contact-force
# guards take the other leg's contact (default SWING), which only the contact-phase
# stiffness timing reads.
# -------------------------------------------------------------------------------------
def touchdown(t, y, p, leg):
    """Swing ankle height (m) above the leg's next foothold: heel and toe touch down
    together when it reaches zero."""
    _, h = swing_ankle(t, y, p, leg)
    return h - ground_height(p, leg)


def foothold_x(t, y, p, leg):
    """x (m) where the swing foot of ``leg`` lands: its ankle (heel), as
    :func:`reset_touchdown` places the anchor."""
    x, _ = swing_ankle(t, y, p, leg)
    return x


def touchdown_armed(t, y, p, leg):
    """1.0 if the touchdown guard is armed: outside the blocked clock-phase window and
    ``ARM_DELAY`` after lift-off (so a foot that just left the ground cannot land again)."""
    # The arming edges are breakpoints of the integration; ARM_EPS (s or phase) makes the
    # state *at* an edge count as past it, whatever the last bit of rounding in the clock
    # phase or the integrated timer, so every engine sees the same arming there.
    s = clock_phase(t, p, leg)
    blocked = where(s >= p[P.ARM_B0] - ARM_EPS, where(s < p[P.ARM_B1] - ARM_EPS, 1.0, 0.0), 0.0)
    late = where(y[slot(leg, 1)] >= p[P.ARM_DELAY] - ARM_EPS, 1.0, 0.0)
    return late * (1.0 - blocked)


def heel_off(t, y, p, leg, other=0):
    """Heel normal force (N) of a flat foot, Eq. 2: the heel lifts when it crosses zero."""
    return stance_leg(t, y, p, leg, FLAT, other)[8]


def toe_off(t, y, p, leg, other=0):
    """Toe normal force (N) in push-off, Eq. 4: swing begins when it crosses zero."""
    return stance_leg(t, y, p, leg, TOE, other)[9]


def liftoff(t, y, p, leg, other=0):
    """Axial leg force (N) of a point foot: stance ends when it crosses zero."""
    return stance_leg(t, y, p, leg, STANCE, other)[2]


def toe_pull(t, y, p, leg, other=0):
    """Toe force plus tolerance (N) in foot-flat: negative means the toe pulls the ground."""
    return stance_leg(t, y, p, leg, FLAT, other)[9] + p[P.STRICT_TOL]


def mass_height(t, y, p):
    """Height above the fall floor (m)."""
    return y[S.Y] - p[P.FLOOR]


def overextension(t, y, p, leg, contact):
    """Margin (m) of a stance leg below the largest admissible length (the length does not
    depend on the stiffness, so the other leg's contact is immaterial)."""
    return p[P.LMAX] - stance_leg(t, y, p, leg, contact, SWING)[4]


# -------------------------------------------------------------------------------------
# Resets: new values of a leg's (ANCHOR, TAU, ANGLE0) slots at a transition.
# -------------------------------------------------------------------------------------
def reset_touchdown(t, y, p, leg):
    """Swing -> foot flat / point stance: the heel lands where the swing ankle is; the
    touchdown angle is kept (the touchdown-neutral ankle reading needs it)."""
    ax, _ = swing_ankle(t, y, p, leg)
    return ax, 0.0 * ax, swing_angle(t, y, p, leg)


def reset_heel_off(t, y, p, leg):
    """Foot flat -> toe: the anchor moves from the heel to the toe, ``L_f`` ahead; the
    foot angle starts at zero so the ankle does not move and Eq. 3 at ``th_f = 0`` equals
    the foot-flat torque at ``F_heel = 0`` (the moment is continuous)."""
    a = y[slot(leg, 0)] + p[P.LF]
    return a, 0.0 * a, y[slot(leg, 2)]


def reset_liftoff(t, y, p, leg, contact):
    """Toe or point stance -> swing: the swing angle starts from the lift-off leg angle.

    A swing leg has no anchor; under a sampled placement velocity (``FP_V_W > 0``) its
    anchor slot keeps the forward velocity at lift-off for :func:`placement_speed` (the
    touchdown reset sets the anchor anew). Otherwise the old anchor is kept, as it always
    was.
    """
    th = stance_leg(t, y, p, leg, contact, SWING)[6]  # the angle: stiffness immaterial
    return where(p[P.FP_V_W] > 0.0, y[S.VX], y[slot(leg, 0)]), 0.0 * th, th
