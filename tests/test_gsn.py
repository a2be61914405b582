"""The gait sensitivity norm (fowalk.robustness.gsn): the H2 norm against its series and
closed form, the linearised map against the closed-form and finite-difference multipliers,
and the predicted indicator variances against walkers on random ground."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fowalk.robustness.gsn import GSNStatus, gait_sensitivity, gsn_monte_carlo, h2_norm


# -- h2_norm ------------------------------------------------------------------------------
def test_h2_norm_scalar_closed_form():
    # v+ = a v + b e, g = c v + d e: Var g = d^2 + c^2 Var v, Var v = b^2 / (1 - a^2)
    a, b, c, d = 0.7, 0.3, 2.0, 0.5
    exact = math.sqrt(d**2 + c**2 * b**2 / (1 - a**2))
    # the Lyapunov solve is exact up to rounding
    assert h2_norm(a, b, c, d) == pytest.approx(exact, rel=1e-13)


def test_h2_norm_equals_truncated_impulse_response_sum():
    rng = np.random.default_rng(7)
    n, m, p = 5, 3, 4
    A = rng.standard_normal((n, n))
    A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))  # spectral radius 0.9
    B, C, D = rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))
    total, Ak = np.sum(D**2), np.eye(n)
    for _ in range(2000):  # ||C A^k B|| ~ 0.9^k k^(n-1): below 1e-80 after 2000 terms
        total += np.sum((C @ Ak @ B) ** 2)
        Ak = A @ Ak
    # series and Lyapunov solve agree to rounding of the sum (2000 terms)
    assert h2_norm(A, B, C, D) == pytest.approx(math.sqrt(total), rel=1e-10)


@pytest.mark.parametrize("a", [1.0, -1.0, 1.3])
def test_h2_norm_of_an_unstable_map_is_an_error(a):
    with pytest.raises(ValueError, match="max \\|eig\\|"):
        h2_norm(np.diag([0.5, a]), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)))


def test_h2_norm_shapes_are_checked():
    with pytest.raises(ValueError, match="shapes do not fit"):
        h2_norm(np.eye(2) * 0.5, np.ones((3, 1)), np.ones((1, 2)), np.zeros((1, 1)))


# -- the rimless wheel: closed-form multiplier ----------------------------------------
def _rimless():
    from fowalk.models import rimless_wheel as rw

    return rw, rw.Params()  # slope 0.08 rad, 8 spokes, l = 1 m


def test_rimless_wheel_map_has_the_closed_form_multiplier():
    from fowalk.stability.floquet import fd_multipliers
    from fowalk.stability.orbits import find_orbit

    rw, p = _rimless()
    r = gait_sensitivity(p)
    assert r.status is GSNStatus.OK and r.fp == "n/a"
    mu = np.abs(r.multipliers)
    # (theta, omega) after the impact: theta is set by the impact (an exact zero) and
    # omega's multiplier is cos^2(2 alpha) (McGeer 1990); finite differences at eps 1e-5
    # with rtol 1e-11 resolve it to ~1e-9 (measured 1.4e-11)
    assert mu[0] == pytest.approx(rw.closed_form(p)["multiplier"], abs=1e-8)
    assert mu[1] < 1e-8
    # the same multiplier as the project's own finite-difference method (another step
    # study, the section coordinate omega only)
    fd = fd_multipliers(find_orbit(p))
    assert mu[0] == pytest.approx(float(np.max(np.abs(fd.multipliers))), abs=1e-8)
    assert r.max_abs_multiplier == pytest.approx(mu[0])
    assert r.norm == pytest.approx(math.sqrt(sum(v**2 for v in r.per_indicator.values())))


def test_bad_arguments_are_named_errors():
    _, p = _rimless()
    with pytest.raises(ValueError, match="fp = 'sideways'"):
        gait_sensitivity(p, fp="sideways")
    with pytest.raises(ValueError, match="push_phase = 1.5"):
        gait_sensitivity(p, push_phase=1.5)
    with pytest.raises(ValueError, match="inputs"):
        gait_sensitivity(p, inputs=("wind",))
    with pytest.raises(ValueError, match="indicators"):
        gait_sensitivity(p, indicators=("heel_off",))


def test_bslip_energy_family_is_unstable():
    from fowalk.model.params import preset

    r = gait_sensitivity(preset("bslip"))
    # the conservative bslip's gaits form a family in the energy: one multiplier is 1
    assert r.status is GSNStatus.UNSTABLE and r.norm is None
    assert r.max_abs_multiplier == pytest.approx(1.0, abs=1e-6)
    assert "max |lambda|" in r.message and "energy" in r.message
    assert r.to_dict()["status"] == "unstable"


# -- the walker: the map's multipliers are the Floquet multipliers -----------------------
@pytest.mark.parametrize("fp", ["on", "frozen"])
def test_walker_map_multipliers_equal_floquet_multipliers(fp):
    from fowalk.model.params import preset
    from fowalk.stability import multipliers
    from fowalk.stability.orbits import find_orbit

    p = preset("case2")
    r = gait_sensitivity(p, fp=fp, inputs=("push",))
    assert r.status is (GSNStatus.OK if fp == "on" else GSNStatus.UNSTABLE), r.message
    ours = np.sort(np.abs(r.multipliers))[::-1]
    orbit = find_orbit(p)
    for method in ("saltation", "fd"):
        # saltation: flow Jacobians and saltation matrices, no differencing of strides
        # (independent); fd: the project's finite differences on the plain section
        ref = multipliers(orbit, method=method, feedback=fp == "on")
        theirs = np.sort(np.abs(ref.multipliers))[::-1]
        # the chart adds d and three memory entries, which add exact zeros; compare the
        # multipliers above the structural-zero tolerance (1e-6, fowalk.stability.results)
        big = theirs[theirs > 1e-6]
        # central differences at eps 1e-5, rtol 1e-11 resolve a multiplier to ~1e-7
        # (measured 4e-8 against the saltation product on case 2); 1e-6 is the bound
        np.testing.assert_allclose(ours[: big.size], big, atol=1e-6, err_msg=method)
        assert np.all(ours[big.size :] < 1e-6)
    if r.status is GSNStatus.UNSTABLE:
        assert r.norm is None and f"{r.max_abs_multiplier:.6g}" in r.message
        assert r.max_abs_multiplier > 1.0
    else:
        assert r.norm > 0


def test_rimless_wheel_push_column_follows_energy_and_impact():
    from fowalk.sim.api import simulate

    rw, p = _rimless()
    r = gait_sensitivity(p, inputs=("push",), push_phase=0.25)
    assert r.status is GSNStatus.OK
    # the state at the push, from the gait's post-impact state
    tp = 0.25 * r.baseline["step_time"]
    y0 = np.array([*r.v0, 0.0])
    run = simulate(p, y0, 0, duration=tp, rtol=1e-12, atol=1e-12, sample_dt=tp)
    th, om = run.y_final[0], run.y_final[1]
    a, g_l = math.pi / p.n_spokes, p.gravity_mps2 / p.leg_length_m
    # a push dv changes omega by dv cos(theta) / l; energy to the strike at gamma + alpha:
    # om_-^2 = om^2 + 2 g/l (cos theta - cos(gamma + alpha)); the impact scales by cos 2a
    om_minus = math.sqrt(om**2 + 2 * g_l * (math.cos(th) - math.cos(p.slope_rad + a)))
    expected = math.cos(2 * a) * (om / om_minus) * math.cos(th) / p.leg_length_m
    k = r.coordinates.index("OMEGA")
    # central differences at 1e-5 m/s of strides at rtol 1e-11: ~1e-8 absolute
    assert r.B[k, 0] == pytest.approx(expected, abs=1e-7)
    assert abs(r.B[r.coordinates.index("THETA"), 0]) < 1e-8  # the impact sets theta


# -- Monte Carlo: walkers on random ground against the predicted variances ---------------
def _check_agrees(chk, k=3.0):
    # each walker's mean squared deviation over its iterations, averaged over independent
    # walkers: the standard error is their spread / sqrt(N); a linear prediction that is
    # right lies within 3 of them (0.3 % of checks fail by chance per indicator)
    assert chk.falls == 0, chk.message
    for name, z in chk.z_scores.items():
        if chk.predicted[name] == 0.0:
            # no first-order response (the rimless wheel's step length along the slope is
            # the spoke chord minus O(h^2)): what is left is second order in sigma
            assert math.sqrt(chk.simulated[name]) < 10 * chk.sigma**2, name
            continue
        assert abs(z) <= k, (name, chk.predicted[name], chk.simulated[name], chk.stderr[name])


@pytest.mark.slow
def test_case2_variances_match_the_prediction():
    from fowalk.model.params import preset

    p = preset("case2")
    r = gait_sensitivity(p, fp="on")
    assert r.status is GSNStatus.OK and "ground_l" in r.inputs, r.message
    chk = gsn_monte_carlo(p, r, sigma=1e-3, n_walkers=200, n_steps=12, seed=5)
    assert set(chk.predicted) == {"stride_time", "stride_length", "speed"}
    _check_agrees(chk)


def test_rimless_wheel_ground_column_is_the_step_closed_form():
    rw, p = _rimless()
    r = gait_sensitivity(p, inputs=("ground",))
    assert r.status is GSNStatus.OK and r.inputs == ("ground",), r.message
    om = rw.closed_form(p)["omega_star"]
    a = math.pi / p.n_spokes
    # ground input e: the next foothold e higher, i.e. a drop h = -e (step_down's h)
    h = 1e-4
    dstep = -(rw.step_down(p, om, h) - rw.step_down(p, om, -h)) / (2 * h)
    # the strike angle gamma + alpha + asin(h cos(gamma) / (2 l sin(alpha))) moves with
    # the drop, and the new stance spoke is 2 alpha behind it
    dtheta = -math.cos(p.slope_rad) / (2 * p.leg_length_m * math.sin(a))
    i_om, i_th = r.coordinates.index("OMEGA"), r.coordinates.index("THETA")
    # both are central differences (closed form at 1e-4: ~1e-9 truncation; strides at
    # 1e-5 with rtol 1e-11: ~1e-7)
    assert r.B[i_om, 0] == pytest.approx(float(dstep), abs=1e-6)
    assert r.B[i_th, 0] == pytest.approx(dtheta, abs=1e-6)


def test_rimless_wheel_variances_match_the_prediction():
    _, p = _rimless()
    r = gait_sensitivity(p)
    assert r.status is GSNStatus.OK and "ground" in r.inputs, r.message
    # 1 mm height changes: second-order effects ~ (1 mm / 0.1 m)^2 of the variance, far
    # below the 10 % standard error of 400 walkers
    chk = gsn_monte_carlo(p, r, sigma=1e-3, n_walkers=400, n_steps=20, seed=11)
    assert set(chk.predicted) == {"step_time", "step_length", "speed"}
    _check_agrees(chk)
