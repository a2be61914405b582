"""The push-off foot-angle shape ``pushoff_shape`` (kappa): a time warp of the quintic
smoothstep, ``s(u + kappa u (1 - u))``.

Checked: kappa = 0 is today's smoothstep bit for bit (every backend's arithmetic, and the
runtime foot angle); every shape of the admitted range starts and ends at rest at 0 and 1
and rises monotonically (the paper's Fig. 5 trajectory is a rise from flat to theta_po in
t_po); the returned slope is the derivative (against central differences); kappa > 0 is
ahead of the smoothstep everywhere; a stride with a shape other than 0 agrees between the
compiled and the reference engines.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fowalk.maps.returnmap import stride_map
from fowalk.model.backend import build
from fowalk.model.params import ParameterError, preset
from fowalk.stability.orbits import find_orbit

_py = build("python")
_np = build("numpy")


def test_zero_shape_is_the_smoothstep_bit_for_bit():
    rng = np.random.default_rng(3)
    u = np.concatenate([rng.uniform(-0.5, 1.5, 2000), [0.0, 1.0, 0.5, -0.0]])
    for x in u:
        assert _py.pushoff_profile(float(x), 0.0) == _py.smoothstep5(float(x))
    s, ds = _np.pushoff_profile(u, 0.0)
    s0, ds0 = _np.smoothstep5(u)
    assert np.array_equal(s, s0) and np.array_equal(ds, ds0)
    # the runtime foot angle of the presets (pushoff_shape = 0) is theta_po s5(tau / t_po)
    pv = preset("case2").vector()
    p = preset("case2")
    t_po = p.pushoff_duration_frac * p.stride_time_s
    for tau in rng.uniform(0.0, 0.4, 200):
        s5, ds5 = _py.smoothstep5(tau / t_po)
        th, dth = _py.foot_angle(float(tau), pv)
        assert th == math.radians(p.pushoff_angle_deg) * s5
        assert dth == math.radians(p.pushoff_angle_deg) * ds5 / t_po


@pytest.mark.parametrize("kappa", [-1.0, -0.5, 0.3, 1.0])
def test_every_shape_rises_from_rest_to_the_final_angle(kappa):
    assert _py.pushoff_profile(0.0, kappa) == (0.0, 0.0)
    assert _py.pushoff_profile(1.0, kappa) == (1.0, 0.0)
    assert _py.pushoff_profile(1.7, kappa) == (1.0, 0.0)  # held after t_po
    u = np.linspace(0.0, 1.0, 2001)
    s, ds = _np.pushoff_profile(u, kappa)
    # monotone up to rounding: where the slope is ~0 (kappa = 1 near u = 1) the
    # polynomial's rounding (a few ulps of 1, 2.2e-16 each) shows
    assert np.all(ds >= 0.0) and np.all(np.diff(s) >= -1e-14)
    assert s.min() >= 0.0 and s.max() <= 1.0 + 1e-14  # rounding, as above


@pytest.mark.parametrize("kappa", [-0.8, 0.0, 0.6])
def test_slope_is_the_derivative(kappa):
    u = np.linspace(0.01, 0.99, 99)
    h = 1e-6
    fd = (_np.pushoff_profile(u + h, kappa)[0] - _np.pushoff_profile(u - h, kappa)[0]) / (2 * h)
    # central differences: truncation h^2 |s'''| / 6 (|s'''| <= ~200 here) plus rounding
    # 1e-16 / h: below 1e-8 together
    assert np.max(np.abs(fd - _np.pushoff_profile(u, kappa)[1])) < 1e-8


def test_positive_shape_rotates_earlier():
    u = np.linspace(0.0, 1.0, 101)[1:-1]
    early = _np.pushoff_profile(u, 0.5)[0]
    late = _np.pushoff_profile(u, -0.5)[0]
    base = _np.smoothstep5(u)[0]
    assert np.all(early > base) and np.all(late < base)


def test_shape_range_is_validated():
    with pytest.raises(ParameterError, match="pushoff_shape"):
        dataclasses.replace(preset("case2"), pushoff_shape=1.5)


def test_engines_agree_on_a_shaped_stride():
    """Compiled and reference engines on one stride under kappa = 0.5 (the change reaches
    the field in push-off; the stride differs from the smoothstep's)."""
    orbit = find_orbit(preset("case2"))
    assert orbit.converged, orbit.message
    shaped = dataclasses.replace(orbit.params, pushoff_shape=0.5)
    fast = stride_map(orbit.z, shaped, orbit.section, engine="fast")
    ref = stride_map(orbit.z, shaped, orbit.section, engine="reference")
    base = stride_map(orbit.z, orbit.params, orbit.section, engine="fast")
    assert fast.on_section and ref.on_section, (fast.message, ref.message)
    # 1e-8: the engines' agreement on a stride at rtol 1e-11 (docs/performance.md: the
    # bench's state agreement is 2e-10 over many strides)
    assert np.max(np.abs(fast.z - ref.z)) < 1e-8
    assert np.max(np.abs(fast.z - base.z)) > 1e-4  # the shape does change the stride
