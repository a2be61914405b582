"""Which forward velocity the placement law reads: ``fp_velocity_reading`` (instantaneous,
liftoff) and ``fp_velocity_blend`` w between them.

The paper's law is "based on the mass velocity" without saying when it is read. Checked:
the default reads the instantaneous velocity and nothing else, bit for bit (the swing
leg's anchor slot, which holds the lift-off sample under the other reading, plays no
part, and the CasADi graphs do not depend on it, so their Jacobians round as before); at
each touchdown under the lift-off reading the target is the law at that leg's lift-off
velocity; the blend's end point is the lift-off reading; saltation, finite differences and
shooting agree on the lift-off gait.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fowalk.maps.returnmap import stride_map
from fowalk.maps.section import make_section
from fowalk.model.backend import build
from fowalk.model.equations import S, slot
from fowalk.model.params import P, ParameterError, preset
from fowalk.model.registry import model_of
from fowalk.stability.casadi_model import casadi_event, graph_zeros
from fowalk.stability.orbits import find_orbit

_py = build("python")


@pytest.fixture(scope="module")
def liftoff_gait():
    """Case 2 under the lift-off reading at 1.2 m/s. The preset's offset c = 0 does not
    reach a gait there; 0.0402 m is the offset that holds the speed (design_gait along the
    blend 0 -> 1 from today's gait gave 0.04023 m)."""
    base = find_orbit(preset("case2"))
    assert base.converged, base.message
    p = dataclasses.replace(preset("case2"), fp_velocity_reading="liftoff", fp_offset_m=0.0402)
    sec = make_section(p, "strobe")
    assert "vlo_r" in sec.names  # the sample is a coordinate of the section
    # guess: today's orbit with the right leg's last lift-off speed on it
    run = stride_map(base.z, base.params, base.section, keep=True).result
    v_lo = [float(e.y_before[S.VX]) for e in run.events if e.name == "toe_off" and e.leg == 1]
    orbit = find_orbit(p, sec, np.append(base.z, v_lo[-1]))
    assert orbit.converged, orbit.message
    return orbit


def _perturbed(orbit) -> np.ndarray:
    z = np.array(orbit.z, dtype=float)
    z[list(orbit.section.names).index("vx")] *= 1.005
    return z


def test_velocity_blend_needs_instantaneous_reading():
    with pytest.raises(ParameterError, match="fp_velocity_blend"):
        dataclasses.replace(preset("case2"), fp_velocity_reading="liftoff", fp_velocity_blend=1.0)


def test_default_reads_the_instantaneous_velocity_only():
    rng = np.random.default_rng(11)
    for name in ("case1", "case2", "case3", "point-foot"):
        p = preset(name)
        pv = p.vector()
        for _ in range(200):
            y = np.zeros(len(S))
            y[S.X], y[S.Y], y[S.VX] = rng.uniform(-1, 1), rng.uniform(0.8, 1.0), rng.uniform(0, 2)
            y[slot(0, 0)], y[slot(1, 0)] = rng.uniform(-1, 1, 2)
            t, leg = rng.uniform(0, 10), int(rng.integers(2))
            dx = _py.placement_target(t, y, pv)
            assert _py.placement_target_of(t, y, pv, leg) == dx  # exact: same operations
            y2 = y.copy()
            y2[slot(leg, 0)] = rng.uniform(-5, 5)  # the swing leg's anchor slot
            assert _py.placement_target_of(t, y2, pv, leg) == dx
            assert _py.swing_target(t, y2, pv, leg) == _py.swing_target(t, y, pv, leg)
            assert _py.reset_liftoff(t, y2, pv, leg, 2)[0] == y2[slot(leg, 0)]


def test_default_graphs_do_not_read_the_swing_anchor():
    """At weight 0 CasADi sees the weight as the constant 0, so the touchdown's reset does
    not depend on the landing leg's anchor slot (the sparsity, hence the rounding, of its
    Jacobian is that without the reading); at a weight > 0 it does."""
    p = preset("case2")
    model = model_of(p)
    pv = p.vector()
    flat = (int(P.GROUND_L), int(P.GROUND_R))  # flat ground: the foothold slots are 0 too
    assert graph_zeros(model, pv) == (int(P.FP_V_W), *flat)
    on = dataclasses.replace(p, fp_velocity_blend=0.5).vector()
    assert graph_zeros(model, on) == flat
    mode = int(model.module.Mode.FLAT_SWING)
    ev = casadi_event(model, mode, "touchdown", 1, 0, len(pv))
    col = int(slot(1, 0))
    rows = [int(slot(1, 0)), int(slot(1, 2))]  # the landing anchor and touchdown angle
    sp_off = ev.function(graph_zeros(model, pv)).sparsity_out("R_y")
    sp_on = ev.function(flat).sparsity_out("R_y")
    assert not any(sp_off.has_nz(r, col) for r in rows)
    assert all(sp_on.has_nz(r, col) for r in rows)
    # the numbers: at weight 0.5 the touchdown reads half the sample's sensitivity
    rng = np.random.default_rng(5)
    y = np.zeros(10)
    y[S.X], y[S.Y], y[S.VX] = 0.1, 0.95, 1.2
    y[slot(0, 0)], y[slot(1, 0)], y[slot(1, 1)], y[slot(1, 2)] = -0.2, 1.1, 0.3, -0.3
    t = float(rng.uniform(0.9, 1.0))
    r_off = np.array(ev(t, y, pv)[5])
    r_on = np.array(ev(t, y, on)[5])
    assert np.all(r_off[rows, col] == 0.0) and np.all(r_on[rows, col] != 0.0)


def test_velocity_blend_end_point_is_the_liftoff_reading(liftoff_gait):
    orbit = liftoff_gait
    b = dataclasses.replace(orbit.params, fp_velocity_reading="instantaneous",
                            fp_velocity_blend=1.0)  # fmt: skip
    assert np.array_equal(b.vector(), orbit.params.vector())
    z = _perturbed(orbit)
    za = stride_map(z, orbit.params, orbit.section).z
    zb = stride_map(z, b, orbit.section).z
    assert np.all(np.isfinite(za)) and np.array_equal(za, zb)


def test_liftoff_reading_uses_the_liftoff_velocity(liftoff_gait):
    """At each touchdown the target is the law at the forward velocity of that leg's last
    toe-off, whatever the velocity is at touchdown."""
    orbit = liftoff_gait
    pv = orbit.params.vector()
    m = stride_map(_perturbed(orbit), orbit.params, orbit.section, strides=2, keep=True)
    assert m.on_section, m.message
    v_lo, checked = {}, 0
    for e in m.result.events:
        if e.name == "toe_off":
            v_lo[e.leg] = float(e.y_before[S.VX])  # the velocity is continuous at resets
        if e.name == "touchdown" and e.leg in v_lo:
            y = np.array(e.y_before, dtype=float)
            got = _py.placement_target_of(e.t, y, pv, e.leg)
            assert abs(y[S.VX] - v_lo[e.leg]) > 1e-3  # the two velocities differ
            assert y[slot(e.leg, 0)] == v_lo[e.leg]  # the sample, kept through the swing
            want = _py.placement_law(e.t, v_lo[e.leg], pv)
            assert got == want  # w = 1: (1 - 1) v + 1 v_lo is v_lo exactly
            checked += 1
    assert checked >= 2


def test_methods_agree_on_the_liftoff_gait(liftoff_gait):
    # the lift-off sample is a section coordinate and the touchdown reads it: saltation
    # must carry it through the lift-off reset; agreement 1e-6 with finite differences
    # and shooting, the tolerance test_cli.py uses for the claim table's rows
    from fowalk.stability import method_agreement

    agr = method_agreement(liftoff_gait, feedback=True, engine="fast")
    d = agr.to_dict()
    assert d["method_agreement"] < 1e-6, d
