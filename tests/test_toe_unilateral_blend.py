"""Admissible toe contact in foot-flat as a blend (``toe_unilateral_blend`` = u).

The paper lets a contact point lift off when its normal force crosses zero. Applied to the
toe in foot-flat: the ankle is at the heel, so a toe that would pull (bilateral spring
moment ``tau_bil < 0``, toe force ``tau_bil / L_f < 0``) lifts, the massless foot carries
no moment, and the toe lands again where ``tau_bil`` turns positive. That is the unilateral
spring ``tau = max(tau_bil, 0)``; the blend is ``(1 - u) tau_bil`` on the pulling side.
Checked here: u = 0 is today bit for bit, u = 1 never pulls (an invariant over random
states and, with ``strict_contact``, over a whole stride of today's gait), the heel then
carries the whole vertical force (the free body with no ankle moment), and the moment is
linear in u.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from conftest import CASE2_Z_STAR

from fowalk import preset
from fowalk.maps.returnmap import stride_map
from fowalk.maps.section import strobe_section
from fowalk.model.backend import build
from fowalk.model.equations import FLAT, STANCE_FIELDS, S, slot
from fowalk.model.params import P, on_gait
from fowalk.sim.results import Outcome

NS = build("python")
IDX = {name: i for i, name in enumerate(STANCE_FIELDS)}
BASE = on_gait(preset("case2"))
N_RANDOM = 300


def _u(u: float, p=BASE):
    return dataclasses.replace(p, toe_unilateral_blend=u)


def _states(rng, n=N_RANDOM):
    """Random foot-flat (t, y, leg): legs 0.8-1.05 m, |theta| < 0.5, touchdown angle stored."""
    out = []
    for _ in range(n):
        leg = int(rng.integers(2))
        y = np.zeros(len(S))
        y[slot(leg, 0)] = rng.uniform(-1.0, 1.0)
        y[slot(leg, 2)] = rng.uniform(-0.4, 0.4)
        th, L = rng.uniform(-0.5, 0.5), rng.uniform(0.8, 1.05)
        y[S.X] = y[slot(leg, 0)] - L * math.sin(th)
        y[S.Y] = L * math.cos(th)
        y[S.VX], y[S.VY] = rng.uniform(0.5, 1.5), rng.uniform(-0.3, 0.3)
        out.append((rng.uniform(0.0, 3.0), y, leg))
    return out


def _flat(p, t, y, leg):
    return NS.stance_leg(t, y.tolist(), p.vector(), leg, FLAT)


def test_default_is_the_bilateral_spring():
    p = preset("case2")
    assert p.toe_unilateral_blend == 0.0
    assert p.vector()[P.TOE_UNI] == 0.0


def test_unilateral_toe_never_pulls_and_the_heel_carries_all():
    # u = 1, for both neutral-angle readings: F_toe >= 0 everywhere; where the bilateral
    # spring would pull, tau = 0 and the heel carries the whole vertical force F cos theta
    # (Eq. 2 with tau = 0); elsewhere the moment is the bilateral one, bit for bit
    rng = np.random.default_rng(11)
    for pb in (BASE, dataclasses.replace(BASE, ankle_neutral_blend=0.6)):
        uni = _u(1.0, pb)
        pulled = 0
        for t, y, leg in _states(rng):
            r1, r0 = _flat(uni, t, y, leg), _flat(pb, t, y, leg)
            assert r1[IDX["F_toe"]] >= 0.0
            if r0[IDX["tau"]] < 0.0:
                pulled += 1
                assert r1[IDX["tau"]] == 0.0
                fv = r1[IDX["F"]] * math.cos(r1[IDX["theta"]])
                assert abs(r1[IDX["F_heel"]] - fv) <= 1e-9 * (abs(fv) + 1.0)  # N, rounding
            else:
                assert r1 == r0
        assert 50 < pulled < N_RANDOM - 50  # both sides of the switch were visited


def test_moment_is_linear_in_the_blend():
    # tau(u) = (1 - u) tau(0) + u tau(1) on both sides of the switch (the bilateral
    # side does not depend on u); 1e-12 relative: one product and one difference
    rng = np.random.default_rng(5)
    for t, y, leg in _states(rng):
        u = rng.uniform(0.0, 1.0)
        tau0, tau1, tauu = (_flat(p, t, y, leg)[IDX["tau"]] for p in (BASE, _u(1.0), _u(u)))
        assert abs(tauu - ((1 - u) * tau0 + u * tau1)) <= 1e-12 * (abs(tau0) + 1.0)


def test_zero_blend_stride_is_todays():
    # u = 0: (1 - 0) tau_bil is tau_bil exactly, so today's stride, bit for bit
    p = preset("case2")
    sec = strobe_section(p)
    z = np.array(CASE2_Z_STAR)
    np.testing.assert_array_equal(stride_map(z, _u(0.0, p), sec).z, stride_map(z, p, sec).z)


def test_strict_contact_over_a_stride():
    # Today's reading pulls on the toe early in stance, so strict contact (a pull beyond
    # 1e-6 BW ends the run) stops today's stride as nonphysical; the unilateral toe never
    # pulls, so the same stride from the same point runs to the section
    strict = dataclasses.replace(preset("case2"), strict_contact=True, strict_tol_bw=1e-6)
    sec = strobe_section(strict)
    z = np.array(CASE2_Z_STAR)
    today = stride_map(z, strict, sec)
    assert today.status == Outcome.NONPHYSICAL
    uni = stride_map(z, _u(1.0, strict), sec)
    assert uni.status == Outcome.OK and uni.on_section
