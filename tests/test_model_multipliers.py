"""The sensitivity methods on models other than the walker.

A ball bouncing on a vibrating table, written below as a model module, has a saltation
matrix in closed form; the rimless wheel (:mod:`fowalk.models.rimless_wheel`) has a
closed-form fixed point and multiplier.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from fowalk.model.registry import get_model
from fowalk.stability.saltation import SaltationUndefined, saltation_matrix

# A ball of height h and velocity v over a table at a sin(w t) (one mode, FLY); it hits
# the table when h - a sin(w t) reaches zero and leaves it with the relative velocity
# reversed and scaled by the restitution e: v+ = (1 + e) a w cos(w t) - e v-.
BALL = textwrap.dedent(
    """
    import enum
    from dataclasses import dataclass

    import numpy as np

    from fowalk.model.interface import (EventSection, Guard, ModelParams, Transition, cos,
                                        param, param_index, sin)

    NAME = "vibrating-table-ball"


    @dataclass(frozen=True)
    class Params(ModelParams):
        g: float = param(9.81, unit="m/s^2", range=(0.0, 100.0), doc="gravity")
        e: float = param(0.8, unit="1", range=(0.0, 1.0), doc="restitution")
        a: float = param(0.05, unit="m", range=(0.0, 1.0), doc="table amplitude")
        w: float = param(7.0, unit="rad/s", range=(0.0, 100.0), doc="table frequency")


    P = param_index(Params)


    class State(enum.IntEnum):
        H = 0
        V = 1


    class Mode(enum.IntEnum):
        FLY = 0


    def flow(t, y, p, mode):
        return (y[State.V], -p[P.g] + 0.0 * y[State.V])


    def table(t, p):
        return p[P.a] * sin(p[P.w] * t)


    def impact(t, y, p):
        return y[State.H] - table(t, p)


    def bounce(t, y, p):
        vt = p[P.a] * p[P.w] * cos(p[P.w] * t)
        return ((1.0 + p[P.e]) * vt - p[P.e] * y[State.V],)


    GUARDS = {Mode.FLY: (Guard("impact", impact),)}
    TRANSITIONS = {(Mode.FLY, "impact"): Transition(Mode.FLY, bounce, slots=(State.V,))}


    def _lift(z, params):
        return 0.0, np.array([0.0, float(z[0])]), Mode.FLY


    SECTIONS = {"impact": EventSection("impact", "impact", ("V",), _lift)}


    def start(params):
        return _lift([3.0], params)
    """
)


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    path = tmp_path_factory.mktemp("models") / "ball.py"
    path.write_text(BALL)
    return get_model(path)  # registered: model_of(params) finds it


def _closed_form(t, v_minus, p):
    """Xi of the vibrating-table bounce. With g = h - a sin(w t), R = (h, (1 + e) a w
    cos(w t) - e v): g_y = (1, 0), g_t = -a w cos(w t), dR/dy = diag(1, -e), R_t = (0,
    -(1 + e) a w^2 sin(w t)), f- = (v-, -G), f+ = (v+, -G). Then dg/dt = v- - a w cos(w t)
    =: u (the approach speed, < 0), v+ - v- = -(1 + e) u, and Xi = DR + (f+ - DR f- - R_t)
    g_y^T / u gives

        Xi = [[-e, 0], [-(1 + e) (G - a w^2 sin(w t)) / u, -e]]

    (a = 0: the bouncing ball on a fixed floor, whose saltation matrix
    ``[[-e, 0], [-(1 + e) G / v-, -e]]``, which :func:`_ball_crossing` checks independently)."""
    G, e, a, w = p
    u = v_minus - a * w * math.cos(w * t)
    return np.array([[-e, 0.0], [-(1.0 + e) * (G - a * w * w * math.sin(w * t)) / u, -e]])


@pytest.mark.parametrize(("t", "v_minus"), [(0.3, -2.5), (1.1, -0.7), (2.0, -4.0)])
@pytest.mark.parametrize("a", [0.0, 0.05])
def test_saltation_matrix_closed_form(ball, t, v_minus, a):
    params = ball.params_cls(a=a)
    p = params.vector()
    y = np.array([a * math.sin(p[3] * t), v_minus])  # on the guard
    Xi, info = saltation_matrix(ball, 0, ("impact", -1), t, y, p)
    # the same formula evaluated by hand: agreement to rounding (entries up to ~50,
    # a few operations each: 1e-12 absolute)
    np.testing.assert_allclose(Xi, _closed_form(t, v_minus, p), rtol=0.0, atol=1e-12)
    assert info["dg_dt"] < 0.0 and info["mode_after"] == 0


def _ball_crossing(y0, t0, p):
    """Static floor (a = 0): from (h, v) at t0 to the impact (closed-form ballistics),
    bounce, and the post-impact ballistic flow back to t0: the post-event state compared
    at the nominal time, as the saltation matrix maps it."""
    G, e = p[0], p[1]
    h, v = y0
    te = (v + math.sqrt(v * v + 2.0 * G * h)) / G  # h + v s - G s^2 / 2 = 0, s > 0
    vm = v - G * te
    vp = -e * vm
    s = -te  # back to t0 along the post-impact flow
    return np.array([vp * s - 0.5 * G * s * s, vp - G * s])


def test_saltation_matrix_against_hybrid_flow(ball):
    # the derivative of the exact hybrid flow map (ballistics, impact, ballistics back to
    # the nominal time) by central differences at 1e-6: truncation ~1e-12 x the third
    # derivative (<~1e2 here), rounding ~1e-16 / 1e-6: agreement to 1e-8
    params = ball.params_cls(a=0.0)
    p = params.vector()
    v_minus, t = -3.0, 0.4
    y = np.array([0.0, v_minus])
    Xi, _ = saltation_matrix(ball, 0, ("impact", -1), t, y, p)
    h = 1e-6
    J = np.stack([(_ball_crossing(y + h * d, t, p) - _ball_crossing(y - h * d, t, p)) / (2 * h)
                  for d in np.eye(2)], axis=1)  # fmt: skip
    np.testing.assert_allclose(Xi, J, rtol=0.0, atol=1e-8)


def test_grazing_is_a_named_error(ball):
    # a = 0, v- = 0: the ball touches the floor without crossing it
    p = ball.params_cls(a=0.0).vector()
    with pytest.raises(SaltationUndefined, match="not a transversal crossing"):
        saltation_matrix(ball, 0, ("impact", -1), 0.5, np.array([0.0, 0.0]), p)


# ---------------------------------------------------------------------------------------
# the rimless wheel: closed-form fixed point and multiplier
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def wheel():
    from fowalk.models import rimless_wheel as rw
    from fowalk.stability.orbits import find_orbit

    p = get_model("rimless-wheel").preset()
    # Newton to 1e-13 on the residual (|lambda| = 0.5: the fixed point is within 2e-13 of
    # the reference map's own, whose error is ~1e-11)
    o = find_orbit(p, "heel_strike", tol=1e-13, rtol=1e-12, engine="reference")
    assert o.converged, o.message
    return o, rw.closed_form(p)


@pytest.mark.parametrize("method", ["saltation", "shooting"])
def test_wheel_multiplier_is_cos2_2alpha(wheel, method):
    from fowalk.stability import multipliers

    orbit, cf = wheel
    r = multipliers(orbit, method=method)
    assert r.ok, r.message
    # cos^2(2 alpha) (McGeer 1990): the variational DOP853 / CVODES sensitivities at rtol
    # 1e-12 and the section's lift differentiated by central differences (rounding
    # ~1e-16 / 1e-6 = 1e-10) give ~1e-10 (measured 4e-11 saltation, 7e-12 shooting);
    # brief tolerance 1e-9
    assert r.multipliers.shape == (1,)
    assert abs(r.multipliers[0] - cf["multiplier"]) < 1e-9


def test_wheel_shooting_orbit_is_omega_star(wheel):
    from fowalk.stability.shooting import ShootingProblem, collocation_solve, solve

    orbit, cf = wheel
    prob = ShootingProblem(orbit)
    # one segment, its heel strike closing the orbit: x_0 (2), h (1) against the event
    # condition (1) and the periodicity of the dynamic state (2)
    assert prob.RESIDUALS == ("dynamics_defect", "event_condition", "periodicity")
    assert prob.n_unknowns == 3 and [s.event for s in prob.segments] == [("heel_strike", -1)]
    sol = solve(prob)
    assert sol.converged, sol.message
    # omega* = cot(2 alpha) sqrt(4 (g/l) sin(alpha) sin(gamma)): CVODES at rtol 1e-12 over
    # one step, the error amplified by 1 / (1 - lambda) = 2 (measured 1.5e-11); brief
    # tolerance 1e-10
    assert abs(sol.z[0] - cf["omega_star"]) < 1e-10
    assert max(sol.residuals.values()) < 1e-12  # the rootfinder's abstol (10 rtol) and below
    # Gauss-Legendre degree 4 on 0.01 s intervals: order 8, error ~(5 rad/s 0.01 s)^8 ~ 4e-11
    # at worst (measured 3e-13)
    col = collocation_solve(prob, dt=0.01)
    assert col.converged and abs(col.z[0] - cf["omega_star"]) < 1e-10


def test_wheel_residuals_each_respond(wheel):
    from fowalk.stability.shooting import ShootingProblem

    orbit, _ = wheel
    prob = ShootingProblem(orbit)
    W = prob.w_reference.copy()
    W[-1] += 1e-6  # the step 1 us longer: the guard (rad) goes below zero by omega- * 1e-6
    omega_minus = prob.reference.events[-1].y_before[1]
    assert prob.event_condition(W)[0] == pytest.approx(-omega_minus * 1e-6, rel=1e-4)
    assert np.max(np.abs(prob.periodicity(W))) > 1e-7
    assert prob.dynamics_defect(W).size == 0  # no event inside the step
    assert prob.clock_consistency(W).size == 0  # no clock: the period is free


def test_wheel_method_agreement(wheel):
    from fowalk.stability import method_agreement

    orbit, _ = wheel
    a = method_agreement(orbit, engine="reference")
    assert a.succeeded == ("fd", "saltation", "shooting")
    # fd step study (rtol 1e-11, error ~1e-9) against the two sensitivity methods
    assert a.max_difference < 1e-8
    # the shooting fixed point against Newton's (1.5e-11 measured, see above)
    assert a.checks["shooting_vs_newton_fixed_point"] < 1e-10


def test_wheel_without_feedback_is_a_status(wheel):
    from fowalk.stability import Status, multipliers

    orbit, _ = wheel
    for method in ("saltation", "shooting"):
        r = multipliers(orbit, method=method, feedback=False)
        assert r.status is Status.NOT_AVAILABLE and "no feedback" in r.message


def test_a_value_branch_has_no_casadi_form(tmp_path):
    # the same ball with the restitution chosen by an `if` on the impact speed: the
    # interface asks for where(); the CasADi binding names the function instead of failing
    # inside CasADi, and the methods report it as a status
    from fowalk.maps.section import Section
    from fowalk.stability import Status, multipliers
    from fowalk.stability.casadi_model import NoCasadiForm
    from fowalk.stability.orbits import Orbit

    src = BALL.replace(
        "    vt = p[P.a] * p[P.w] * cos(p[P.w] * t)\n",
        "    vt = p[P.a] * p[P.w] * cos(p[P.w] * t)\n    if y[State.V] < -10.0:\n"
        "        return (0.0,)\n",
    )
    path = tmp_path / "branchy_ball.py"
    path.write_text(src.replace('"vibrating-table-ball"', '"branchy-ball"'))
    model = get_model(path)
    params = model.params_cls(a=0.0)
    with pytest.raises(NoCasadiForm, match="bounce.*where"):
        saltation_matrix(model, 0, ("impact", -1), 0.5, np.array([0.0, -3.0]), params.vector())
    orbit = Orbit(np.array([3.0]), Section.from_model(model, None, params), params, True, 0.0,
                  0, math.nan, "a point on the section")  # fmt: skip
    for method in ("saltation", "shooting"):
        r = multipliers(orbit, method=method)
        assert r.status is Status.NOT_AVAILABLE and "no CasADi form" in r.message, r.message


@pytest.mark.parametrize("a", [0.0, 0.05])
def test_ball_bounce_map(ball, a):
    # the map from the upward speed z just after an impact to the next one: on a fixed floor
    # (a = 0) it is z -> e z, derivative e (exactly); on the vibrating table the field is
    # autonomous but the guard and the reset read the clock: saltation (with g_t and R_t)
    # against finite differences of the same map
    from fowalk.maps.section import Section
    from fowalk.stability import Status, multipliers
    from fowalk.stability.orbits import Orbit

    params = ball.params_cls(a=a)
    sec = Section.from_model(ball, None, params)
    # a point on the section, not a fixed point: the methods differentiate the map there
    orbit = Orbit(np.array([3.0]), sec, params, True, 0.0, 0, math.nan, "a point")
    salt = multipliers(orbit, method="saltation")
    shoot = multipliers(orbit, method="shooting")
    assert salt.ok, salt.message
    if a == 0.0:
        # DOP853 / CVODES at 1e-12 and the lift differentiated by central differences at
        # z = 3, step 1e-6 (rounding 3e-16 / 1e-6 ~ 3e-10; measured 1.1e-10 both): 1e-9
        assert shoot.ok, shoot.message
        for r in (salt, shoot):
            assert abs(r.jacobian[0, 0] - params.e) < 1e-9
    else:
        # the period is not free when the guard reads the clock: a status, not a wrong answer
        assert shoot.status is Status.NOT_AVAILABLE and "read the clock" in shoot.message
        fd = multipliers(orbit, method="fd", engine="reference", rtol=1e-12)
        assert fd.ok, fd.message
        # fd step study at rtol 1e-12 (spread 2.6e-9, measured difference 3.2e-10): 1e-8
        assert abs(salt.jacobian[0, 0] - fd.jacobian[0, 0]) < 1e-8
        assert abs(salt.jacobian[0, 0] - params.e) > 0.5  # the table's motion matters
