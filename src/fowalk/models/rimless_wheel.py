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

**Steps.** On uneven ground every foothold is the slope raised (or lowered) by a height: the
field ``step_height_m`` is the vertical height of the next foothold above the stance
foot's, and the engines set it per step (``GROUND``). The strike angle, the foot's advance
and the rolling-back angle follow from the geometry (:func:`heel_strike`); the impact law is
unchanged (it depends on the spoke spacing only). :func:`step_down` and :func:`step_map`
are the closed forms of a step: energy through the stance and the impact law.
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
    asin,
    cos,
    fmax,
    fmin,
    param,
    param_index,
    sin,
    where,
)
from fowalk.model.params import ParameterError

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
    step_height_m: float = param(0.0, unit="m", range=(-0.5, 0.5),
                                 doc="height of the next foothold relative to the stance "
                                 "foot; set per step by the engine on uneven ground",
                                 source="0: flat ground")  # fmt: skip

    def check(self) -> None:
        """The next spoke must reach the foothold: ``|h| cos(gamma) < 2 l sin(alpha)`` (the
        chord between neighbouring feet)."""
        reach = 2.0 * self.leg_length_m * math.sin(math.pi / self.n_spokes)
        lim = reach / math.cos(self.slope_rad)
        if not abs(self.step_height_m) < lim:
            raise ParameterError(
                f"step_height_m = {self.step_height_m!r} m is out of reach of the next "
                f"spoke; valid range ({-lim:.6g}, {lim:.6g}) m (2 l sin(pi / n) / cos(gamma) "
                f"with leg_length_m = {self.leg_length_m!r}, n_spokes = {self.n_spokes!r})"
            )


P = param_index(Params)


class State(enum.IntEnum):
    """``THETA`` (rad) and ``OMEGA`` (rad/s) of the stance spoke; ``FOOT_S`` (m): distance
    of the stance foot along the slope (its position projected on the slope; advances by
    the spoke spacing at each impact on flat ground)."""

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


def step_offset(p, dz):
    """``asin(dz cos(gamma) / (2 l sin(alpha)))`` (rad): how much earlier (``dz > 0``) the
    next spoke meets a foothold ``dz`` (m) above the stance foot's than it meets the slope.

    The foot of the spoke ahead (at ``theta - 2 alpha``) is the chord ``2 l sin(alpha)
    (cos(theta - alpha), -sin(theta - alpha))`` (forward, up) from the stance foot. The next
    foothold is the slope line through the stance foot raised by ``dz``, ``y = -x tan(gamma)
    + dz``; the foot is on it where ``2 l sin(alpha) sin(gamma + alpha - theta) = dz
    cos(gamma)``. The argument is clipped to [-1, 1] (:class:`Params` keeps the field inside
    the reach of the spoke; an engine writing a larger height gets the nearest reachable
    foothold rather than NaN).
    """
    x = dz * cos(p[P.slope_rad]) / (2.0 * p[P.leg_length_m] * sin(half_angle(p)))
    return asin(fmin(fmax(x, -1.0), 1.0))


def heel_strike(t, y, p):
    """Positive until the next spoke touches the next foothold: at ``theta = gamma +
    alpha`` on the slope, at ``gamma + alpha - step_offset(p, h)`` on a foothold ``h =
    step_height_m`` higher (:func:`step_offset`)."""
    h = p[P.step_height_m]
    flat = p[P.slope_rad] + half_angle(p) - y[State.THETA]
    return where(
        h == 0.0, flat, p[P.slope_rad] + half_angle(p) - step_offset(p, h) - y[State.THETA]
    )


def rolled_back(t, y, p):
    """Positive while the hub is ahead of the position it had just after the impact: the
    wheel rocking back onto its rear spoke ends the run (it does not walk).

    On the slope that position is ``theta = gamma - alpha``. After a step the rear spoke
    meets its foothold elsewhere (``gamma - alpha - step_offset(p, dz)`` for the step
    ``dz`` last landed, which the state does not keep), so the guard is made to hold while
    the wheel rolls forward (``omega > 0``: at least 1e-12, which changes nothing on the
    slope, where the guard is >= 1e-9 while rolling forward) and fires when the wheel,
    rolling back, passes ``gamma - alpha``, or at once if it stops short of it. A wheel
    that rolls back never walks on (energy brings it back to the rear foothold), so the
    outcome and the footholds taken are exact; on steps the time of the fall is where the
    wheel passes ``gamma - alpha``, not where the rear spoke lands.
    """
    flat = y[State.THETA] - (p[P.slope_rad] - half_angle(p)) + 1e-9
    return where(y[State.OMEGA] > 0.0, fmax(flat, 1e-12), flat)


def foot_advance(t, y, p):
    """Distance along the slope (m) from the stance foot to the foot of the spoke ahead.

    The chord of :func:`step_offset` projected on the slope direction ``(cos(gamma),
    -sin(gamma))``: ``2 l sin(alpha) cos(theta - alpha - gamma)``, which is ``2 l
    sin(alpha)`` at the strike on the slope (``theta = gamma + alpha``) and shorter on a
    step, up or down.
    """
    a = half_angle(p)
    chord = 2.0 * p[P.leg_length_m] * sin(a)
    return where(p[P.step_height_m] == 0.0, chord, chord * cos(y[State.THETA] - a - p[P.slope_rad]))


def reset_impact(t, y, p):
    """Support moves to the next spoke: ``theta -> theta - 2 alpha``, ``omega -> cos(2 alpha)
    omega`` (angular momentum about the new contact point), the foot advances by
    :func:`foot_advance` (the spacing ``2 l sin(alpha)`` on the slope).

    The impact law holds on a step as it is: angular momentum about a point is unchanged by
    a rotation of the whole configuration, so it depends on the angle ``2 alpha`` between
    the spokes and not on where on the stance arc the strike happens.
    """
    a = half_angle(p)
    return (
        y[State.THETA] - 2.0 * a,
        cos(2.0 * a) * y[State.OMEGA],
        y[State.FOOT_S] + foot_advance(t, y, p),
    )


def foothold_x(t, y, p, leg):
    """Position along the slope (m) of the foot about to land (just before the impact)."""
    return y[State.FOOT_S] + foot_advance(t, y, p)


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

# Uneven ground: the engine sets the next foothold's height relative to the stance
# foothold's after each heel strike (docs/validation.md, "The passive walkers on steps").
GROUND = (GroundSlot("step_height_m", ("heel_strike",), relative=True),)
FOOTHOLDS = ("heel_strike",)


def _lift(z, params):
    """The state just after an impact with spoke speed ``z[0]`` (rad/s): at ``theta =
    gamma - alpha`` on the slope; with ``step_height_m = h`` (a staircase, every foothold
    ``h`` above the last), ``gamma - alpha - asin(h cos(gamma) / (2 l sin(alpha)))``, the
    strike angle of :func:`step_offset` less ``2 alpha``."""
    a = math.pi / params.n_spokes
    th = params.slope_rad - a
    if params.step_height_m != 0.0:
        x = (
            params.step_height_m
            * math.cos(params.slope_rad)
            / (2.0 * params.leg_length_m * math.sin(a))
        )
        th -= math.asin(min(max(x, -1.0), 1.0))
    return 0.0, np.array([th, float(z[0]), 0.0]), Mode.ROLL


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
    ev = result.events_of("heel_strike")
    if len(ev) < 2:
        return {}
    step = 2.0 * result.params.leg_length_m * math.sin(math.pi / result.params.n_spokes)
    ground = getattr(result, "ground", None)
    if result.params.step_height_m != 0.0 or not (ground is None or ground.is_flat):
        # On steps the spokes land off the slope: the chord's projection.
        step = float(ev[-1].y_after[State.FOOT_S] - ev[-1].y_before[State.FOOT_S])
    dt = float(ev[-1].t - ev[-2].t)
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


def _stance_speed2(g_l, omega, theta_from, theta_to):
    """Squared spoke rate (rad^2/s^2) at ``theta_to`` of a stance passing ``theta_from``
    with rate ``omega``: the energy of the inverted pendulum, ``omega^2 / 2 + (g / l)
    cos(theta)`` per ``m l^2``, is constant."""
    return omega**2 + 2.0 * g_l * (np.cos(theta_from) - np.cos(theta_to))


def _strike_angle(params, a, dz):
    """The strike angle (rad) on a foothold ``dz`` (m) above the stance foot's
    (:func:`step_offset`)."""
    x = dz * math.cos(params.slope_rad) / (2.0 * params.leg_length_m * math.sin(a))
    return params.slope_rad + a - np.arcsin(np.clip(x, -1.0, 1.0))


def step_down(params: Params, omega, h):
    """Spoke rate just after the impact that ends one step onto a foothold ``h`` lower.

    The wheel starts just after an impact on the slope (``theta = gamma - alpha``) with
    spoke rate ``omega``; the next spoke lands on a foothold ``h`` (m) below the stance
    foot's, at ``theta_s = gamma + alpha + asin(h cos(gamma) / (2 l sin(alpha)))``
    (:func:`step_offset`). Energy through the stance gives the rate there, ``omega_s^2 =
    omega^2 + 2 (g / l) (cos(gamma - alpha) - cos(theta_s))``, and the impact
    ``cos(2 alpha) omega_s``. ``h = 0`` is the classic map (:func:`closed_form`).

    Parameters
    ----------
    params : Params
    omega : float or ndarray
        Spoke rate just after the impact (rad/s), > 0.
    h : float or ndarray
        Drop of the next foothold (m); negative for a step up. Broadcast with ``omega``.

    Returns
    -------
    float or ndarray
        The spoke rate just after the next impact (rad/s); NaN where the wheel does not
        vault over the stance foot (it rolls back).
    """
    a = math.pi / params.n_spokes
    g_l = params.gravity_mps2 / params.leg_length_m
    th0 = params.slope_rad - a
    th_s = _strike_angle(params, a, -np.asarray(h, dtype=float))
    w = np.asarray(omega, dtype=float)
    # The hub must pass over the top (theta = 0) when it lies ahead on the stance arc.
    top = _stance_speed2(g_l, w, th0, np.clip(0.0, th0, np.maximum(th0, th_s)))
    w2 = _stance_speed2(g_l, w, th0, th_s)
    out = np.where(
        (top > 0.0) & (w > 0.0), math.cos(2.0 * a) * np.sqrt(np.maximum(w2, 0.0)), np.nan
    )
    return out[()] if out.ndim == 0 else out


def step_map(params: Params, omega, dz):
    """The one-step map of the wheel on uneven ground, on a state a Markov chain can use.

    The state is the spoke rate ``omega`` (rad/s) the stance has as it passes the
    reference angle ``theta_0 = gamma - alpha`` (the angle after an impact on the slope;
    on flat ground it is the post-impact rate of :func:`closed_form`). A stance that began
    at another angle after a step has a rate there by energy (or, if it began past
    ``theta_0``, the rate it would have had), so this one number fixes the stance whatever
    the steps before, and the map is Markov in it. One step onto a foothold ``dz`` (m)
    above the stance foot's: the strike angle ``theta_s`` (:func:`step_offset`), the rate
    there by energy, the impact ``cos(2 alpha)``, the new stance's start ``theta_s - 2
    alpha``, and back to ``theta_0`` by energy.

    Parameters
    ----------
    params : Params
    omega : float or ndarray
        Spoke rate at ``theta_0`` (rad/s).
    dz : float or ndarray
        Height of the next foothold above the stance foot's (m); broadcast with ``omega``.

    Returns
    -------
    float or ndarray
        The next step's rate at ``theta_0`` (rad/s); NaN where the wheel stalls in this
        step before the top (``theta = 0``) and rolls back (the engines' ``"rolled_back"``
        fall); 0 where the step lands but the next stance cannot reach ``theta_0`` (it
        stalls in the next step, whose map gives NaN). A Markov chain counts a fall in the
        step whose map gives NaN, as the engines count footholds.

    Notes
    -----
    The stall test assumes each stance starts before the top and ends after it,
    ``theta_s - 2 alpha <= 0 <= theta_s``: true for steps ``|dz| cos(gamma) < 2 l sin(alpha)
    sin(alpha - gamma)`` (0.23 m at Drake's defaults) when ``gamma < alpha``; with ``gamma
    >= alpha`` the wheel cannot stall on small steps.
    """
    a = math.pi / params.n_spokes
    g_l = params.gravity_mps2 / params.leg_length_m
    th0 = params.slope_rad - a
    th_s = _strike_angle(params, a, np.asarray(dz, dtype=float))
    w = np.asarray(omega, dtype=float)
    top = _stance_speed2(g_l, w, th0, np.clip(0.0, th0, np.maximum(th0, th_s)))
    w_s = np.sqrt(np.maximum(_stance_speed2(g_l, w, th0, th_s), 0.0))
    w_next2 = _stance_speed2(g_l, math.cos(2.0 * a) * w_s, th_s - 2.0 * a, th0)
    # A next stance that cannot get back to theta_0 stalls (it starts behind theta_0 and
    # must pass it, or the top, to walk on): 0, which the next step maps to NaN.
    out = np.where((top > 0.0) & (w > 0.0), np.sqrt(np.maximum(w_next2, 0.0)), np.nan)
    return out[()] if out.ndim == 0 else out
