"""The foot-flat ankle's neutral angle as a blend (``ankle_neutral_blend``).

``tau = -k_a (theta - b theta_td)`` under ``ankle_reading = "vertical-neutral"``: ``b = 0``
is the tex comment's ``-k_a theta`` (the default), ``b = 1`` the touchdown-neutral reading
``-k_a (theta - theta_td)``. Checked here: the end points are the discrete readings
(runtime vector, section coordinates and stride map identical), the torque is the hand
formula (linear in ``b``; at the touchdown configuration the moment is
``-(1 - b) k_a theta_td``, so the toe pull right after touchdown vanishes at ``b = 1``), the
touchdown angle is a section coordinate wherever it is read, and a continuation into the
blend carries it from the start.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import CASE2_Z_STAR

from fowalk import preset
from fowalk.continuation.gaits import GaitProblem
from fowalk.maps.returnmap import stride_map
from fowalk.maps.section import strobe_section
from fowalk.model.backend import build
from fowalk.model.equations import FLAT, STANCE_FIELDS, S, slot
from fowalk.model.params import P, ParameterError, on_gait

NS = build("python")
IDX = {name: i for i, name in enumerate(STANCE_FIELDS)}
BASE = on_gait(preset("case2"))


def _blend(b: float):
    return dataclasses.replace(BASE, ankle_neutral_blend=b)


TD_NEUTRAL = dataclasses.replace(BASE, ankle_reading="touchdown-neutral")


def test_default_is_todays_reading():
    # the presets keep the tex-comment reading: weight 0 in the runtime vector and the
    # strobe section of today (six coordinates, no touchdown angle)
    p = preset("case2")
    assert p.ankle_neutral_blend == 0.0
    assert p.vector()[P.ANKLE_TD_NEUTRAL] == 0.0
    assert "angle0_l" not in strobe_section(p).names
    assert strobe_section(p).dim == 6


def test_blend_one_is_the_touchdown_neutral_reading():
    # same runtime vector (bit for bit) and the same section coordinates
    np.testing.assert_array_equal(_blend(1.0).vector(), TD_NEUTRAL.vector())
    assert strobe_section(_blend(1.0)).names == strobe_section(TD_NEUTRAL).names


@pytest.mark.parametrize("b", [0.25, 0.5, 1e-9])
def test_touchdown_angle_is_a_coordinate_where_it_is_read(b):
    # any b > 0 reads the stance leg's touchdown angle, so it is on the section
    assert strobe_section(_blend(b)).names == strobe_section(TD_NEUTRAL).names


def test_blend_validation():
    with pytest.raises(ParameterError, match="ankle_neutral_blend"):
        dataclasses.replace(TD_NEUTRAL, ankle_neutral_blend=0.5)
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(ParameterError, match="ankle_neutral_blend"):
            _blend(bad)


def _flat_state(rng, th: float, th_td: float, leg: int):
    """A foot-flat state with leg angle ``th`` and stored touchdown angle ``th_td``."""
    y = np.zeros(len(S))
    y[slot(leg, 0)] = rng.uniform(-1.0, 1.0)  # heel x
    y[slot(leg, 2)] = th_td
    L = rng.uniform(0.8, 1.05)
    y[S.X] = y[slot(leg, 0)] - L * math.sin(th)  # theta > 0: ankle ahead of the mass
    y[S.Y] = L * math.cos(th)
    y[S.VX], y[S.VY] = rng.uniform(0.5, 1.5), rng.uniform(-0.3, 0.3)
    return y


def _flat(p, t, y, leg):
    r = NS.stance_leg(t, y.tolist(), p.vector(), leg, FLAT)
    return r[IDX["tau"]], r[IDX["F_toe"]], r[IDX["F_heel"]]


def test_torque_is_linear_in_the_blend():
    # tau(b) = (1 - b) tau(0) + b tau(1) for any state: the neutral angle b theta_td
    # enters linearly; 1e-12 relative (a few roundings of one product and difference)
    rng = np.random.default_rng(7)
    for _ in range(200):
        leg = int(rng.integers(2))
        y = _flat_state(rng, rng.uniform(-0.5, 0.5), rng.uniform(-0.4, 0.4), leg)
        t = rng.uniform(0.0, 3.0)
        b = rng.uniform(0.0, 1.0)
        tau0, tau1, taub = (_flat(p, t, y, leg)[0] for p in (_blend(0.0), TD_NEUTRAL, _blend(b)))
        assert abs(taub - ((1 - b) * tau0 + b * tau1)) <= 1e-12 * (abs(tau0) + abs(tau1) + 1.0)


@pytest.mark.parametrize("b", [0.0, 0.3, 0.7, 1.0])
def test_moment_at_touchdown_by_hand(b):
    # At the touchdown configuration (theta = theta_td, the k_a TD value: stance phase
    # 0, t = 0 for the left leg of on_gait's clock) the spring's deflection is
    # (1 - b) theta_td, so tau = -(1 - b) k_a,TD theta_td and the toe force
    # tau / L_f (Eq. 2): a pull of (1 - b) k_a theta_td / L_f for a foot landing ahead.
    p = _blend(b) if b < 1.0 else TD_NEUTRAL
    rng = np.random.default_rng(3)
    th_td = 0.3
    y = _flat_state(rng, th_td, th_td, 0)
    tau, f_toe, _ = _flat(p, 0.0, y, 0)
    want = -(1.0 - b) * p.ka_td_Nmprad * th_td
    assert tau == pytest.approx(want, rel=1e-12, abs=1e-10)  # N m; rounding of theta
    assert f_toe == pytest.approx(want / p.foot_length_m, rel=1e-12, abs=1e-9)  # N


def test_continuation_section_carries_the_touchdown_angle():
    # from b = 0 the section is built at the end of the path, so the touchdown angle is a
    # coordinate at every s (else the lift would set theta_td = 0 at s > 0)
    prob = GaitProblem(preset("case2"), None, toward={"ankle_neutral_blend": 1.0})
    assert prob.section.names == strobe_section(TD_NEUTRAL).names
    # a path that does not reach the blend keeps today's section
    prob = GaitProblem(preset("case2"), "fp_offset_m")
    assert prob.section.names == strobe_section(preset("case2")).names


def test_unread_touchdown_angle_leaves_the_stride_unchanged():
    # at b = 0 the wider section (with angle0_l) gives the same stride for any stored
    # touchdown angle: 0 * theta_td is 0 exactly, so the flow is the same. With theta_td =
    # 0 the runs are the same computation (bit for bit); with another value only the
    # integrator's first step (chosen from the norm of the whole state) differs, so the
    # strides agree to the integrator tolerance (rtol 1e-11; measured 2.2e-13)
    p = preset("case2")
    wide = strobe_section(dataclasses.replace(p, ankle_neutral_blend=1.0))
    narrow = strobe_section(p)
    z6 = np.array(CASE2_Z_STAR)
    m6 = stride_map(z6, p, narrow)
    m0 = stride_map(np.append(z6, 0.0), p, wide)
    np.testing.assert_array_equal(m0.z[:6], m6.z)
    for th_td in (0.25, -0.3):
        m7 = stride_map(np.append(z6, th_td), p, wide)
        assert np.max(np.abs(m7.z[:6] - m6.z)) <= 1e-11
        # the stored angle after the stride is the next touchdown's, whatever was stored
        assert abs(m7.z[6] - m0.z[6]) <= 1e-11  # rad
    assert 0.0 < m0.z[6] < 0.6  # rad: the left foot lands ahead of the mass


def test_blend_one_stride_equals_touchdown_neutral_stride():
    # b = 1 and touchdown-neutral: the same stride from the same point, to 1e-13 (the
    # runtime vectors are equal, so the runs are the same computation: in fact exact)
    blend = dataclasses.replace(preset("case2"), ankle_neutral_blend=1.0)
    td = dataclasses.replace(preset("case2"), ankle_reading="touchdown-neutral")
    sec = strobe_section(td)
    # today's gait point with touchdown angle 0 (the stride stays on the section) and
    # with its own touchdown angle (0.412 rad, the stride above: the jump to the new
    # reading mid-stance ends this stride in flight, SWING_SWING, in both)
    for th_td in (0.0, 0.412):
        z = np.append(np.array(CASE2_Z_STAR), th_td)
        a = stride_map(z, blend, sec)
        b = stride_map(z, td, sec)
        assert a.on_section == b.on_section and a.message == b.message
        assert np.max(np.abs(a.z - b.z)) <= 1e-13
