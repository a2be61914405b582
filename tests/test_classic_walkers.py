"""The classic passive walkers against their papers, through the toolkit's orbit and
multiplier solvers (``docs/validation.md`` has every number with its source).

References, with where each comes from:

* rimless wheel: the closed forms of Tedrake's *Underactuated Robotics* notes (McGeer 1990;
  Coleman et al. 1997), :func:`fowalk.models.rimless_wheel.closed_form`;
* simplest walker (Garcia, Chatterjee, Ruina & Coleman 1998): the fixed points printed in the
  authors' MATLAB code ("to 1e-10") and in Bhounsule's Ruina-lab code; the published
  eigenvalues to their 3 decimals; our values of the eigenvalues from the variational
  equations with the saltation matrix (an exact Jacobian, independent of the toolkit);
* compass gait (Goswami, Thuilot & Espiau 1998): the 3-degree fixed point as printed (4
  digits, g = 9.8, Goswami's mirror sign convention) in TheCoolKidsTable/CompassGait's
  ``parameters.m``; our values of the fixed point, step time and multipliers from an
  independent script with Drake's ``compass_gait.cc`` equations and Drake's impact
  (velocity projection onto the foot constraint).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fowalk.models import compass_gait as cg
from fowalk.models import rimless_wheel as rw
from fowalk.models import simplest_walker as sw
from fowalk.sim.api import simulate
from fowalk.sim.results import Outcome
from fowalk.stability.methods import multipliers
from fowalk.stability.orbits import find_orbit

ENGINE = "reference"  # the scipy engine: no compile step, and these models are small


def _orbit(params, section, z0=None, **kw):
    o = find_orbit(params, section=section, z0=z0, engine=ENGINE, **kw)
    assert o.converged, o.message
    return o


def _mult(orbit, method="fd", **kw):
    if method == "fd":
        kw.setdefault("engine", ENGINE)
    r = multipliers(orbit, method=method, **kw)
    assert r.ok, r.message
    return np.asarray(r.multipliers)


def _pair(lam):
    """The complex pair of ``lam`` with positive imaginary part, and the rest."""
    k = int(np.argmax(lam.imag))
    return lam[k], np.delete(lam, [k, int(np.argmin(lam.imag))])


# ---------------------------------------------------------------------------------------
# Rimless wheel
# ---------------------------------------------------------------------------------------
RIMLESS = [
    rw.Params(),  # Drake's defaults: 8 spokes, slope 0.08 rad
    rw.Params(slope_rad=0.15),  # the notes' second slope
    rw.Params(slope_rad=0.3, n_spokes=10, leg_length_m=0.7, gravity_mps2=3.7),
]


@pytest.mark.parametrize("params", RIMLESS, ids=["drake", "slope0.15", "n10"])
def test_rimless_wheel_closed_form(params):
    cf = rw.closed_form(params)
    assert cf["omega_star"] > cf["omega_1"]  # the rolling fixed point exists
    # Newton to 1e-13 on the residual, strides at rtol 1e-12: with |lambda| <= 0.7 the
    # fixed point is within 1e-13 / (1 - 0.7) of the map's own, whose error is ~1e-11
    o = _orbit(params, "heel_strike", z0=[1.2 * cf["omega_star"]], tol=1e-13, rtol=1e-12)
    # the fixed point omega* = cot(2 alpha) sqrt(4 (g/l) sin(alpha) sin(gamma)): 1e-10
    assert abs(o.z[0] - cf["omega_star"]) <= 1e-10
    # the multiplier cos^2(2 alpha): 1e-10 from the saltation product (exact Jacobians,
    # integration error only); 1e-7 from central differences (truncation and round-off
    # of the step study)
    (lam,) = _mult(o, "saltation")
    assert abs(lam - cf["multiplier"]) <= 1e-10
    (lam_fd,) = _mult(o, "fd", rtol=1e-12)
    assert abs(lam_fd - cf["multiplier"]) <= 1e-7


# ---------------------------------------------------------------------------------------
# Simplest walker, slope 0.009
# ---------------------------------------------------------------------------------------
SW = sw.Params()
# (theta*, theta_dot*) after heel strike: the authors' MATLAB code ("to 1e-10") and
# Bhounsule's Ruina-lab code (15 digits).
LONG_GARCIA = (0.20031090049483, -0.19983247291764)
LONG_BHOUNSULE = (0.200310900563820, -0.199832473025474)
SHORT_GARCIA = (0.19393736960624, -0.20386692731962)
SHORT_BHOUNSULE = (0.193937369810188, -0.203866927442012)
# Our eigenvalues (variational equations + saltation matrix, DOP853 at rtol 1e-13).
LONG_EIG = complex(-0.1900998411, 0.5575987767)
SHORT_EIG = (4.0038643589, 0.4595895898)
# The published values to 3 decimals (the authors' code comment prints the long pair as
# -0.19120868949940 +/- 0.55633363687106i; both differ from ours by ~1e-3).
LONG_EIG_PAPER = complex(-0.191, 0.556)
SHORT_EIG_PAPER = (4.000, 0.459)


@pytest.fixture(scope="module")
def long_gait():
    return _orbit(SW, "heel_strike", sw.gait_guess(SW, "long"))


@pytest.fixture(scope="module")
def short_gait():
    return _orbit(SW, "heel_strike", sw.gait_guess(SW, "short"))


def test_simplest_walker_long_gait(long_gait):
    z = long_gait.z
    # the authors' fixed point is given to 1e-10 (their comment); ours differs by ~5e-11:
    # 1e-9 allows for the Newton tolerance and our integration error
    assert np.max(np.abs(z - LONG_GARCIA)) <= 1e-9
    assert np.max(np.abs(z - LONG_BHOUNSULE)) <= 1e-9
    # step time: ours 3.8824637529 (scratch integration, rtol 1e-12); Bhounsule prints 3.882
    assert abs(long_gait.return_time - 3.8824637529) <= 1e-8
    lam = _mult(long_gait)
    pair, rest = _pair(lam)
    assert rest.size == 0  # the reduced map has just the pair
    # against our exact-Jacobian value: 1e-6 (the finite-difference step study)
    assert abs(pair - LONG_EIG) <= 1e-6
    # against the paper's printed digits: 2e-3 per component (3 decimals plus the ~1e-3
    # error of the 1998 value, docs/validation.md)
    assert abs(pair.real - LONG_EIG_PAPER.real) <= 2e-3
    assert abs(pair.imag - LONG_EIG_PAPER.imag) <= 2e-3
    assert np.all(np.abs(lam) < 1.0)  # stable
    # the saltation product (exact Jacobians of flow, guard and reset, CasADi) against the
    # same exact Jacobian computed independently: 1e-8 (integration tolerances 1e-11)
    pair_s, _ = _pair(_mult(long_gait, "saltation"))
    assert abs(pair_s - LONG_EIG) <= 1e-8
    # mean speed: the step length 2 sin(theta*) over the step time (sqrt(g l)); 1e-9
    speed = 2 * math.sin(LONG_GARCIA[0]) / 3.8824637529
    assert abs(long_gait.speed_mps - speed) <= 1e-9


def test_simplest_walker_short_gait(short_gait):
    z = short_gait.z
    # fixed points to 1e-9, as for the long gait (ours differs from the authors' by 2e-10)
    assert np.max(np.abs(z - SHORT_GARCIA)) <= 1e-9
    assert np.max(np.abs(z - SHORT_BHOUNSULE)) <= 1e-9
    # step time: ours 3.0961058681; Bhounsule prints 3.096
    assert abs(short_gait.return_time - 3.0961058681) <= 1e-8
    lam = np.sort(_mult(short_gait).real)[::-1]
    # our exact-Jacobian values: 1e-6 relative (the finite-difference step study)
    np.testing.assert_allclose(lam, SHORT_EIG, rtol=1e-6)
    # the paper's printed "4.000, 0.459": 2e-3 relative (ours are 4.0039 and 0.4596: the
    # paper's digits carry the same ~1e-3 relative error as its long-gait pair)
    np.testing.assert_allclose(lam, SHORT_EIG_PAPER, rtol=2e-3)
    assert lam[0] > 1.0  # unstable
    # the saltation product against the independent exact Jacobian: 1e-8 relative
    lam_s = np.sort(_mult(short_gait, "saltation").real)[::-1]
    np.testing.assert_allclose(lam_s, SHORT_EIG, rtol=1e-8)


def test_simplest_walker_full_state_has_two_structural_zeros(long_gait):
    # Trap: every post-impact state has phi = 2 theta and phi_dot = (1 - cos 2 theta)
    # theta_dot, so the 4x4 map has two zero multipliers; the other two are the reduced
    # map's pair.
    full = _orbit(SW, "heel_strike_full", sw.lift(long_gait.z, SW)[1][:4])
    # the same orbit: 1e-9 (Newton and integration, as above)
    assert np.max(np.abs(full.z[:2] - long_gait.z)) <= 1e-9
    lam = _mult(full)
    pair, rest = _pair(lam)
    assert abs(pair - LONG_EIG) <= 1e-6  # as for the reduced map
    # the zeros come out at the finite-difference noise level (~1e-10); 1e-6 is generous
    assert rest.size == 2 and np.all(np.abs(rest) <= 1e-6)


def test_simplest_walker_two_step_map_squares(long_gait):
    # Trap: a stride (two steps) map has the squares of the step map's multipliers, and
    # twice its return time.
    stride = _orbit(SW, "stride", long_gait.z)
    assert np.max(np.abs(stride.z - long_gait.z)) <= 1e-9
    assert abs(stride.return_time - 2 * long_gait.return_time) <= 1e-8
    pair, _ = _pair(_mult(stride))
    # compare the members with positive imaginary part (the square of one member of a
    # conjugate pair may lie in either half-plane)
    expected = LONG_EIG**2
    expected = expected if expected.imag > 0 else expected.conjugate()
    assert abs(pair - expected) <= 2e-6  # twice the step map's tolerance


@pytest.mark.parametrize(
    ("gait", "limit"),
    [("long", 0.9710), ("short", 0.9440)],
)
def test_simplest_walker_cube_root_scaling(gait, limit):
    # Garcia et al.'s asymptotics: theta* ~ C gamma^(1/3) as gamma -> 0. The ratio
    # theta* / gamma^(1/3) rises monotonically towards C with a gamma^(2/3) correction;
    # Richardson extrapolation from the two smallest slopes gives C. Our limits 0.9710
    # (long) and 0.9440 (short) come from slopes down to 1e-5 (docs/validation.md);
    # tolerance 2e-4: the spread of the extrapolation between slope pairs.
    slopes = (1e-3, 1e-4, 1e-5)
    ratios = []
    for g in slopes:
        p = dataclasses.replace(SW, slope_rad=g)
        o = _orbit(p, "heel_strike", sw.gait_guess(p, gait))
        ratios.append(o.z[0] / g ** (1.0 / 3.0))
    assert ratios[0] < ratios[1] < ratios[2] < limit + 2e-4
    s = (slopes[2] / slopes[1]) ** (2.0 / 3.0)
    c = (ratios[2] - s * ratios[1]) / (1.0 - s)
    assert abs(c - limit) <= 2e-4


def test_simplest_walker_long_gait_stable_up_to_0_015():
    # Garcia et al. (abstract): the long-period gait "is stable when 0 < gamma < 0.015 rad".
    # It loses stability by period doubling (a real multiplier through -1; ours at gamma
    # = 0.0150884): stable at 0.0150 (multipliers -0.980, -0.304), unstable at 0.0152
    # (about -1.02). The margins, 0.02 in modulus, are far above the 1e-6 accuracy.
    for g, stable in ((0.0150, True), (0.0152, False)):
        p = dataclasses.replace(SW, slope_rad=g)
        lam = _mult(_orbit(p, "heel_strike", sw.gait_guess(p, "long")))
        assert np.all(np.abs(lam.imag) <= 1e-9)  # the pair is real beyond gamma ~ 0.0139
        assert bool(np.max(np.abs(lam)) < 1.0) is stable
        assert np.min(lam.real) < -0.98


def test_simplest_walker_walks_into_the_long_gait():
    # The armed heel-strike rule picks the published gait: from start() the walker
    # settles on the long-period gait, one step every 3.88 (a step ending at the
    # mid-swing scuffing zero would last ~1.8).
    r = simulate(SW, engine=ENGINE, duration=120.0, rtol=1e-11, atol=1e-11)
    assert r.status is Outcome.OK, r.message
    hs = r.events_of("heel_strike")
    assert len(hs) >= 25
    m = sw.measures(r)
    # the step time converges at the rate |lambda| = 0.589 per step: 1e-6 after 30 steps
    assert abs(m["step_time"] - 3.8824637529) <= 1e-6
    y = hs[-1].y_after
    assert np.max(np.abs(y[:2] - LONG_GARCIA)) <= 1e-6
    # the step length is 2 sin(theta*), and the stance foot advances by it
    assert abs(m["step_length"] - 2 * math.sin(LONG_GARCIA[0])) <= 1e-6
    assert abs((hs[-1].y_after - hs[-1].y_before)[sw.State.FOOT_S] - m["step_length"]) <= 1e-12


def test_simplest_walker_falls_backwards_when_too_slow():
    # Too slow to vault over the stance foot: the hip falls back onto the slope; a fall
    # is an outcome of the run, not an error.
    _, y0, m0 = sw.lift([0.2, -0.1], SW)
    r = simulate(SW, y0, m0, engine=ENGINE, duration=20.0)
    assert r.status is Outcome.FELL
    assert not r.events_of("heel_strike")


# ---------------------------------------------------------------------------------------
# Compass gait
# ---------------------------------------------------------------------------------------
CG = cg.Params()  # 3 degrees, g = 9.81
# Ours (Drake's convention, g = 9.81), independent script with Drake's equations
CG_3DEG = (-0.2186688029, 0.3233885581, 1.0923835899, 0.3773739489)
CG_PERIOD = 0.7343464
CG_EIG = (complex(-0.1997261, 0.5444761), 0.1315726)
# Goswami's 3-degree gait as printed at g = 9.8 in Goswami's signs (TheCoolKidsTable)
CG_GOSWAMI_98 = (0.2187, -0.3234, -1.0918, -0.3772)


@pytest.fixture(scope="module")
def compass_full():
    return _orbit(CG, "heel_strike_full", CG_3DEG)


def test_compass_gait_3deg(compass_full):
    o = compass_full
    # against the independent implementation: 1e-8 (both converged to ~1e-12)
    assert np.max(np.abs(o.z - CG_3DEG)) <= 1e-8
    assert abs(o.return_time - CG_PERIOD) <= 1e-6  # printed to 7 digits
    lam = _mult(o)
    pair, rest = _pair(lam)
    # multipliers: 1e-5 (the finite-difference step study; our reference has 7 digits)
    assert abs(pair - CG_EIG[0]) <= 1e-5
    rest = np.sort(np.abs(rest))
    assert abs(rest[1] - CG_EIG[1]) <= 1e-5
    # trap: post-impact states satisfy stance + swing = 2 gamma, a structural zero
    assert rest[0] <= 1e-6
    # the saltation product agrees with the finite differences: 1e-7 (their step study)
    lam_s = _mult(o, "saltation")
    np.testing.assert_allclose(np.sort_complex(lam_s), np.sort_complex(lam), atol=1e-7)
    # mean speed: the step length 2 l sin(alpha) along the slope over the step time; 1e-6
    alpha = (CG_3DEG[1] - CG_3DEG[0]) / 2
    assert abs(o.speed_mps - 2 * math.sin(alpha) / CG_PERIOD) <= 1e-6
    # the reduced section drops SWING: the same orbit and the three nonzero multipliers
    red = _orbit(CG, "heel_strike", [o.z[0], o.z[2], o.z[3]])
    assert np.max(np.abs(red.z - [o.z[0], o.z[2], o.z[3]])) <= 1e-9
    lam_r = _mult(red)
    assert lam_r.size == 3
    np.testing.assert_allclose(np.sort(np.abs(lam_r)), np.sort(np.abs(lam))[1:], atol=1e-6)


def test_compass_gait_matches_goswami_printed_gait():
    # Goswami's fixed point as printed, g = 9.8 and mirrored signs: 4 digits, so half a
    # unit of the last digit, 5e-5
    p = dataclasses.replace(CG, gravity_mps2=9.8)
    k = math.sqrt(9.8 / 9.81)  # velocities scale with sqrt(g): a good start
    z0 = (CG_3DEG[0], CG_3DEG[1], k * CG_3DEG[2], k * CG_3DEG[3])
    o = _orbit(p, "heel_strike_full", z0)
    np.testing.assert_allclose(-o.z, CG_GOSWAMI_98, atol=5e-5)


def test_compass_gait_two_step_map_squares(compass_full):
    z = compass_full.z
    stride = _orbit(CG, "stride", [z[0], z[2], z[3]])
    lam1 = np.sort_complex(np.array([CG_EIG[0], CG_EIG[0].conjugate(), CG_EIG[1]]) ** 2)
    # twice the step map's tolerance
    np.testing.assert_allclose(np.sort_complex(_mult(stride)), lam1, atol=2e-5)


def test_compass_gait_impact_conserves_angular_momentum():
    # Goswami's impact conserves the angular momentum about the impact point of the whole
    # biped and that of the rear leg about the hip (invariants, to rounding: 1e-12).
    p = CG.vector()
    m, mh, a, b, g = CG.leg_mass_kg, CG.hip_mass_kg, CG.a_m, CG.b_m, CG.slope_rad
    l = a + b  # noqa: E741
    rng = np.random.default_rng(0)
    for _ in range(5):
        alpha = rng.uniform(0.1, 0.4)
        y = np.array([g + alpha, g - alpha, *rng.normal(size=2), 0.0])
        yp = np.array(cg.reset_heel_strike(0.0, y, p), dtype=float)

        def points(st, sw_, vst, vsw):
            # positions and velocities of the masses, stance foot at the origin
            hip = l * np.array([math.sin(st), math.cos(st)])
            vhip = l * vst * np.array([math.cos(st), -math.sin(st)])
            u_sw = np.array([math.sin(sw_), math.cos(sw_)])
            du_sw = vsw * np.array([math.cos(sw_), -math.sin(sw_)])
            leg_st = a / l * hip, a / l * vhip
            leg_sw = hip - b * u_sw, vhip - b * du_sw
            foot_sw = hip - l * u_sw
            return [(m, *leg_st), (mh, hip, vhip), (m, *leg_sw)], hip, foot_sw

        def cross(r, v):
            return r[0] * v[1] - r[1] * v[0]

        pre, hip0, foot = points(*y[:4])
        post, hip1, _ = points(*yp[:4])
        post = [(mm, r + foot, v) for mm, r, v in post]  # the new stance foot is `foot`
        # positions do not jump: the hip, and the rear leg's mass
        assert np.allclose(hip1 + foot, hip0, atol=1e-12)
        assert np.allclose(post[2][1], pre[0][1], atol=1e-12)
        h_pre = sum(mm * cross(r - foot, v) for mm, r, v in pre)
        h_post = sum(mm * cross(r - foot, v) for mm, r, v in post)
        assert abs(h_pre - h_post) <= 1e-12 * max(1.0, abs(h_pre))
        # the rear leg (old stance, new swing) about the hip
        hr_pre = m * cross(pre[0][1] - hip0, pre[0][2])
        hr_post = m * cross(post[2][1] - hip0, post[2][2])
        assert abs(hr_pre - hr_post) <= 1e-12 * max(1.0, abs(hr_pre))


def test_compass_gait_falls_when_too_slow():
    _, y0, m0 = cg.lift([CG_3DEG[0], 0.5, CG_3DEG[3]], CG)
    r = simulate(CG, y0, m0, engine=ENGINE, duration=5.0)
    assert r.status is Outcome.FELL


# ---------------------------------------------------------------------------------------
# Simplest walker and compass gait: independent solvers, methods and engines
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("params", "section", "z0"),
    [
        (SW, "heel_strike", LONG_GARCIA),
        (SW, "heel_strike", SHORT_GARCIA),
        (CG, "heel_strike", (CG_3DEG[0], CG_3DEG[2], CG_3DEG[3])),
    ],
    ids=["simplest-long", "simplest-short", "compass"],
)
def test_orbit_solvers_and_multiplier_methods_agree(params, section, z0):
    from fowalk.stability.shooting import ShootingProblem, collocation_solve, solve

    # Three orbit solvers on independent integrators: Newton on the reference engine
    # (DOP853, rtol 1e-11), CasADi multiple shooting (CVODES) and Gauss-Legendre
    # collocation. They agree to 1e-9 (measured 5e-11: the engines' tolerances).
    o = _orbit(params, section, z0)
    prob = ShootingProblem(o)
    shot = solve(prob)
    assert shot.converged, shot.message
    assert np.max(np.abs(shot.z - o.z)) <= 1e-9
    col = collocation_solve(prob, dt=0.01 if params is CG else 0.05)
    assert col.converged, col.message
    assert np.max(np.abs(col.z - o.z)) <= 1e-9
    # three multiplier methods: finite differences, the saltation product and the shooting
    # sensitivities agree to 1e-6 (the finite differences' step study; the other two agree
    # with each other to 1e-8)
    lam = {m: np.sort_complex(_mult(o, m)) for m in ("fd", "saltation", "shooting")}
    np.testing.assert_allclose(lam["fd"], lam["saltation"], atol=1e-6)
    np.testing.assert_allclose(lam["shooting"], lam["saltation"], atol=1e-8)


@pytest.mark.slow  # the first run compiles the models' kernels (about a minute each)
@pytest.mark.parametrize(
    ("params", "duration"), [(SW, 60.0), (cg.Params(), 10.0)], ids=["simplest", "compass"]
)
def test_compiled_engine_takes_the_reference_steps(params, duration):
    # Both engines integrate the same DOP853 steps and locate the same crossings (with the
    # arming checks at the same breakpoints): event times agree to rounding, 1e-10 over
    # ~15 steps (measured 1e-13).
    runs = [simulate(params, engine=e, duration=duration) for e in ("fast", "reference")]
    assert all(r.status is Outcome.OK for r in runs), [r.message for r in runs]
    tf, tr = (r.event_times("heel_strike") for r in runs)
    assert len(tf) == len(tr) >= 12
    assert np.max(np.abs(tf - tr)) <= 1e-10
    assert np.max(np.abs(runs[0].y_final - runs[1].y_final)) <= 1e-10
