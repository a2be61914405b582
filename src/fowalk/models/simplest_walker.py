"""The simplest walking model (Garcia, Chatterjee, Ruina & Coleman 1998).

M. Garcia, A. Chatterjee, A. Ruina and M. Coleman, "The simplest walking model: stability,
complexity, and scaling", *J. Biomech. Eng.* 120(2):281-288 (1998). Two rigid massless legs
of length ``l`` joined at a hinged hip of point mass ``M``, with point feet of mass ``m``, in
the limit ``m / M -> 0``, walking passively down a slope of angle ``gamma``. Everything is
nondimensional: lengths in ``l``, time in ``sqrt(l / g)``, so ``gamma`` is the only
parameter.

**State and equations (the paper's variables).**
``theta`` is the stance leg's angle from the slope normal, ``phi`` the angle between the
legs (the swing leg is at ``theta - phi`` from the normal). Just after heel strike
``theta > 0`` (the hip is behind the new stance foot), ``theta_dot < 0`` and ``phi = 2
theta``. In the limit ``m / M -> 0`` the hip moves as an inverted pendulum and the swing leg
as a pendulum hanging from the accelerating hip:

    ``theta'' = sin(theta - gamma)``
    ``phi''   = sin(theta - gamma) + sin(phi) (theta'^2 - cos(theta - gamma))``.

**Heel strike, and which zero of phi - 2 theta counts.**
The swing foot is on the slope where ``phi - 2 theta = 0`` (the legs symmetric about the
normal) and where ``phi = 0`` (the legs together). Along a step ``phi - 2 theta`` starts at 0,
grows, falls through zero at mid-swing, near ``theta ~ phi ~ 0`` while the swing foot passes
the stance foot (the foot "scuffs" through the slope; the paper ignores this interference by
assumption), and rises through zero again at the heel strike that ends the step. The guard
:func:`heel_strike` is ``2 theta - phi``, positive just before the strike, so the strike is
its positive-to-negative crossing; it is *armed* (:func:`swing_foot_ahead`) only while the
swing foot is in the air in front of the stance foot: ahead of it along the slope
(``sin(theta - phi) - sin(theta) > 0``) and above the slope (``cos(theta) - cos(theta -
phi) > 0``). That excludes the start of the step (the guard is zero there) and the scuffing:
on the short-period gait the swing foot passes the stance foot while it dips below the slope
and rises in front of it only later, so "ahead" alone is not enough. With this rule a step of
the long-period gait at ``gamma = 0.009`` lasts 3.88 (a step ending at the scuffing zero
would last about 1.8). The engines re-evaluate the arming at every integration step, so
the guard is watched from the first step end at which the foot is in front.

**Impact.**
The new stance leg is the old swing leg; angular momentum is conserved about the new contact
point (whole walker) and about the hip (old stance leg, massless here). With ``theta-`` the
stance angle just before the strike:

    ``theta+ = -theta-``,  ``phi+ = -2 theta-``,
    ``theta_dot+ = cos(2 theta-) theta_dot-``,
    ``phi_dot+ = cos(2 theta-) (1 - cos(2 theta-)) theta_dot-``.

So every state after a strike has ``phi = 2 theta`` and ``phi_dot = (1 - cos 2 theta)
theta_dot``: the step map of the full state has two structural zero multipliers, and the
reduced map on ``(theta, theta_dot)`` (section ``"heel_strike"``) carries the two that
matter. The authors' MATLAB code writes the same map in ``theta_2 = pi - phi`` with a
foot-mass term ``1 + beta sin^2(2 theta)`` (``beta = m / M = 0`` here).

**Gaits.**
At ``gamma = 0.009`` there are two period-one gaits: the stable long-period gait ``(theta*,
theta_dot*) = (0.2003109005, -0.1998324730)``, step time 3.8824638, and the unstable
short-period gait ``(0.1939373698, -0.2038669274)``, step time 3.0961059. Both scale as
``theta* ~ C gamma^(1/3)`` for small slopes (``C`` about 0.971 and 0.944). :func:`gait_guess`
gives a starting point for either on any small slope: ``find_orbit(params,
section="heel_strike", z0=gait_guess(params, "short"))`` finds the short-period gait;
:func:`start` (the default start of a run) is near the long-period one. ``docs/validation.md``
compares all of this with the paper and the authors' code.

**Steps.** On uneven ground every foothold is the slope raised (or lowered) by a height:
the field ``step_height`` is the vertical height (``l``) of the next foothold above the
stance foot's, set per step by the engines (``GROUND``). A vertical rise ``h`` of a line of
slope ``gamma`` moves it ``h cos(gamma)`` along the normal, so the swing foot lands where its
height above the stance foot's slope line is ``h cos(gamma)`` (:func:`heel_strike`), and the
impact above holds with the angle between the legs ``phi-`` in place of ``2 theta-``
(:func:`reset_heel_strike`). ``step_height = 0`` uses the expressions above as they are.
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

NAME = "simplest-walker"


@dataclass(frozen=True)
class Params(ModelParams):
    """Parameters of the simplest walker (nondimensional: lengths in ``l``, time in
    ``sqrt(l / g)``)."""

    slope_rad: float = param(
        0.009, unit="rad", range=(0.0, 0.1), doc="slope angle gamma",
        source="Garcia et al. 1998, the slope of their published gaits",
    )  # fmt: skip
    step_height: float = param(
        0.0, unit="l", range=(-0.5, 0.5),
        doc="height of the next foothold relative to the stance foot (leg lengths); set "
        "per step by the engine on uneven ground",
        source="0: flat ground",
    )  # fmt: skip


P = param_index(Params)
PRESETS = {"simplest-walker": Params()}


class State(enum.IntEnum):
    """``THETA`` (rad): stance leg from the slope normal; ``THETA_DOT`` (rad per
    ``sqrt(l/g)``); ``PHI`` (rad): angle between the legs; ``PHI_DOT``; ``FOOT_S`` (``l``):
    position of the stance foot along the slope (advances by the step length at each heel
    strike; not under error control)."""

    THETA = 0
    THETA_DOT = 1
    PHI = 2
    PHI_DOT = 3
    FOOT_S = 4


class Mode(enum.IntEnum):
    """One mode: single stance (the legs swap roles at each heel strike)."""

    STANCE = 0


N_ERR = 4  # FOOT_S is constant between heel strikes
# The forward position (leg lengths): the speeds of orbits come out in ``sqrt(g l)``.
POSITION = int(State.FOOT_S)


def flow(t, y, p, mode):
    """Garcia et al.'s equations of motion in the limit ``m / M -> 0``."""
    g = p[P.slope_rad]
    th, thd, ph = y[State.THETA], y[State.THETA_DOT], y[State.PHI]
    thdd = sin(th - g)
    phdd = thdd + sin(ph) * (thd * thd - cos(th - g))
    return (thd, thdd, y[State.PHI_DOT], phdd, 0.0 * thd)


def swing_foot_height(t, y, p):
    """Height (``l``) of the swing foot above the next foothold, along the slope normal.

    The swing foot is ``cos(theta) - cos(theta - phi)`` above the stance foot's slope line
    (:func:`swing_foot_ahead`); the next foothold's line is the slope
    raised by ``h = step_height`` vertically, which is ``h cos(gamma)`` along the normal.
    """
    th, ph = y[State.THETA], y[State.PHI]
    return cos(th) - cos(th - ph) - p[P.step_height] * cos(p[P.slope_rad])


def heel_strike(t, y, p):
    """``2 theta - phi``: zero where the swing foot is on the slope with the legs symmetric
    about the normal; positive in the late swing, negative at the strike.

    On a step (``step_height != 0``) the guard is :func:`swing_foot_height`. On the slope
    that is ``-2 sin(theta - phi / 2) sin(phi / 2)``, whose late-swing zero (``phi < 0``) is
    the zero of ``2 theta - phi``, positive before it in both forms.
    """
    flat = 2.0 * y[State.THETA] - y[State.PHI]
    return where(p[P.step_height] == 0.0, flat, swing_foot_height(t, y, p))


def swing_foot_ahead(t, y, p):
    """1.0 while the swing foot is in the air in front of the stance foot.

    The swing foot is ``sin(theta - phi) - sin(theta)`` leg lengths ahead of the stance foot
    along the slope and ``cos(theta) - cos(theta - phi)`` above it. A heel strike is that
    foot reaching the slope from the air in front of the stance foot; the paper ignores the
    scuffing at mid-swing, where the foot passes the stance foot at the slope and (on the
    short-period gait) dips below it before it rises in front.
    """
    th, ph = y[State.THETA], y[State.PHI]
    ahead = sin(th - ph) - sin(th)
    # Above the next foothold (on a step: above the stance foot's slope line less the step).
    above = where(p[P.step_height] == 0.0, cos(th) - cos(th - ph), swing_foot_height(t, y, p))
    return where(ahead > 0.0, where(above > 0.0, 1.0, 0.0), 0.0)


def hip_height(t, y, p):
    """Height of the hip above the slope (``l``): zero when the walker lies on it."""
    return cos(y[State.THETA])


def reset_heel_strike(t, y, p):
    """The impact with the leg swap (module docstring); the stance foot moves to the old
    swing foot, ``-2 sin(theta-)`` further along the slope.

    On a step the legs are not symmetric about the normal at the strike, and the general
    form is used: the new stance leg is the old swing leg, ``theta+ = theta- - phi-`` from
    the normal (the footholds' lines are parallel, so the normal is the same), the angle
    between the legs changes sign, ``phi+ = -phi-``, and the foot advances by ``sin(theta-
    - phi-) - sin(theta-)`` (the swing foot's distance ahead along the slope). The
    velocities follow from the same two momentum balances, which see the configuration only
    up to a rotation of the whole walker (an impulse does not see gravity), so only through
    the angle between the legs: ``cos(2 theta-)`` becomes ``cos(phi-)``. On the slope
    ``phi- = 2 theta-`` and the two forms agree.
    """
    th, thd, ph = y[State.THETA], y[State.THETA_DOT], y[State.PHI]
    flat = p[P.step_height] == 0.0
    c = where(flat, cos(2.0 * th), cos(ph))
    return (
        where(flat, -th, th - ph),
        c * thd,
        where(flat, -2.0 * th, -ph),
        c * (1.0 - c) * thd,
        y[State.FOOT_S] + where(flat, -2.0 * sin(th), sin(th - ph) - sin(th)),
    )


def foothold_x(t, y, p, leg):
    """Position along the slope (``l``) of the foot about to land (just before the
    strike)."""
    th, ph = y[State.THETA], y[State.PHI]
    return y[State.FOOT_S] + sin(th - ph) - sin(th)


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
        slots=(State.THETA, State.THETA_DOT, State.PHI, State.PHI_DOT, State.FOOT_S),
    )
}

# Uneven ground: the engine sets the next foothold's height relative to the stance
# foothold's after each heel strike (docs/validation.md, "The passive walkers on steps").
GROUND = (GroundSlot("step_height", ("heel_strike",), relative=True),)
FOOTHOLDS = ("heel_strike",)


def lift(z, params):
    """The state just after a heel strike with ``(theta, theta_dot) = z``: ``phi = 2
    theta`` and ``phi_dot = (1 - cos 2 theta) theta_dot`` follow from the impact.

    With ``step_height = h`` (a staircase, every foothold ``h`` above the last) the rear
    foot stands on a foothold ``h`` below: ``cos(theta) - cos(theta - phi) = -h cos(gamma)``
    (:func:`swing_foot_height`) with the rear leg behind the normal, so ``phi = theta +
    acos(cos(theta) + h cos(gamma))`` (``2 theta`` for ``h = 0``), and ``phi_dot = (1 -
    cos(phi)) theta_dot`` (:func:`reset_heel_strike`).
    """
    th, thd = float(z[0]), float(z[1])
    h = params.step_height
    if h == 0.0:
        y = np.array([th, thd, 2.0 * th, (1.0 - math.cos(2.0 * th)) * thd, 0.0])
    else:
        ph = th + math.acos(min(max(math.cos(th) + h * math.cos(params.slope_rad), -1.0), 1.0))
        y = np.array([th, thd, ph, (1.0 - math.cos(ph)) * thd, 0.0])
    return 0.0, y, Mode.STANCE


def _lift_full(z, params):
    """The state ``(theta, theta_dot, phi, phi_dot) = z`` (any, on the impact surface or
    not)."""
    return 0.0, np.array([*(float(v) for v in z[:4]), 0.0]), Mode.STANCE


_REDUCED = ("THETA", "THETA_DOT")
_UNITS = ("rad", "rad/sqrt(l/g)")
_UNITS_FULL = ("rad", "rad/sqrt(l/g)", "rad", "rad/sqrt(l/g)")
SECTIONS = {
    # The reduced step map: the two multipliers that matter.
    "heel_strike": EventSection("heel_strike", "heel_strike", _REDUCED, lift, units=_UNITS),
    # The full-state step map: the same two and two structural zeros.
    "heel_strike_full": EventSection(
        "heel_strike_full",
        "heel_strike",
        ("THETA", "THETA_DOT", "PHI", "PHI_DOT"),
        _lift_full,
        units=_UNITS_FULL,
    ),
    # Two steps (a stride): the multipliers are the squares of the step map's.
    "stride": EventSection("stride", "heel_strike", _REDUCED, lift, count=2, units=_UNITS),
}

#: Small-slope fits of the two period-one gaits, ``theta* = c0 gamma^(1/3) (1 + c1
#: gamma^(2/3))`` and ``theta_dot* / theta* = r0 + r1 gamma^(2/3)``, from the gaits computed
#: at gamma = 1e-5 ... 0.009 (``docs/validation.md``); used only as starting guesses.
_FITS = {
    "long": (0.97095, -0.1896, -1.0452, 1.0997),
    "short": (0.94399, -0.2844, -1.0903, 0.9050),
}


def gait_guess(params: Params, gait: str = "long") -> np.ndarray:
    """A starting guess ``(theta, theta_dot)``, shape (2,), on section ``"heel_strike"``
    for the ``"long"`` (stable) or ``"short"`` (unstable) period-one gait of
    ``params.slope_rad``, from the small-slope scaling ``theta* ~ gamma^(1/3)``.

    Raises
    ------
    ValueError
        If ``gait`` is not ``"long"`` or ``"short"``.
    """
    if gait not in _FITS:
        raise ValueError(f"gait = {gait!r} is not valid; choose one of: {', '.join(_FITS)}")
    c0, c1, r0, r1 = _FITS[gait]
    g23 = params.slope_rad ** (2.0 / 3.0)
    th = c0 * params.slope_rad ** (1.0 / 3.0) * (1.0 + c1 * g23)
    return np.array([th, (r0 + r1 * g23) * th])


def start(params: Params) -> tuple[float, np.ndarray, int]:
    """Just after a heel strike, 2 % off the long-period gait in ``theta_dot`` (inside its
    basin on the slopes where it is stable)."""
    z = gait_guess(params, "long")
    return lift([z[0], 1.02 * z[1]], params)


def measures(result) -> dict[str, float]:
    """Nondimensional measures of the last step: ``step_time`` (``sqrt(l/g)``),
    ``step_length`` (``l``, ``2 sin|theta-|`` at the strike on the slope, the foot's
    advance along it on steps) and ``speed`` (``sqrt(g l)``)."""
    ev = result.events_of("heel_strike")
    if len(ev) < 2:
        return {}
    dt = float(ev[-1].t - ev[-2].t)
    step = 2.0 * abs(math.sin(float(ev[-1].y_before[State.THETA])))
    ground = getattr(result, "ground", None)
    if result.params.step_height != 0.0 or not (ground is None or ground.is_flat):
        # On steps the legs are not symmetric at the strike: the foot's advance.
        step = float(ev[-1].y_after[State.FOOT_S] - ev[-1].y_before[State.FOOT_S])
    return {"step_time": dt, "step_length": step, "speed": step / dt}
