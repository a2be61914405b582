"""Sections, return map, orbit, finite-difference multipliers and basin of a model that is
not the walker: the rimless wheel (closed forms of McGeer 1990 and Coleman, Chatterjee &
Ruina 1997, :func:`fowalk.models.rimless_wheel.closed_form`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fowalk.maps.returnmap import stride_map
from fowalk.maps.section import make_section, strobe_section, valid_sections
from fowalk.model.registry import get_model
from fowalk.models import rimless_wheel as rw
from fowalk.stability import Status, multipliers
from fowalk.stability.orbits import find_orbit
from fowalk.sweeps import basins


@pytest.fixture(scope="module")
def wheel():
    p = get_model("rimless-wheel").preset()
    return p, rw.closed_form(p)


@pytest.fixture(scope="module")
def orbit(wheel):
    p, _ = wheel
    # Newton to 1e-13 on the residual: with |lambda| = cos^2(2 alpha) = 0.5 (n = 8) the
    # fixed point is then within 1e-13 / (1 - 0.5) of the map's own
    o = find_orbit(p, "heel_strike", tol=1e-13, rtol=1e-12, engine="reference")
    assert o.converged, o.message
    return o


def test_sections_come_from_the_model(wheel):
    p, _ = wheel
    assert valid_sections(p) == ("heel_strike",)
    sec = make_section(p)
    assert sec.names == ("OMEGA",) and sec.dim == 1 and sec.event == "heel_strike"
    assert sec.model.mode(sec.mode).name == "ROLL"
    t, y, mode = sec.lift(np.array([1.2]))
    assert sec.from_state(y, t)[0] == 1.2  # the chart is the state entry itself: exact
    with pytest.raises(ValueError, match="no stroboscopic section"):
        strobe_section(p)


def test_one_step_is_the_closed_form_map(wheel):
    # omega_{n+1} = cos(2 alpha) sqrt(omega_n^2 + 4 (g/l) sin(alpha) sin(gamma)) (energy over
    # one step); the integration (rtol 1e-12) and the event location (1e-13 s) give ~1e-11
    p, cf = wheel
    a = math.pi / p.n_spokes
    k = 4.0 * p.gravity_mps2 / p.leg_length_m * math.sin(a) * math.sin(p.slope_rad)
    for w in (0.9 * cf["omega_star"], 1.3 * cf["omega_star"]):
        m = stride_map(np.array([w]), p, make_section(p), rtol=1e-12, engine="reference")
        assert m.ok, m.message
        assert abs(m.z[0] - math.cos(2 * a) * math.sqrt(w * w + k)) < 1e-10


def test_orbit_is_the_closed_form_fixed_point(wheel, orbit):
    _, cf = wheel
    # omega* = cot(2 alpha) sqrt(4 (g/l) sin(alpha) sin(gamma)); brief tolerance 1e-10 (the
    # map's own error is ~1e-11, see above)
    assert abs(orbit.z[0] - cf["omega_star"]) < 1e-10
    assert orbit.section.name == "heel_strike"


def test_fd_multiplier_is_cos2_2alpha(wheel, orbit):
    _, cf = wheel
    r = multipliers(orbit, method="fd", rtol=1e-12, engine="reference")
    assert r.ok, r.message
    # central differences of a smooth 1-D map: truncation h^2 |P'''| / 6 (~5e-10 at
    # h = 1e-4, measured) and integration noise at most ~ rtol / h (1e-12 / 1e-5 = 1e-7 at
    # the step the study picks, 1e-5; measured error 3e-12). Tolerance 1e-7, that bound.
    assert abs(r.multipliers[0].real - cf["multiplier"]) < 1e-7
    assert r.multipliers[0].imag == 0.0
    assert r.spread < 1e-7  # neighbouring steps agree within the same bound


def test_no_feedback_is_a_named_status(orbit):
    # the wheel declares no freeze(): switching its feedback off is not available
    r = multipliers(orbit, method="fd", feedback=False, engine="reference")
    assert r.status is Status.NOT_AVAILABLE and not r.ok
    assert "no feedback" in r.message and "rimless-wheel" in r.message


def test_basin_over_omega_converges_to_omega_star(wheel, orbit):
    # a 1-D basin over the post-impact speed, through the generic sweep (reference engine):
    # below omega_1 the wheel rocks back (fell), above it every start rolls to omega*
    p, cf = wheel
    lo, hi = 0.5 * cf["omega_1"], 2.5 * cf["omega_star"]
    spec = basins.BasinSpec(axes=("OMEGA",), grid=(7,), strides=25, limits=((lo, hi),),
                            engine="reference", tol=1e-6)  # fmt: skip
    res = basins.run_sweep(spec, p, orbit=orbit, backend="serial")
    ds = res.dataset
    cls = ds["outcome"].values
    omega = ds["OMEGA"].values
    # the multiplier is 0.5: after 25 steps a start 2 rad/s off is 2 * 0.5^25 ~ 6e-8 rad/s
    # away, inside tol = 1e-6 rad/s
    conv = cls == basins.C_CONVERGED
    assert conv.any() and (cls[omega < cf["omega_1"]] == basins.C_FELL).all()
    assert (cls[omega > 1.05 * cf["omega_1"]] == basins.C_CONVERGED).all()
    assert np.all(ds["distance"].values[conv] <= 1e-6)  # rad/s, the sweep's tol
    assert res.summary["fp"] == "on" and res.summary["done_cells"] == 7


def test_event_section_in_another_mode_is_named():
    # the walker's case 2 lands its left foot in double support (both feet flat): a
    # touchdown section declared for a swinging right leg is refused with the walk's mode,
    # and guess_section builds the section of that mode from the model's factory
    from fowalk import preset
    from fowalk.model.equations import FLAT, SWING
    from fowalk.model.walker import encode
    from fowalk.stability.orbits import SectionModeMismatch, guess_section, initial_guess

    p = preset("case2")
    wrong = make_section(p, "touchdown", right=SWING)
    with pytest.raises(SectionModeMismatch, match="FLAT_FLAT") as info:
        initial_guess(p, wrong, start="standing")
    assert info.value.mode == encode((FLAT, FLAT))
    sec, z0 = guess_section(p, "touchdown")
    assert sec.mode == info.value.mode and z0.shape == (sec.dim,)


def test_basin_cells_in_threads_are_the_serial_cells(wheel, orbit):
    # every walk is independent and deterministic: two threads give the same arrays, bit
    # for bit
    p, cf = wheel
    spec = basins.BasinSpec(axes=("OMEGA",), grid=(4,), strides=5, engine="reference",
                            limits=((0.5 * cf["omega_1"], 2.0 * cf["omega_star"]),))  # fmt: skip
    one = basins.run_sweep(spec, p, orbit=orbit, backend="serial").dataset
    two = basins.run_sweep(spec, p, orbit=orbit, backend="serial", threads=2).dataset
    for v in ("outcome", "failure", "speed", "distance", "period", "strides_done"):
        assert np.array_equal(one[v].values, two[v].values, equal_nan=True), v
