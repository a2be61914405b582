"""The compass-gait biped (Goswami, Thuilot & Espiau 1998).

A. Goswami, B. Thuilot and B. Espiau, "A study of the passive gait of a compass-like biped
robot: symmetry and chaos", *Int. J. Robot. Res.* 17(12):1282-1301 (1998); INRIA research
report RR-2996 (1996). Two rigid legs of length ``l = a + b``, each with a point mass ``m``
at ``a`` from its foot (``b`` from the hip), a point mass ``m_H`` at the hip, walking
passively down a slope of angle ``gamma``. Nominal values (Goswami et al.): ``m = 5`` kg,
``m_H = 10`` kg, ``a = b = 0.5`` m, slope 3 degrees; Drake's ``examples/compass_gait`` uses
the same masses and lengths with ``slope = 0.0525`` rad (3.008 degrees).

**State: Drake's convention.**
``q = (stance, swing)``: leg angles from the vertical, positive when the hip is downhill of
the leg's foot, so the walker walks towards ``+x`` and ``stance > 0`` means the hip is ahead
of the stance foot. This is the convention of Drake's ``compass_gait.cc`` and of Tedrake's
*Underactuated Robotics* notes, whose equations are the public code this module is checked
against; Goswami's angles are the mirror image (``theta_Goswami = -theta_Drake``, the vector
ordered ``(non-support, support)``), which flips the signs of the fixed point and leaves the
multipliers as they are.

**Swing dynamics.**
``M(q) q'' + C(q, q') q' = tau_g(q)`` with

    ``M = [[(m_H + m) l^2 + m a^2, -m l b cos(st - sw)], [-m l b cos(st - sw), m b^2]]``,
    ``C = [[0, -m l b sin(st - sw) sw'], [m l b sin(st - sw) st', 0]]``,
    ``tau_g = [(m_H l + m a + m l) g sin(st), -m b g sin(sw)]``,

solved for ``q''`` by the explicit 2x2 inverse (:func:`flow`).

**Heel strike.**
The swing foot is ``l (sin(st - gamma) - sin(sw - gamma))`` ahead of the stance foot along
the slope and ``l (cos(st - gamma) - cos(sw - gamma))`` above it, so it is on the slope where
``st + sw = 2 gamma`` (the legs symmetric about the slope normal) and where ``st = sw`` (the
legs together, mid-swing). The guard :func:`heel_strike` is Drake's collision witness ``2
gamma - st - sw``, positive just before the strike; like Drake, which takes ``max(2 gamma -
st - sw, sw - st)`` to ignore the mid-swing zero, the guard is armed
(:func:`swing_foot_ahead`) only while the swing foot is in the air in front of the stance
foot.

**Impact (Goswami et al.).**
Perfectly inelastic, instantaneous, the rear foot leaves the ground without impulse:
angular momentum is conserved about the impact point (whole biped) and about the hip (the
rear leg). With ``alpha`` half the inter-leg angle (``cos 2 alpha = cos(st - sw)``) and the
velocities in Goswami's order ``(non-support, support)``, ``Q+(alpha) q'+ = Q-(alpha) q'-``:

    ``Q- = [[-m a b, -m a b + (m_H l^2 + 2 m a l) cos 2alpha], [0, -m a b]]``,
    ``Q+ = [[m b (b - l cos 2alpha), m l (l - b cos 2alpha) + m a^2 + m_H l^2],
    [m b^2, -m b l cos 2alpha]]``,

and the legs swap: the new stance leg is the old swing leg. :func:`reset_heel_strike`
solves the 2x2 system explicitly; it equals Drake's projection of the velocities onto the
foot constraint to rounding (``docs/validation.md``).

Every state after a strike has ``st + sw = 2 gamma``, so the full-state step map has one
structural zero multiplier; section ``"heel_strike"`` drops ``SWING`` (the lift restores it)
and carries the three that matter.

**Steps.** On uneven ground every foothold is the slope raised (or lowered) by a height:
the field ``step_height_m`` is the vertical height of the next foothold above the stance
foot's, set per step by the engines (``GROUND``). A vertical rise ``h`` of a line of slope
``gamma`` moves it ``h cos(gamma)`` along the normal, so the swing foot lands where its
height above the stance foot's slope line, ``l (cos(st - gamma) - cos(sw - gamma))``, is ``h
cos(gamma)`` (:func:`heel_strike`). The impact law is the same on a step: the momentum
balances see the configuration only up to a rotation of the whole biped (an impulse does
not see gravity), so only through the angle between the legs, ``cos 2alpha = cos(st -
sw)``, whether or not the legs are symmetric about the normal; and the foot's advance along
the slope is already written for any configuration. A constant ``step_height_m`` is a
staircase, and the section lifts put the rear foot on the foothold below (:func:`lift`),
so that periodic gaits on a staircase are found as on the slope.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from fowalk.model.interface import (
    EventSection,
    GroundSlot,
    Guard,
    ModelParams,
    Transition,
    cos,
    param,
    param_index,
    sin,
    where,
)

NAME = "compass-gait"

_GOSWAMI = "Goswami, Thuilot & Espiau 1998 (nominal)"


@dataclass(frozen=True)
class Params(ModelParams):
    """Parameters of the compass gait (defaults: Goswami et al.'s nominal biped at 3
    degrees)."""

    slope_rad: float = param(math.radians(3.0), unit="rad", range=(0.0, 0.5),
                             doc="slope angle gamma (Drake's default: 0.0525)",
                             source=_GOSWAMI)  # fmt: skip
    leg_mass_kg: float = param(5.0, unit="kg", range=(0.0, 1000.0), open_lo=True,
                               doc="point mass m of each leg", source=_GOSWAMI)  # fmt: skip
    hip_mass_kg: float = param(10.0, unit="kg", range=(0.0, 1000.0),
                               doc="point mass m_H at the hip", source=_GOSWAMI)  # fmt: skip
    a_m: float = param(0.5, unit="m", range=(0.0, 10.0), open_lo=True,
                       doc="foot to leg mass, a", source=_GOSWAMI)  # fmt: skip
    b_m: float = param(0.5, unit="m", range=(0.0, 10.0), open_lo=True,
                       doc="leg mass to hip, b", source=_GOSWAMI)  # fmt: skip
    gravity_mps2: float = param(9.81, unit="m/s^2", range=(0.0, 100.0), open_lo=True,
                                doc="gravitational acceleration g",
                                source="Drake examples/compass_gait default")  # fmt: skip
    step_height_m: float = param(0.0, unit="m", range=(-0.5, 0.5),
                                 doc="height of the next foothold relative to the stance "
                                 "foot; set per step by the engine on uneven ground",
                                 source="0: flat ground")  # fmt: skip


P = param_index(Params)
PRESETS = {"compass-gait": Params()}


class State(enum.IntEnum):
    """``STANCE``, ``SWING`` (rad): leg angles from the vertical, positive with the hip
    downhill of the foot (Drake's convention); ``STANCE_DOT``, ``SWING_DOT`` (rad/s);
    ``FOOT_S`` (m): position of the stance foot along the slope (advances by the step length
    at each heel strike; not under error control)."""

    STANCE = 0
    SWING = 1
    STANCE_DOT = 2
    SWING_DOT = 3
    FOOT_S = 4


class Mode(enum.IntEnum):
    """One mode: single stance (the legs swap roles at each heel strike)."""

    STANCE = 0


N_ERR = 4  # FOOT_S is constant between heel strikes
POSITION = int(State.FOOT_S)  # the forward position (m)


def flow(t, y, p, mode):
    """``q'' = M^-1 (tau_g - C q')`` by the explicit 2x2 inverse."""
    m, mh, a, b = p[P.leg_mass_kg], p[P.hip_mass_kg], p[P.a_m], p[P.b_m]
    g = p[P.gravity_mps2]
    l = a + b  # noqa: E741 - the leg length, as in the papers
    st, sw = y[State.STANCE], y[State.SWING]
    vst, vsw = y[State.STANCE_DOT], y[State.SWING_DOT]
    s, c = sin(st - sw), cos(st - sw)
    m11 = (mh + m) * l * l + m * a * a
    m12 = -m * l * b * c
    m22 = m * b * b
    r1 = (mh * l + m * a + m * l) * g * sin(st) + m * l * b * s * vsw * vsw
    r2 = -m * b * g * sin(sw) - m * l * b * s * vst * vst
    det = m11 * m22 - m12 * m12
    return (
        vst,
        vsw,
        (m22 * r1 - m12 * r2) / det,
        (m11 * r2 - m12 * r1) / det,
        0.0 * vst,
    )


def swing_foot_height(t, y, p):
    """Height (m) of the swing foot above the next foothold, along the slope normal: ``l
    (cos(st - gamma) - cos(sw - gamma))`` above the stance foot's slope line, less ``h
    cos(gamma)`` for the next foothold ``h = step_height_m`` higher (module docstring)."""
    g = p[P.slope_rad]
    above = cos(y[State.STANCE] - g) - cos(y[State.SWING] - g)
    return (p[P.a_m] + p[P.b_m]) * above - p[P.step_height_m] * cos(g)


def heel_strike(t, y, p):
    """``2 gamma - st - sw`` (rad): zero where the swing foot is on the slope with the legs
    symmetric about its normal; positive in the late swing, negative at the strike.

    On a step (``step_height_m != 0``) the guard is :func:`swing_foot_height`. On the slope
    that is ``-2 l sin((st + sw) / 2 - gamma) sin((st - sw) / 2)``, whose late-swing zero
    (``st > sw``) is the zero of ``2 gamma - st - sw``, positive before it in both forms.
    """
    flat = 2.0 * p[P.slope_rad] - y[State.STANCE] - y[State.SWING]
    return where(p[P.step_height_m] == 0.0, flat, swing_foot_height(t, y, p))


def swing_foot_ahead(t, y, p):
    """1.0 while the swing foot is in the air in front of the stance foot (ahead of it
    along the slope and above the slope): the mid-swing zero of the guard, where the foot
    passes the stance foot at the slope, does not count."""
    g = p[P.slope_rad]
    st, sw = y[State.STANCE], y[State.SWING]
    ahead = sin(st - g) - sin(sw - g)
    # Above the next foothold (on a step: above the stance foot's slope line less the step).
    above = where(p[P.step_height_m] == 0.0, cos(st - g) - cos(sw - g), swing_foot_height(t, y, p))
    return where(ahead > 0.0, where(above > 0.0, 1.0, 0.0), 0.0)


def hip_height(t, y, p):
    """Height of the hip above the slope (m): zero when the biped lies on it."""
    return (p[P.a_m] + p[P.b_m]) * cos(y[State.STANCE] - p[P.slope_rad])


def reset_heel_strike(t, y, p):
    """Goswami et al.'s impact ``Q+ q'+ = Q- q'-`` with the leg swap (module docstring);
    the stance foot moves to the old swing foot, one step length further along the
    slope."""
    m, mh, a, b = p[P.leg_mass_kg], p[P.hip_mass_kg], p[P.a_m], p[P.b_m]
    l = a + b  # noqa: E741 - the leg length, as in the papers
    st, sw = y[State.STANCE], y[State.SWING]
    c2 = cos(st - sw)  # cos(2 alpha)
    # Goswami's order (non-support, support) = (swing, stance) before the strike.
    h1 = (
        -m * a * b * y[State.SWING_DOT]
        + (-m * a * b + (mh * l * l + 2.0 * m * a * l) * c2) * y[State.STANCE_DOT]
    )
    h2 = -m * a * b * y[State.STANCE_DOT]
    q11 = m * b * (b - l * c2)
    q12 = m * l * (l - b * c2) + m * a * a + mh * l * l
    q21 = m * b * b
    q22 = -m * b * l * c2
    det = q11 * q22 - q12 * q21
    ns = (q22 * h1 - q12 * h2) / det  # the new non-support (swing) leg
    sp = (q11 * h2 - q21 * h1) / det  # the new support (stance) leg
    return (sw, st, sp, ns, y[State.FOOT_S] + foot_advance(t, y, p))


def foot_advance(t, y, p):
    """Distance along the slope (m) from the stance foot to the swing foot, ``l (sin(st -
    gamma) - sin(sw - gamma))``: the foot's position projected on the slope, for any
    configuration (on a step too)."""
    g = p[P.slope_rad]
    return (p[P.a_m] + p[P.b_m]) * (sin(y[State.STANCE] - g) - sin(y[State.SWING] - g))


def foothold_x(t, y, p, leg):
    """Position along the slope (m) of the foot about to land (just before the strike)."""
    return y[State.FOOT_S] + foot_advance(t, y, p)


GUARDS = {
    Mode.STANCE: (
        Guard("heel_strike", heel_strike, armed=swing_foot_ahead),
        Guard("fell", hip_height, kind="fell"),
    )
}
TRANSITIONS = {
    (Mode.STANCE, "heel_strike"): Transition(
        Mode.STANCE,
        reset_heel_strike,
        slots=(State.STANCE, State.SWING, State.STANCE_DOT, State.SWING_DOT, State.FOOT_S),
    )
}

# Uneven ground: the engine sets the next foothold's height relative to the stance
# foothold's after each heel strike (docs/validation.md, "The passive walkers on steps").
GROUND = (GroundSlot("step_height_m", ("heel_strike",), relative=True),)
FOOTHOLDS = ("heel_strike",)


def lift(z, params):
    """The state just after a heel strike with ``(stance, stance_dot, swing_dot) = z``:
    ``swing = 2 gamma - stance`` (the strike's constraint).

    With ``step_height_m = h`` (a staircase, every foothold ``h`` above the last) the rear
    foot stands on a foothold ``h`` below: ``l (cos(st - gamma) - cos(sw - gamma)) = -h
    cos(gamma)`` (:func:`swing_foot_height`) with the rear leg's foot uphill, so ``sw =
    gamma + acos(cos(st - gamma) + h cos(gamma) / l)`` (``2 gamma - st`` for ``h = 0``).
    """
    st = float(z[0])
    g, h = params.slope_rad, params.step_height_m
    if h == 0.0:
        sw = 2.0 * g - st
    else:
        c = math.cos(st - g) + h * math.cos(g) / (params.a_m + params.b_m)
        sw = g + math.acos(min(max(c, -1.0), 1.0))
    y = np.array([st, sw, float(z[1]), float(z[2]), 0.0])
    return 0.0, y, Mode.STANCE


def _lift_full(z, params):
    """The state ``(stance, swing, stance_dot, swing_dot) = z``."""
    return 0.0, np.array([*(float(v) for v in z[:4]), 0.0]), Mode.STANCE


_REDUCED = ("STANCE", "STANCE_DOT", "SWING_DOT")
_UNITS = ("rad", "rad/s", "rad/s")
_UNITS_FULL = ("rad", "rad", "rad/s", "rad/s")
SECTIONS = {
    # The reduced step map: the three multipliers that matter.
    "heel_strike": EventSection("heel_strike", "heel_strike", _REDUCED, lift, units=_UNITS),
    # The full-state step map: the same three and a structural zero.
    "heel_strike_full": EventSection(
        "heel_strike_full",
        "heel_strike",
        ("STANCE", "SWING", "STANCE_DOT", "SWING_DOT"),
        _lift_full,
        units=_UNITS_FULL,
    ),  # fmt: skip
    # Two steps (a stride): the multipliers are the squares of the step map's.
    "stride": EventSection("stride", "heel_strike", _REDUCED, lift, count=2, units=_UNITS),
}

#: The period-one gait of the nominal biped at 3 degrees, g = 9.81 (Drake's convention),
#: on section ``"heel_strike"``: ``(stance, stance_dot, swing_dot)`` (rad, rad/s, rad/s).
GAIT_3DEG = (-0.2186688029, 1.0923835899, 0.3773739489)


def start(params: Params) -> tuple[float, np.ndarray, int]:
    """Just after a heel strike, 2 % off the 3-degree gait in ``stance_dot`` (velocities
    scaled by ``sqrt(g / 9.81)``); the angles follow the slope."""
    st, vst, vsw = GAIT_3DEG
    k = math.sqrt(params.gravity_mps2 / 9.81)
    st = st + (params.slope_rad - math.radians(3.0))
    return lift([st, 1.02 * k * vst, k * vsw], params)


def measures(result) -> dict[str, float]:
    """Step time (s), step length along the slope (m) and speed (m/s) of the last step."""
    ev = result.events_of("heel_strike")
    if len(ev) < 2:
        return {}
    dt = float(ev[-1].t - ev[-2].t)
    step = float(ev[-1].y_after[State.FOOT_S] - ev[-1].y_before[State.FOOT_S])
    return {"step_time_s": dt, "step_length_m": step, "speed_mps": step / dt}
