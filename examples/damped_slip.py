"""A bipedal spring-mass walker with damped legs, walking down a shallow slope.

A complete small model written only from the model interface (:mod:`fowalk.model.interface`,
``docs/models.md``): run it with ``fowalk simulate --model examples/damped_slip.py``, find
its gait with ``fowalk orbit --model examples/damped_slip.py``.

The model is the bipedal SLIP walker of Geyer, Seyfarth & Blickhan (2006, Proc. R. Soc. B
273:2861) with a linear damper in each leg:

* a point mass ``m`` on two massless legs, each a spring of stiffness ``k`` and rest length
  ``L0`` in parallel with a damper ``c``; a stance leg pushes with the axial force
  ``F = k (L0 - l) - c dl/dt`` (``l`` its length);
* the swing leg is held at the fixed attack angle ``alpha0`` to the ground; its foot lands
  when it reaches the ground (``touchdown``), which it may only do once the mass has passed
  over the stance foot (``midstance``, which splits single support into two modes);
* a stance leg lifts off when its force reaches zero (``liftoff``): with damping that is
  before it regains its rest length, and the spring energy left in it is lost (logged as
  ``Event.released_J``); both legs on the ground is double support.

Why a slope: the dampers drain energy every step, so a periodic gait needs a power source.
A slope ``slope_rad`` is the simplest one: one parameter, no clock, the flow stays smooth
and autonomous, and gravity's work per step (``m g sin(gamma)`` times the step length)
balancing the dampers' loss selects one speed. The conservative SLIP has a family of gaits,
one per energy, hence a multiplier 1 along the family; here the gait is isolated, so its
fixed point is a clean Newton target and all its multipliers say something. The equations
are written in the slope's frame: ``x`` along the slope (downhill), ``y`` normal to it, and
gravity has components ``(g sin(gamma), -g cos(gamma))``.

The state stores, for each leg, the mass's position ahead of that leg's foot (``D_L``,
``D_R``) rather than the feet's positions: the map then needs no translation, and the
midstance event (``D = 0`` of the stance leg) is a coordinate crossing zero.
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
    """Mass position ``X`` along the slope and ``Y`` above it (m), its velocity ``VX``,
    ``VY`` (m/s), and the mass's position ahead of the left and right foot ``D_L``, ``D_R``
    (m; of a swing leg: not used until its touchdown sets it)."""

    X = 0
    Y = 1
    VX = 2
    VY = 3
    D_L = 4
    D_R = 5


class Mode(enum.IntEnum):
    """Double support, or single support on one leg with the mass behind or ahead of its
    foot (split at midstance, so that touchdown is watched only once the mass has passed
    over the stance foot: a swing foot that would scuff the ground behind the stance leg
    does not land)."""

    DOUBLE = 0
    LEFT_BEHIND = 1
    LEFT_AHEAD = 2
    RIGHT_BEHIND = 3
    RIGHT_AHEAD = 4


def decode(mode: int) -> tuple[int, int]:
    """The contact pair ``(left, right)`` of ``mode`` (1 stance, 0 swing)."""
    return (1, 1) if mode == Mode.DOUBLE else (1, 0) if mode <= Mode.LEFT_AHEAD else (0, 1)


def encode(parts) -> int:
    """The mode of the contact pair ``(left, right)`` (single support: before midstance)."""
    modes = {(1, 1): Mode.DOUBLE, (1, 0): Mode.LEFT_BEHIND, (0, 1): Mode.RIGHT_BEHIND}
    return int(modes[tuple(int(c) for c in parts)])  # KeyError for (0, 0): no flight mode


def _on(mode, leg):
    """1.0 if ``leg``'s foot is on the ground in ``mode`` (an integer), else 0.0."""
    return 1.0 if mode == 0 or (mode - 1) // 2 == leg else 0.0


N_ERR = 4  # X, Y, VX, VY; D_L and D_R follow from X
_D0 = int(State.D_L)  # D of leg 0 (left); of leg 1 (right) next to it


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


def flow(t, y, p, mode):
    """Gravity on the slope plus the force of each stance leg along it."""
    axl, ayl = _push(y, p, 0, _on(mode, 0))
    axr, ayr = _push(y, p, 1, _on(mode, 1))
    g = p[P.gravity_mps2]
    vx = y[State.VX]
    return (vx, y[State.VY], g * sin(p[P.slope_rad]) + axl + axr,
            -g * cos(p[P.slope_rad]) + ayl + ayr, vx, vx)  # fmt: skip


def touchdown(t, y, p, leg):
    """Height (m) of ``leg``'s swinging foot above the ground (held at the attack angle)."""
    return y[State.Y] - p[P.leg_length_m] * sin(p[P.attack_angle_rad])


def behind_foot(t, y, p, leg):
    """Positive while the mass is behind ``leg``'s (stance) foot: midstance at zero."""
    return -_d(y, leg)


def liftoff(t, y, p, leg):
    """A stance leg stays on the ground while it pushes (a foot cannot pull)."""
    return leg_force(t, y, p, leg)


def moving_forward(t, y, p):
    """The run ends (fell) once the mass stops moving forward: it cannot vault over the
    stance leg and would settle on it."""
    return y[State.VX]


def reset_touchdown(t, y, p, leg):
    """The new stance foot is where the swing foot touched: ``L0 cos(alpha0)`` ahead."""
    return (-p[P.leg_length_m] * cos(p[P.attack_angle_rad]),)


def _spring(y, p, leg):
    """Energy (J) in ``leg``'s spring if its foot is on the ground."""
    d = _d(y, leg)
    dl = p[P.leg_length_m] - sqrt(d * d + y[State.Y] * y[State.Y])
    return 0.5 * p[P.stiffness_Npm] * dl * dl


def stored_energy(t, y, p, mode):
    """Spring energy (J) of the stance legs: what a lift-off at nonzero compression drops."""
    return _on(mode, 0) * _spring(y, p, 0) + _on(mode, 1) * _spring(y, p, 1)


_STOPPED = Guard("stopped", moving_forward, kind="fell")


def _single(stance: int) -> dict:
    """Guards of single support on ``stance``: before and after midstance."""
    swing = 1 - stance
    # the stance leg unloading in single support would start a flight phase: a running
    # gait, which this walking model does not have
    unloaded = Guard("unloaded", liftoff, (stance,), stance, kind="nonphysical")
    behind, ahead = (Mode.LEFT_BEHIND, Mode.LEFT_AHEAD) if stance == 0 else (
        Mode.RIGHT_BEHIND, Mode.RIGHT_AHEAD)  # fmt: skip
    return {
        # midstance is an event of the body (leg -1: the mass passes over the stance
        # foot), so that a section at it fires at either leg's; chain: a lift-off with the
        # mass already ahead of the new stance foot passes midstance at once
        behind: (Guard("midstance", behind_foot, (stance,), chain=True), unloaded, _STOPPED),
        ahead: (Guard("touchdown", touchdown, (swing,), swing), unloaded, _STOPPED),
    }


GUARDS = {
    **_single(0),
    **_single(1),
    Mode.DOUBLE: (
        Guard("liftoff", liftoff, (0,), 0, chain=True),
        Guard("liftoff", liftoff, (1,), 1, chain=True),
        _STOPPED,
    ),
}
TRANSITIONS = {
    (Mode.LEFT_BEHIND, "midstance"): Transition(Mode.LEFT_AHEAD),
    (Mode.RIGHT_BEHIND, "midstance"): Transition(Mode.RIGHT_AHEAD),
    (Mode.LEFT_AHEAD, "touchdown"): Transition(Mode.DOUBLE, reset_touchdown, (State.D_R,)),
    (Mode.RIGHT_AHEAD, "touchdown"): Transition(Mode.DOUBLE, reset_touchdown, (State.D_L,)),
    (Mode.DOUBLE, ("liftoff", 0)): Transition(Mode.RIGHT_BEHIND),
    (Mode.DOUBLE, ("liftoff", 1)): Transition(Mode.LEFT_BEHIND),
}


def _lift(z, params):
    """The state just after a left midstance (mass over the left foot) with ``z = (Y, VX,
    VY)``; the right leg swings, its ``D_R`` is set at its touchdown."""
    y = np.array([0.0, float(z[0]), float(z[1]), float(z[2]), 0.0, 0.0])
    return 0.0, y, Mode.LEFT_AHEAD


_COORDS = ("Y", "VX", "VY")
SECTIONS = {
    # the step map: a left midstance to the next midstance, the right leg's; the model is
    # left-right symmetric, so one step maps the same coordinates
    "midstance": EventSection("midstance", "midstance", _COORDS, _lift),
    # the stride map: two steps, left midstance to left midstance (at a symmetric gait its
    # multipliers are the squares of the step map's)
    "stride": EventSection("stride", "midstance", _COORDS, _lift, count=2),
}
STRIDE_EVENT = "touchdown"
STRIDE_LEG = 0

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
    step (between the last two touchdowns)."""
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
