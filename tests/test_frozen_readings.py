"""What "fixed foot placement" holds fixed: the readings of ``fp_frozen_reading``.

The paper switches "from foot placement regulation to fixed foot placement" without saying
which quantity is fixed. Each reading is checked by what it must hold at every touchdown of
a perturbed frozen stride (a geometric invariant), by the orbit being a fixed point of its
frozen map (``freeze`` takes each frozen value from the orbit's touchdowns), and by the
blend's end points reproducing the discrete readings exactly.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fowalk.maps.returnmap import stride_map
from fowalk.model.backend import build
from fowalk.model.equations import S, slot
from fowalk.model.params import ParameterError, preset
from fowalk.stability.orbits import find_orbit, frozen_placement

READINGS = ("com", "stance-foot", "leg-angle")
_py = build("python")


@pytest.fixture(scope="module")
def case2():
    """The case-2 gait and its frozen parameters (all three frozen values set)."""
    orbit = find_orbit(preset("case2"))
    assert orbit.converged
    frozen, info = frozen_placement(orbit)
    return orbit, frozen, info


def _perturbed(orbit) -> np.ndarray:
    # a 0.5 % change of the section's forward speed: the strides land elsewhere (2 % makes
    # the leg-angle reading's walker fall within three strides)
    z = np.array(orbit.z, dtype=float)
    z[list(orbit.section.names).index("vx")] *= 1.005
    return z


def test_default_reading_is_the_placement_law():
    """With the default fields the swing target is ``asin(dX/L0)`` bit for bit."""
    rng = np.random.default_rng(7)
    for fb in (True, False):
        p = dataclasses.replace(preset("case2"), fp_feedback=fb)
        pv = p.vector()
        for _ in range(50):
            y = np.zeros(len(S))
            y[S.X], y[S.Y], y[S.VX] = rng.uniform(-1, 1), rng.uniform(0.8, 1.0), rng.uniform(0, 2)
            y[slot(0, 0)], y[slot(1, 0)] = rng.uniform(-1, 1, 2)
            t, leg = rng.uniform(0, 10), int(rng.integers(2))
            want = math.asin(min(max(_py.placement_target(t, y, pv) / p.leg_length_m, -0.95), 0.95))
            assert _py.swing_target(t, y, pv, leg) == want  # exact: same operations


def test_blend_needs_com_reading():
    with pytest.raises(ParameterError, match="fp_frozen_blend"):
        dataclasses.replace(preset("case2"), fp_frozen_reading="leg-angle", fp_frozen_blend=0.5)


def test_blend_end_points_are_the_readings(case2):
    """Blend 0 is the CoM reading and blend 1 the stance-foot reading, stride for stride."""
    orbit, frozen, _ = case2
    z = _perturbed(orbit)
    pairs = [
        (dataclasses.replace(frozen, fp_frozen_blend=0.0), frozen),
        (dataclasses.replace(frozen, fp_frozen_blend=1.0),
         dataclasses.replace(frozen, fp_frozen_reading="stance-foot")),
    ]  # fmt: skip
    for a, b in pairs:
        za = stride_map(z, a, orbit.section).z
        zb = stride_map(z, b, orbit.section).z
        assert np.all(np.isfinite(za))
        # 1e-13: the spec's bound for the stride; the runtime vectors are equal, so exact
        assert np.max(np.abs(za - zb)) <= 1e-13


@pytest.mark.parametrize("reading", READINGS)
def test_orbit_is_a_fixed_point_of_each_frozen_map(case2, reading):
    """``freeze`` sets every reading's value from the orbit, so every frozen map keeps it."""
    orbit, frozen, _ = case2
    p = dataclasses.replace(frozen, fp_frozen_reading=reading)
    m = stride_map(orbit.z, p, orbit.section, engine="reference", rtol=1e-12)
    # 1e-9: the orbit's own Newton residual at rtol 1e-11 is ~1e-11; the frozen values are
    # means over the two touchdowns, which differ by the orbit's asymmetry (~1e-12 m)
    assert np.max(np.abs(m.z - orbit.z)) < 1e-9


@pytest.mark.parametrize("reading", READINGS)
def test_touchdown_invariant_of_each_reading(case2, reading):
    """On perturbed strides each reading lands the foot where its frozen quantity says."""
    orbit, frozen, info = case2
    p = dataclasses.replace(frozen, fp_frozen_reading=reading)
    pv = p.vector()
    m = stride_map(_perturbed(orbit), p, orbit.section, strides=2, keep=True)
    assert m.on_section, m.message
    tds = [e for e in m.result.events if e.name == "touchdown"]
    assert len(tds) >= 3
    moved = []
    for e in tds:
        leg, y = e.leg, np.asarray(e.y_after, dtype=float)
        heel, other = y[slot(leg, 0)], y[slot(1 - leg, 0)]
        x, h = y[S.X], y[S.Y]
        ld = _py.rest_length(e.t, pv, leg)[0]
        if reading == "com":  # heel at L_d/L0 * dX ahead of the mass
            got, want = (heel - x) * p.leg_length_m / ld, p.fp_frozen_dx_m
        elif reading == "stance-foot":  # heel at the frozen step ahead of the other anchor
            got, want = heel - other, p.fp_frozen_step_m
        else:  # touchdown angle (kept in angle0) minus the other leg's angle
            got, want = y[slot(leg, 2)] - math.atan2(other - x, h), p.fp_frozen_interleg_rad
        # 1e-9: the touchdown is located to the event tolerance of the engine (~1e-12 s)
        # and the swing has finished (swing_end_phase 0.85 < touchdown phase), so the
        # angle is the target itself
        assert got == pytest.approx(want, abs=1e-9)
        moved.append((heel - x, heel - other))
    # the perturbation did move the touchdowns: the readings are different maps
    assert np.ptp([mv[0] for mv in moved]) + np.ptp([mv[1] for mv in moved]) > 1e-4
