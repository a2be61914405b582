"""Basins of models that are not the walker, through the generic sweep (the default
section and axes of the model, the compiled batch engine and the reference engine): the
rimless wheel against its closed-form step map (McGeer 1990; Coleman, Chatterjee & Ruina
1997; :func:`fowalk.models.rimless_wheel.closed_form`), and the simplest walker's two
classifications (at its stride events and at its section crossings) against each other."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fowalk.model.registry import get_model
from fowalk.models import rimless_wheel as rw
from fowalk.sim.results import Outcome
from fowalk.stability.orbits import find_orbit
from fowalk.sweeps import basins
from fowalk.sweeps.storage import read_basin


def _step(p, w: float) -> float:
    """The closed-form step map ``omega_{n+1} = cos(2 alpha) sqrt(omega_n^2 + 4 (g / l)
    sin(alpha) sin(gamma))`` (energy over one step; module docstring of rimless_wheel)."""
    a = math.pi / p.n_spokes
    k = 4.0 * p.gravity_mps2 / p.leg_length_m * math.sin(a) * math.sin(p.slope_rad)
    return math.cos(2.0 * a) * math.sqrt(w * w + k)


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_rimless_wheel_basin_over_omega(engine, tmp_path):
    p = get_model("rimless-wheel").preset()
    cf = rw.closed_form(p)
    w_star, w_1 = cf["omega_star"], cf["omega_1"]
    lo, hi = 0.5 * w_1, 2.5 * w_star
    K = 30
    out = tmp_path / "wheel.nc"
    spec = basins.BasinSpec(axes=("OMEGA",), grid=9, strides=K, limits=((lo, hi),),
                            engine=engine, tol=1e-6)  # fmt: skip
    s = basins.run_sweep(spec, p, out=out, backend="serial").summary
    assert s["axes"] == ["OMEGA"] and s["grid"] == [9] and s["complete"]
    ds = read_basin(out)
    omega = ds["OMEGA"].values
    cls = ds["outcome"].values
    # the sweep's orbit is the closed-form fixed point: Newton's residual on the map
    # (default tolerance) is far below 1e-8 rad/s, the step map's own error ~1e-11
    assert abs(float(ds["orbit_z"].values[0]) - w_star) < 1e-8
    # below the vault speed omega_1 the hub cannot pass over the stance foot: the wheel
    # rocks back onto its rear spoke (the model's "fell" guard rolled_back)
    below = omega < w_1
    assert below.any()
    assert (cls[below] == basins.C_FELL).all()
    assert (ds["failure"].values[below] == list(Outcome).index(Outcome.FELL)).all()
    # above it every start rolls on and converges: after K steps of the contraction
    # (multiplier cos^2(2 alpha) = 0.5) it is within tol = 1e-6 rad/s of omega*
    conv = cls == basins.C_CONVERGED
    assert (conv == ~below).all()
    for w0, d in zip(omega[conv], ds["distance"].values[conv], strict=True):
        w = w0
        for _ in range(K):
            w = _step(p, w)
        # the distance is |omega_K - omega*| of the last stride event (heel strike);
        # the closed-form iterate gives it to the integration error: rtol 1e-9 per step,
        # contracted by 0.5 per step, ~2e-9 rad/s (measured < 1e-9); tolerance 1e-8
        assert abs(d - abs(w - w_star)) < 1e-8
        assert d <= 1e-6  # rad/s, the sweep's tol


@pytest.mark.slow  # the orbit search and 2 x 25 walks of 10 steps (reference engine): ~20 s
def test_simplest_walker_stride_events_agree_with_section_crossings():
    """The two classifications of a basin walk the same heel strikes: at the stride events
    of one run (the default, via the stride-event reference) and at the heel-strike
    section's crossings, one return at a time (the reference of the section's own
    crossing). Same classes, and the same distances to the integration error."""
    from fowalk.sweeps.basin_cells import walk_cells
    from fowalk.sweeps.basin_setup import _reference_crossing, prepare

    p = get_model("simplest-walker").preset()
    orbit = find_orbit(p, "heel_strike", engine="reference")
    assert orbit.converged, orbit.message
    spec = basins.BasinSpec(axes=("THETA", "THETA_DOT"), grid=5, strides=10, engine="reference",
                            span=(0.002, 0.002))  # fmt: skip
    setup = prepare(spec, p, orbit)
    assert setup.ref["kind"] == "stride_event"
    ev = setup.evaluator()
    cells = np.arange(spec.n_cells)
    a = ev(cells)
    task = dict(ev.task, ref=_reference_crossing(setup.eff_params, orbit.z, orbit.section))
    b = walk_cells(task, ev.states(cells))
    assert np.array_equal(a["outcome"], b["outcome"])
    assert (a["outcome"] == basins.C_CONVERGED).sum() >= 5  # the test sees converged cells
    conv = a["outcome"] == basins.C_CONVERGED
    # the crossing walk restarts the integrator at every heel strike, the stride-event walk
    # does not: both at rtol 1e-9 (the sweep's), 10 steps of a contracting map (|lambda|
    # 0.59); tolerance 1e-7 rad, rad/s, far below the sweep's tol 1e-3
    assert np.abs(a["distance"][conv] - b["distance"][conv]).max() < 1e-7
