"""Mean first-passage time of the models on uneven ground: the Monte Carlo on the batch
engine against the Markov chain on a meshed section (Byl & Tedrake 2009), the walks'
independence of their blocks, and the resumable curve."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fowalk.models import rimless_wheel
from fowalk.robustness import mfpt as mfpt_mod
from fowalk.robustness.markov import markov_mfpt
from fowalk.robustness.mfpt import (
    MFPTFileError,
    MFPTStatus,
    mfpt_monte_carlo,
    read_mfpt,
    run_mfpt,
)
from fowalk.sim.engine import simulate_batch

#: The rimless wheel of 8 spokes on a slope of 0.08 rad (Drake's default) on a random-walk
#: profile of 6 mm steps: an MFPT of about 240 steps (inside the 50-500 of a test that both
#: methods resolve: enough falls within a few thousand steps, a chain far from absorbing
#: at once).
WHEEL = rimless_wheel.Params(slope_rad=0.08)
SIGMA = 0.006


def _wheel_step_map(params):
    """``x' = f(x, h)`` of the wheel from the batch engine, one step per (x, h): ``x`` is
    the post-impact spoke rate referred to the flat ground's post-impact angle
    ``theta_0 = gamma - alpha`` by the stance energy ``omega^2 / 2 + (g / l) cos(theta)``
    (conserved in stance, so the referred rate and the step height of the next foothold
    fix the next impact); NaN where the step falls (rolls back before its strike), 0 where
    it lands but the next stance cannot get back to ``theta_0`` (that step falls)."""
    a = math.pi / params.n_spokes
    th0 = params.slope_rad - a
    g_l = params.gravity_mps2 / params.leg_length_m

    def step(x, h):
        y0 = np.column_stack([np.full(x.size, th0), x, np.zeros(x.size)])
        b = simulate_batch(params, y0, n_strides=1, n_jobs=2, ground=h[:, None])
        th, om = b.section_states[:, 1, 0], b.section_states[:, 1, 1]
        x2 = om**2 + 2.0 * g_l * (np.cos(th) - math.cos(th0))
        return np.where(b.outcomes == 0, np.sqrt(np.maximum(x2, 0.0)), np.nan)

    return step


def test_wheel_one_step_map_engine_against_closed_form():
    """The chain's one-step map from the batch engine equals ``rimless_wheel.step_map``
    (energy through the stance and the impact law) on a grid of rates and step heights,
    falls included (1e-8 rad/s: the engine's event location at rtol 1e-9)."""
    x = np.repeat(np.linspace(0.6, 2.4, 19), 9)
    h = np.tile(np.linspace(-0.03, 0.03, 9), 19)
    engine = _wheel_step_map(WHEEL)(x, h)
    closed = rimless_wheel.step_map(WHEEL, x, h)
    np.testing.assert_array_equal(np.isnan(engine), np.isnan(closed))
    assert np.isnan(closed).any() and np.isfinite(closed).any()
    np.testing.assert_allclose(engine, closed, rtol=0.0, atol=1e-8, equal_nan=True)


@pytest.mark.slow
def test_wheel_markov_mfpt_within_the_monte_carlo_interval():
    """The chain's exact MFPT from the gait's state lies in the Monte Carlo's 95 % interval
    (1000 walkers, cap 3000 steps: about 1000 falls, +-6 %). The chain is converged in its
    mesh: halving the spacing (4e-4 rad/s; the error is first order in it, 12 % at 5e-3)
    moves it by under 1.5 %, a quarter of that interval. Built on the engine's one-step map
    instead of the closed form it is the same chain (to 1e-6), and it is close to its
    lambda2 form (|lambda3| ~ cos^2(2 alpha) = 0.5 << lambda2)."""
    w_star = rimless_wheel.closed_form(WHEEL)["omega_star"]

    def closed(x, h):
        return rimless_wheel.step_map(WHEEL, x, h)

    def mesh(n):
        # fine where the metastable states are (0.79-1.33 rad/s), and 0: where a step lands
        # whose next stance stalls (below 0.7 rad/s every state falls at the next step, the
        # speed to vault the stance foot being omega_1 = 0.975 rad/s)
        return np.concatenate([[0.0], np.linspace(0.7, 1.5, n)])

    fine = markov_mfpt(closed, mesh(4001), SIGMA, start=w_star)
    chain = markov_mfpt(closed, mesh(2001), SIGMA, start=w_star)
    coarse = markov_mfpt(closed, mesh(401), SIGMA, start=w_star)
    engine = markov_mfpt(_wheel_step_map(WHEEL), mesh(401), SIGMA, start=w_star)
    assert fine.outside < 1e-9  # the mesh holds (almost) every state the chain reaches
    assert abs(chain.mfpt_fundamental / fine.mfpt_fundamental - 1.0) < 0.015
    assert abs(engine.mfpt_fundamental / coarse.mfpt_fundamental - 1.0) < 1e-6
    assert fine.lambda3 < 0.6 < fine.lambda2
    assert abs(fine.mfpt_lambda2 / fine.mfpt_fundamental - 1.0) < 0.05
    est = mfpt_monte_carlo(WHEEL, SIGMA, fp="n/a", n_walkers=1000, max_steps=3000, seed=1,
                           terrain="walk", n_jobs=2)  # fmt: skip
    assert est.status is MFPTStatus.OK and est.falls > 500
    lo, hi = est.interval
    assert 50 < est.mfpt < 500
    assert lo <= fine.mfpt_fundamental <= hi, (est.message, fine.mfpt_fundamental)


def test_walks_do_not_depend_on_their_block():
    """Walker i's ground comes from its own spawn key: walkers 4..9 of a run of 10 are the
    walks of a run of 6 that starts at walker 4."""
    kw = dict(fp="n/a", max_steps=300, seed=5, terrain="walk", n_jobs=1)
    all10 = mfpt_monte_carlo(WHEEL, 0.008, n_walkers=10, **kw)
    part = mfpt_monte_carlo(WHEEL, 0.008, n_walkers=6, first_walker=4, **kw)
    np.testing.assert_array_equal(part.steps, all10.steps[4:])
    np.testing.assert_array_equal(part.fell, all10.fell[4:])
    assert all10.falls > 0  # the check compares falls, not only walks that reach the cap


def test_flat_ground_does_not_fell_the_wheel():
    """sigma = 0 is flat ground: the stable gait walks to the cap (a lower bound only)."""
    est = mfpt_monte_carlo(WHEEL, 0.0, fp="on", n_walkers=5, max_steps=50, n_jobs=1)
    assert est.status is MFPTStatus.NO_FALLS and est.fp == "n/a"
    np.testing.assert_array_equal(est.steps, 50)


@pytest.mark.slow
def test_run_mfpt_resumes_without_recomputing(tmp_path, monkeypatch):
    """A curve written to a file; walks marked unfinished are the only ones a rerun
    computes, and the rerun's estimates equal the first run's; a rerun with other
    settings is refused."""
    from fowalk.sweeps.gridfile import write_dataset

    out = tmp_path / "wheel.nc"
    kw = dict(n_walkers=20, max_steps=200, seed=3, backend="serial", block=5, terrain="walk",
              n_jobs=1)  # fmt: skip
    first = run_mfpt(WHEEL, (0.006, 0.01), out=out, **kw)
    assert set(first) == {("n/a", 0.006), ("n/a", 0.01)}
    ds = read_mfpt(out)
    assert int(ds["done"].sum()) == 40
    ds["done"].values[:, :, 10:15] = 0
    write_dataset(out, ds)
    seen = []
    walk = mfpt_mod.walk_block

    def counting(start, sigma, walkers, **k):
        seen.append((sigma, tuple(int(w) for w in walkers)))
        return walk(start, sigma, walkers, **k)

    monkeypatch.setattr(mfpt_mod, "walk_block", counting)
    again = run_mfpt(WHEEL, (0.006, 0.01), out=out, **kw)
    assert sorted(seen) == [(0.006, tuple(range(10, 15))), (0.01, tuple(range(10, 15)))]
    for key, est in first.items():
        np.testing.assert_array_equal(again[key].steps, est.steps)
        assert again[key].mfpt == est.mfpt
    with pytest.raises(MFPTFileError, match="max_steps"):
        run_mfpt(WHEEL, (0.006, 0.01), out=out, **{**kw, "max_steps": 100})


@pytest.mark.slow
def test_case2_walks_on_flat_and_uneven_ground():
    """Case 2 with foot placement on: flat ground (sigma 0) never fells it within the cap;
    on 10 mm Gaussian footholds the walks are censored or fall, never a solver failure."""
    from fowalk.model.registry import preset

    p = preset("case2")
    flat = mfpt_monte_carlo(p, 0.0, fp="on", n_walkers=4, max_steps=40, n_jobs=2)
    assert flat.status is MFPTStatus.NO_FALLS
    np.testing.assert_array_equal(flat.steps, 40)
    rough = mfpt_monte_carlo(p, 0.01, fp="on", n_walkers=8, max_steps=100, n_jobs=2)
    assert rough.status in (MFPTStatus.OK, MFPTStatus.NO_FALLS)
    assert "solver failure" not in rough.message
