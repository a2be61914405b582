"""The rimless wheel on a slope (McGeer 1990; Coleman, Chatterjee & Ruina 1997).

A point mass at the hub of ``n`` massless spokes of length ``l``, rolling down a slope of
angle ``gamma``. Conventions of Tedrake's *Underactuated Robotics* notes ("Simple Models of
Walking and Running", the rimless wheel) and Drake's ``examples/rimless_wheel``:

* ``theta`` is the stance spoke's angle from the vertical (positive when the hub is
  ahead of the foot, downhill); ``alpha = pi / n`` is half the angle between spokes.
* Stance is an inverted pendulum, the mass cancels: ``theta'' = (g / l) sin(theta)``.
* The next spoke hits the ground at ``theta = gamma + alpha`` (heel strike); the new stance
  spoke starts at ``theta = gamma - alpha``. Angular momentum about the new contact point is
  conserved through the inelastic impact: ``omega+ = cos(2 alpha) omega-``.

Energy over a step gives the closed-form step map on the post-impact speed (forward
rolling, ``omega > omega_1``)

    ``omega_{n+1} = cos(2 alpha) sqrt(omega_n^2 + 4 (g / l) sin(alpha) sin(gamma))``,

with fixed point ``omega* = cot(2 alpha) sqrt(4 (g / l) sin(alpha) sin(gamma))`` and
multiplier ``cos^2(2 alpha)`` (:func:`closed_form`); ``docs/validation.md`` compares them with
what the toolkit computes.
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
)

NAME = "rimless-wheel"


@dataclass(frozen=True)
class Params(ModelParams):
    """Parameters of the rimless wheel (defaults: Drake's ``rimless_wheel`` example)."""

    slope_rad: float = param(0.08, unit="rad", range=(0.0, 0.5), doc="slope angle gamma",
                             source="Drake examples/rimless_wheel default")  # fmt: skip
    n_spokes: int = param(8, unit="1", range=(3, 64), integer=True, doc="number of spokes",
                          source="Drake examples/rimless_wheel default")  # fmt: skip
    leg_length_m: float = param(1.0, unit="m", range=(0.0, 10.0), open_lo=True,
                                doc="spoke length l", source="Drake default")  # fmt: skip
    gravity_mps2: float = param(9.81, unit="m/s^2", range=(0.0, 100.0), open_lo=True,
                                doc="gravitational acceleration g")  # fmt: skip


P = param_index(Params)


class State(enum.IntEnum):
    """``THETA`` (rad) and ``OMEGA`` (rad/s) of the stance spoke; ``FOOT_S`` (m): distance
    of the stance foot along the slope (advances by the spoke spacing at each impact)."""

    THETA = 0
    OMEGA = 1
    FOOT_S = 2


class Mode(enum.IntEnum):
    """One mode: rolling on one spoke."""

    ROLL = 0


N_ERR = 2  # FOOT_S is constant between impacts
POSITION = int(State.FOOT_S)  # the forward position (m)


def half_angle(p):
    """``alpha = pi / n`` (rad)."""
    return math.pi / p[P.n_spokes]


def flow(t, y, p, mode):
    """Inverted pendulum about the stance foot."""
    g_l = p[P.gravity_mps2] / p[P.leg_length_m]
    return (y[State.OMEGA], g_l * sin(y[State.THETA]), 0.0 * y[State.OMEGA])


def heel_strike(t, y, p):
    """Positive until the next spoke touches the slope at ``theta = gamma + alpha``."""
    return p[P.slope_rad] + half_angle(p) - y[State.THETA]


def rolled_back(t, y, p):
    """Positive while the hub is ahead of the position it had just after the impact: the
    wheel rocking back onto its rear spoke ends the run (it does not walk)."""
    return y[State.THETA] - (p[P.slope_rad] - half_angle(p)) + 1e-9


def reset_impact(t, y, p):
    """Support moves to the next spoke: ``theta -> theta - 2 alpha``, ``omega -> cos(2 alpha)
    omega`` (angular momentum about the new contact point), the foot advances by the
    spacing ``2 l sin(alpha)``."""
    a = half_angle(p)
    return (
        y[State.THETA] - 2.0 * a,
        cos(2.0 * a) * y[State.OMEGA],
        y[State.FOOT_S] + 2.0 * p[P.leg_length_m] * sin(a),
    )


GUARDS = {
    Mode.ROLL: (
        Guard("heel_strike", heel_strike),
        Guard("rolled_back", rolled_back, kind="fell"),
    )
}
TRANSITIONS = {
    (Mode.ROLL, "heel_strike"): Transition(
        Mode.ROLL, reset_impact, slots=(State.THETA, State.OMEGA, State.FOOT_S)
    )
}


def _lift(z, params):
    """The state just after an impact with spoke speed ``z[0]`` (rad/s)."""
    a = math.pi / params.n_spokes
    return 0.0, np.array([params.slope_rad - a, float(z[0]), 0.0]), Mode.ROLL


SECTIONS = {
    "heel_strike": EventSection("heel_strike", "heel_strike", ("OMEGA",), _lift, units=("rad/s",))
}


def start(params):
    """Just after an impact, rolling 50 % faster than the speed that clears the top."""
    a = math.pi / params.n_spokes
    g_l = params.gravity_mps2 / params.leg_length_m
    w1 = math.sqrt(max(2.0 * g_l * (1.0 - math.cos(params.slope_rad - a)), 0.0))
    return _lift([1.5 * w1 + 0.1 * math.sqrt(g_l)], params)


def measures(result):
    """Step time (s), step length along the slope (m) and speed (m/s) of the last step."""
    t = result.event_times("heel_strike")
    if len(t) < 2:
        return {}
    step = 2.0 * result.params.leg_length_m * math.sin(math.pi / result.params.n_spokes)
    dt = float(t[-1] - t[-2])
    return {"step_time_s": dt, "step_length_m": step, "speed_mps": step / dt}


def closed_form(params) -> dict[str, float]:
    """The published closed forms: the rolling fixed point ``omega*`` (rad/s) just after
    impact, its multiplier ``cos^2(2 alpha)``, and the speed ``omega_1`` (rad/s) below
    which the wheel cannot vault over the stance foot (the fixed point walks only if
    ``omega* > omega_1``)."""
    a = math.pi / params.n_spokes
    g_l = params.gravity_mps2 / params.leg_length_m
    k = 4.0 * g_l * math.sin(a) * math.sin(params.slope_rad)
    return {
        "omega_star": math.sqrt(k) / math.tan(2.0 * a),
        "multiplier": math.cos(2.0 * a) ** 2,
        "omega_1": math.sqrt(max(2.0 * g_l * (1.0 - math.cos(params.slope_rad - a)), 0.0)),
    }
