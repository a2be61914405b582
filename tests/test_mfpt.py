"""Mean first-passage time: the censored-walk estimators on data of known law, and the
Markov-chain MFPT on a chain of known absorption time."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fowalk.model.params import ParameterError
from fowalk.robustness.markov import markov_mfpt
from fowalk.robustness.mfpt import MFPTStatus, estimate_survival, garwood_interval


def _geometric_walks(p: float, n: int, cap: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """Walks that fall on each step with probability ``p``: steps completed (capped) and
    whether they fell. ``rng.geometric`` counts trials up to the first failure."""
    trials = rng.geometric(p, size=n)
    fell = trials <= cap
    return np.where(fell, trials - 1, cap), fell


def test_mle_and_interval_on_a_geometric_law():
    """Constant hazard p = 1/200, heavy censoring (cap 300): the MLE R / F is 1 / p within
    its interval, and the interval is a few standard errors wide."""
    p, cap = 1.0 / 200.0, 300
    steps, fell = _geometric_walks(p, 4000, cap, np.random.default_rng(1))
    est = estimate_survival(steps, fell, sigma=0.01, fp="on", max_steps=cap)
    assert est.status is MFPTStatus.OK
    assert est.falls == int(fell.sum()) and est.censored == 4000 - est.falls
    lo, hi = est.interval
    assert lo < 1.0 / p < hi
    # the MLE's relative standard error is 1/sqrt(F) (Poisson): within 3 of them
    assert abs(est.mfpt * p - 1.0) < 3.0 / math.sqrt(est.falls)


def test_interval_coverage_on_geometric_laws():
    """Over 400 independent experiments of 100 walkers (cap 200, MFPT 100), the 95 %
    interval covers the true MFPT in 95 % of them, within the binomial spread of 400
    trials (sd 1.1 %: +-3.3 % is three of them; the Garwood interval is conservative,
    so the upper side is allowed to 99.5 %)."""
    rng = np.random.default_rng(7)
    p, cap = 0.01, 200
    cover = 0
    for _ in range(400):
        steps, fell = _geometric_walks(p, 100, cap, rng)
        lo, hi = estimate_survival(steps, fell, sigma=0.0, fp="on", max_steps=cap).interval
        cover += lo <= 1.0 / p <= hi
    assert 0.917 <= cover / 400 <= 0.995


def test_garwood_closed_forms():
    """chi2 with 2 degrees of freedom has quantile -2 ln(1 - q): with no fall the lower MFPT
    bound is R / ln(40); with one fall the upper bound is R / -ln(0.975)."""
    R = 1234.0
    lo, hi = garwood_interval(0, R)
    assert lo == pytest.approx(R / math.log(40.0), rel=1e-12)
    assert hi == math.inf
    assert garwood_interval(1, R)[1] == pytest.approx(R / -math.log(0.975), rel=1e-12)


def test_no_falls_gives_a_lower_bound():
    est = estimate_survival(np.full(50, 100), np.zeros(50, bool), sigma=0.0, fp="on",
                            max_steps=100)  # fmt: skip
    assert est.status is MFPTStatus.NO_FALLS
    assert est.mfpt == pytest.approx(5000.0 / math.log(40.0), rel=1e-12)
    assert est.interval[1] == math.inf
    assert np.all(est.survival == 1.0)
    d = est.to_dict()
    assert d["interval"][1] is None and d["status"] == "no_falls"
    json.dumps(d, allow_nan=False)  # valid JSON


def test_kaplan_meier_follows_the_geometric_survival():
    """S(n) = (1 - p)^n lies in the pointwise 95 % band at every step checked, and the
    Kaplan-Meier curve without censoring is the empirical survival fraction."""
    p, cap = 0.02, 150
    steps, fell = _geometric_walks(p, 3000, cap, np.random.default_rng(3))
    est = estimate_survival(steps, fell, sigma=0.0, fp="on", max_steps=cap)
    for n in (10, 50, 100, 150):
        i = np.searchsorted(est.survival_t, n, side="right") - 1
        assert est.survival_lo[i] <= (1 - p) ** n <= est.survival_hi[i]
    # no censoring before the cap: S(n) is the fraction that completed n steps
    i = np.searchsorted(est.survival_t, 40, side="right") - 1
    assert est.survival[i] == pytest.approx(np.mean(steps >= 40), abs=1e-12)
    assert est.to_dict()["status"] == "ok"


def test_bad_input_is_named():
    with pytest.raises(ParameterError, match="shapes"):
        estimate_survival([1, 2], [True], sigma=0.0, fp="on", max_steps=3)
    with pytest.raises(ParameterError, match="negative"):
        estimate_survival([-1], [True], sigma=0.0, fp="on", max_steps=3)
    with pytest.raises(ParameterError, match="level"):
        estimate_survival([1], [True], sigma=0.0, fp="on", max_steps=3, level=1.0)


def _random_walk(n: int):
    """The symmetric +-1 walk on 1..n-1, falling at 0 and n: the sign of the input picks
    the step (an even number of input nodes is symmetric about 0, so each side weighs
    exactly 1/2)."""

    def step(x, h):
        y = x + np.sign(h)
        return np.where((y <= 0) | (y >= n), np.nan, y)

    return step, np.arange(1.0, n)


def test_markov_random_walk_absorption_time():
    """Gambler's ruin: from x the walk is absorbed after x (n - x) steps on average; the
    transient matrix's eigenvalues are cos(pi k / n), the largest cos(pi / n) (its
    bipartite mirror has the same modulus, so lambda3 = lambda2 here)."""
    n = 20
    step, mesh = _random_walk(n)
    r = markov_mfpt(step, mesh, 1.0, n_quad=10, start=7.0)
    x = mesh
    np.testing.assert_allclose(r.per_state, x * (n - x), rtol=1e-10)  # solve(): round-off
    assert r.mfpt_fundamental == pytest.approx(7.0 * 13.0, rel=1e-10)
    assert r.lambda2 == pytest.approx(math.cos(math.pi / n), rel=1e-12)
    assert r.lambda3 == pytest.approx(math.cos(math.pi / n), rel=1e-10)
    # from the quasi-stationary distribution (sin(pi x / n)) the fall time is geometric:
    # phi (I - Q)^-1 1 = 1 / (1 - lambda2) exactly
    qsd = np.sin(np.pi * x / n)
    np.testing.assert_allclose(r.quasi_stationary, qsd / qsd.sum(), rtol=1e-8)
    assert r.quasi_stationary @ r.per_state == pytest.approx(r.mfpt_lambda2, rel=1e-10)
    assert r.outside == 0.0
    # the fall boundary (h = 0) is found by 40 halvings of the node spacing 4/3 sigma:
    # 1.2e-12 sigma, times the normal density 0.4 at 0
    assert r.fall_probability[0] == pytest.approx(0.5, abs=1e-12)


def test_markov_interpolates_between_mesh_points():
    """A deterministic drift x' = x + 0.5 on a mesh of spacing 1 from 0 to 10, falling
    beyond 10: linear interpolation splits each step between two mesh points; from 0
    exactly 21 steps are attempted (x reaches 10.5 > 10 on the 21st) for the exact map,
    and the chain's mean absorption time is within a step of that (it is a diffusion
    around the drift, with the same mean position)."""

    def step(x, h):
        y = x + 0.5 + 0.0 * h
        return np.where(y > 10.0 + 1e-12, np.nan, y)

    r = markov_mfpt(step, np.arange(0.0, 11.0), 1.0, n_quad=4, start=0.0)
    assert abs(r.mfpt_fundamental - 21.0) < 1.0
    with pytest.raises(ParameterError, match="mesh"):
        markov_mfpt(step, [0.0, 0.0, 1.0], 1.0)
    with pytest.raises(ParameterError, match="start"):
        markov_mfpt(step, np.arange(0.0, 11.0), 1.0, start=12.0)
    with pytest.raises(ParameterError, match="sigma"):
        markov_mfpt(step, np.arange(0.0, 11.0), 0.0)


def test_bad_walk_settings_are_named():
    """Checked before any gait is solved or walk run."""
    from fowalk.models import rimless_wheel
    from fowalk.robustness.mfpt import mfpt_monte_carlo, run_mfpt

    p = rimless_wheel.Params()
    with pytest.raises(ParameterError, match="sigma"):
        run_mfpt(p, [0.01, -0.1], backend="serial")
    with pytest.raises(ParameterError, match="n_walkers"):
        mfpt_monte_carlo(p, 0.01, n_walkers=0)
    with pytest.raises(ParameterError, match="max_steps"):
        mfpt_monte_carlo(p, 0.01, max_steps=0)
    with pytest.raises(ParameterError, match="backend"):
        run_mfpt(p, [0.01], backend="threads")
    with pytest.raises(ParameterError, match="block"):
        run_mfpt(p, [0.01], block=0)
    with pytest.raises(ParameterError, match="fp"):
        mfpt_monte_carlo(p, 0.01, fp="frozen")  # the wheel has no placement to freeze
    with pytest.raises(ParameterError, match="terrain"):
        mfpt_monte_carlo(p, 0.01, terrain="hilly")
