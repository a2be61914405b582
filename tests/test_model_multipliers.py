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

from fowalk.model.interface import load_model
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
    return load_model(path)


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
