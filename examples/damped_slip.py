"""A bipedal spring-mass walker with damped legs, walking down a shallow slope.

A complete small model written only from the model interface (:mod:`fowalk.model.interface`,
``docs/models.md``): run it with ``fowalk simulate --model examples/damped_slip.py``, find
its gait with ``fowalk orbit --model examples/damped_slip.py``.

The model is the bipedal SLIP walker of Geyer, Seyfarth & Blickhan (2006, Proc. R. Soc. B
273:2861) with a linear damper in each leg:

* a point mass ``m`` on two massless legs, each a spring of stiffness ``k`` and rest length
  ``L0`` in parallel with a damper ``c``; a leg on the ground pushes with the axial force
  ``F = k (L0 - l) - c dl/dt`` (``l`` its length);
* the swing leg is held at the fixed attack angle ``alpha0`` to the ground; its foot lands
  when it reaches the ground (``touchdown``), which it may only do once the mass has passed
  over the stance foot (``midstance``, which splits single support into two modes, so that
  a swing foot below the ground line behind the stance foot is not a landing);
* a leg on the ground lifts off when its force reaches zero (``liftoff``): with damping that
  is before it regains its rest length, and the spring energy left in it is lost (the
  ``stored_energy`` hook: logged as ``Event.released_J``); both legs on the ground is double
  support.

Why a slope: the dampers drain energy every step, so a periodic gait needs a power source.
A slope ``slope_rad`` is the simplest one: one parameter, no clock, the flow stays smooth
and autonomous, and gravity's work per step (``m g sin(gamma)`` times the step length)
balancing the dampers' loss selects one speed. The conservative SLIP has a family of gaits,
one per energy, hence a multiplier 1 along the family; here the gait is isolated, so its
fixed point is a clean Newton target and all its multipliers say something. The damping
(30 N s/m, a damping ratio of 1.4 % of the leg's mass-spring) and the slope (0.01 rad) are
this example's choice: small enough that the gait stays near the conservative SLIP's, and
at them it is stable and walks at 1.2 m/s.

Coordinates: the slope's frame (``x`` along the slope, downhill; ``y`` normal to it; gravity
``(g sin(gamma), -g cos(gamma))``). The legs are labelled by role, not by side, as in the
simplest walker: leg ``A`` is the stance leg (in double support: the trailing one), leg
``B`` the swing leg (in double support: the leading one); at the trailing leg's lift-off the
labels swap (a reset of both). The state stores the mass's position ahead of each foot
(``D_A``, ``D_B``) rather than the feet's positions. With both choices every step starts
from the same mode and the same kind of state: the return map from one midstance to the
next is a map of one step (``midstance`` section), and two of them make the stride
(``stride`` section, whose multipliers are the squares of the step map's).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from fowalk.model.interface import (
    EventSection,
    Guard,
    ModelParams,
    Transition,
    cos,
    param,
    param_index,
    sin,
    sqrt,
)

NAME = "damped-slip"

_GEYER = "Geyer, Seyfarth & Blickhan 2006 (bipedal SLIP walking)"
_HERE = "chosen for this example (docstring)"


@dataclass(frozen=True)
class Params(ModelParams):
    """Parameters of the damped bipedal SLIP walker (SI units; angles in rad)."""

    mass_kg: float = param(80.0, unit="kg", range=(0.0, 1e3), open_lo=True,
                           doc="point mass m", source=_GEYER)  # fmt: skip
    leg_length_m: float = param(1.0, unit="m", range=(0.0, 10.0), open_lo=True,
                                doc="rest leg length L0", source=_GEYER)  # fmt: skip
    stiffness_Npm: float = param(13969.0, unit="N/m", range=(0.0, 1e7), open_lo=True,
                                 doc="leg stiffness k (k L0 / (m g) = 17.8)",
                                 source=_GEYER)  # fmt: skip
    damping_Nspm: float = param(30.0, unit="N s/m", range=(0.0, 1e4),
                                doc="leg damping c", source=_HERE)  # fmt: skip
    attack_angle_rad: float = param(math.radians(69.0), unit="rad", range=(0.1, 1.5),
                                    doc="swing-leg angle to the ground alpha0 (69 deg)",
                                    source=_GEYER)  # fmt: skip
    slope_rad: float = param(0.01, unit="rad", range=(0.0, 0.2), doc="slope angle gamma",
                             source=_HERE)  # fmt: skip
    gravity_mps2: float = param(9.81, unit="m/s^2", range=(0.0, 100.0), open_lo=True,
                                doc="gravitational acceleration g")  # fmt: skip


P = param_index(Params)


class State(enum.IntEnum):
    """The mass's height ``Y`` above the slope (m) and velocity ``VX``, ``VY`` (m/s), its
    position ahead of the stance foot ``D_A`` and of the other foot ``D_B`` (m; of a swing
    leg: held at 0 until its touchdown sets it), and its position ``X`` along the slope (m;
    last: nothing reads it)."""

    Y = 0
    VX = 1
    VY = 2
    D_A = 3
    D_B = 4
    X = 5


class Mode(enum.IntEnum):
    """Single support with the mass behind or ahead of the stance foot, or double support."""

    BEHIND = 0
    AHEAD = 1
    DOUBLE = 2


POSITION = int(State.X)  # the forward position: orbits report their mean speed
#: The entries the field, guards and resets read (the sensitivity methods differentiate
#: these): all but ``X``, which drifts from step to step and so has no periodic value.
N_DYN = 5
_A, _B = 0, 1  # leg arguments: the stance (trailing) leg and the other one
_D0 = int(State.D_A)  # D of leg A; of leg B next to it


def _d(y, leg):
    """The mass's position ahead of ``leg``'s foot (m)."""
    return y[_D0 + leg]


def leg_force(t, y, p, leg):
    """Axial force (N) of ``leg`` if its foot is on the ground: spring plus damper."""
    d = _d(y, leg)
    length = sqrt(d * d + y[State.Y] * y[State.Y])
    rate = (d * y[State.VX] + y[State.Y] * y[State.VY]) / length
    return p[P.stiffness_Npm] * (p[P.leg_length_m] - length) - p[P.damping_Nspm] * rate


def _push(y, p, leg, on):
    """``on`` times the leg's force on the mass, per unit mass, as ``(ax, ay)``."""
    d = _d(y, leg)
    length = sqrt(d * d + y[State.Y] * y[State.Y])
    f = on * leg_force(0.0, y, p, leg) / (p[P.mass_kg] * length)
    return f * d, f * y[State.Y]


def _b_on(mode):
    """1.0 if leg B is on the ground in ``mode`` (an integer): double support."""
    return 1.0 if mode == 2 else 0.0


def flow(t, y, p, mode):
    """Gravity on the slope plus the force of each leg on the ground along it."""
    axa, aya = _push(y, p, _A, 1.0)
    axb, ayb = _push(y, p, _B, _b_on(mode))
    g = p[P.gravity_mps2]
    vx = y[State.VX]
    # a swinging leg has no foot: its D_B is held (at 0) until its touchdown sets it
    return (y[State.VY], g * sin(p[P.slope_rad]) + axa + axb,
            -g * cos(p[P.slope_rad]) + aya + ayb, vx, _b_on(mode) * vx, vx)  # fmt: skip


def touchdown(t, y, p):
    """Height (m) of the swinging foot above the ground (held at the attack angle)."""
    return y[State.Y] - p[P.leg_length_m] * sin(p[P.attack_angle_rad])


def behind_foot(t, y, p):
    """Positive while the mass is behind the stance foot: midstance at zero."""
    return -_d(y, _A)


def liftoff(t, y, p, leg):
    """A leg stays on the ground while it pushes (a foot cannot pull)."""
    return leg_force(t, y, p, leg)


def moving_forward(t, y, p):
    """The run ends (fell) once the mass stops moving forward: it cannot vault over the
    stance leg and would settle on it."""
    return y[State.VX]


def reset_touchdown(t, y, p):
    """The swing foot lands ``L0 cos(alpha0)`` ahead of the mass: the new ``D_B``."""
    return (-p[P.leg_length_m] * cos(p[P.attack_angle_rad]),)


def reset_swap(t, y, p):
    """The trailing leg A has lifted off: the leading leg B is the new stance leg A, and
    the new swing leg's ``D_B`` is held at 0 (so that the state at a section is the same
    at every step)."""
    return (y[State.D_B], 0.0 * y[State.D_A])


def _spring(y, p, leg):
    """Energy (J) in ``leg``'s spring if its foot is on the ground."""
    d = _d(y, leg)
    dl = p[P.leg_length_m] - sqrt(d * d + y[State.Y] * y[State.Y])
    return 0.5 * p[P.stiffness_Npm] * dl * dl


def stored_energy(t, y, p, mode):
    """Spring energy (J) of the legs on the ground: what a lift-off at nonzero compression
    drops."""
    return _spring(y, p, _A) + _b_on(mode) * _spring(y, p, _B)


# The legs have no fixed side, so every guard is the body's (leg -1) and is named by role.
_STOPPED = Guard("stopped", moving_forward, kind="fell")
# the stance leg unloading in single support would start a flight phase: a running gait,
# which this walking model does not have
_UNLOADED = Guard("unloaded", liftoff, (_A,), kind="nonphysical")
GUARDS = {
    # chain: a lift-off with the mass already ahead of the new stance foot passes midstance
    # at once
    Mode.BEHIND: (Guard("midstance", behind_foot, chain=True), _UNLOADED, _STOPPED),
    Mode.AHEAD: (Guard("touchdown", touchdown), _UNLOADED, _STOPPED),
    Mode.DOUBLE: (
        Guard("liftoff", liftoff, (_A,), chain=True),  # the trailing leg: the step goes on
        Guard("leading_liftoff", liftoff, (_B,), chain=True),  # the leading leg lets go
        _STOPPED,
    ),
}
TRANSITIONS = {
    (Mode.BEHIND, "midstance"): Transition(Mode.AHEAD),
    (Mode.AHEAD, "touchdown"): Transition(Mode.DOUBLE, reset_touchdown, (State.D_B,)),
    (Mode.DOUBLE, "liftoff"): Transition(Mode.BEHIND, reset_swap, (State.D_A, State.D_B), ()),
    (Mode.DOUBLE, "leading_liftoff"): Transition(Mode.AHEAD),
}


def _lift(z, params):
    """The state just after a midstance (mass over the stance foot) with ``z = (Y, VX,
    VY)``; the swing leg's ``D_B`` is 0 until its touchdown."""
    y = np.array([float(z[0]), float(z[1]), float(z[2]), 0.0, 0.0, 0.0])
    return 0.0, y, Mode.AHEAD


_COORDS = ("Y", "VX", "VY")
SECTIONS = {
    # the step map: one midstance to the next
    "midstance": EventSection("midstance", "midstance", _COORDS, _lift),
    # the stride map: two steps (at a symmetric gait its multipliers are the squares of the
    # step map's)
    "stride": EventSection("stride", "midstance", _COORDS, _lift, count=2),
}

#: The gait at the defaults (midstance, left leg): ``Y`` (m), ``VX`` (m/s), ``VY`` (m/s).
GAIT_GUESS = (0.9805, 1.148, 0.192)

PRESETS = {"damped-slip": Params()}


def start(params):
    """Midstance near the default gait, scaled to the leg length (Froude similarity)."""
    s = params.leg_length_m
    v = math.sqrt(params.gravity_mps2 * s / 9.81)
    y, vx, vy = GAIT_GUESS
    return _lift((y * s, vx * v, vy * v), params)


def measures(result):
    """Step time (s), step length (m), speed (m/s) and double-support fraction of the last
    step (between the last two touchdowns; the feet land ``L0 cos(alpha0)`` ahead of the
    mass, so the step length is the mass's advance)."""
    ev = [e for e in result.events if e.name == "touchdown"]
    if len(ev) < 2:
        return {}
    a, b = ev[-2], ev[-1]
    dt = float(b.t - a.t)
    step = float(b.y_after[State.X] - a.y_after[State.X])
    lifts = [e.t for e in result.events if e.name == "liftoff" and a.t <= e.t <= b.t]
    ds = (lifts[0] - a.t) / dt if lifts else float("nan")
    return {"step_time_s": dt, "step_length_m": step, "speed_mps": step / dt,
            "double_support_frac": float(ds)}  # fmt: skip
