"""Event sections: left touchdown (clock models) and the bslip apex (reference engine).

Runtime about 30-40 s: a case-2 Newton polish, two saltation products per feedback
setting, one finite-difference Jacobian on the touchdown section per setting, and the
bslip apex orbit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fowalk import preset
from fowalk.maps.returnmap import section_start, stride_map
from fowalk.maps.section import make_section
from fowalk.model.equations import N_PHYS, S
from fowalk.sim.reference import simulate_reference
from fowalk.stability import multipliers, verdict
from fowalk.stability import pairing_distance as _match
from fowalk.stability.orbits import find_orbit, initial_guess, map_jacobian, on_section
from fowalk.stability.results import ENERGY_REASON


def salt_multipliers(orbit, feedback=True):
    return multipliers(orbit, method="saltation", feedback=feedback)


# case-2 fixed point on the strobe section at phase 0.3 (8 digits; Newton polishes it)
Z_STAR = [0.95583532, 1.12984015, -0.56160105, -0.14829878, 0.27849123, -0.54553819]
APEX_Y = 0.970874692  # m, tests/test_bslip.py (symmetric orbit at E = 816 J)


@pytest.fixture(scope="module")
def strobe():
    o = find_orbit(preset("case2"), z0=np.array(Z_STAR))
    assert o.converged, o.message
    return o


@pytest.fixture(scope="module")
def touchdown(strobe):
    o = on_section(strobe, make_section(strobe.params, "touchdown"))
    assert o.converged, o.message
    return o


def test_touchdown_coordinates_are_minimal(touchdown):
    sec = touchdown.section
    # phase is a coordinate; what the touchdown fixes (left heel, timer, angle) is not
    assert sec.names == ("phase_l", "y", "vx", "vy", "heel_r_rel")
    assert set(sec.derived) == {"heel_l_rel", "tau_l", "angle0_l"}
    assert sec.contacts == (1, 1)  # case 2 lands in double support, both feet flat
    # the return time varies and is the clock period only on the orbit (1e-9 s)
    assert abs(touchdown.period_s - touchdown.params.stride_time_s) < 1e-9
    m = stride_map(touchdown.z, touchdown.params, sec)
    assert m.ok and np.max(np.abs(m.z - touchdown.z)) <= 1e-10  # Newton tolerance


def test_touchdown_restart_reproduces_continuation(strobe):
    # Walk two clock periods from the strobe orbit; restart at the first left touchdown
    # from (to_state(z), time from phase_l) alone. The continuation must be the same:
    # events and final state to 1e-9 (both runs at rtol 1e-12).
    p = strobe.params
    sec = make_section(p, "touchdown")
    t0, y0 = section_start(strobe.z, p, strobe.section)
    kw = dict(rtol=1e-12, atol=1e-12, sample_dt=0.5)
    full = simulate_reference(
        p, y0, strobe.section.contacts, t0=t0, duration=2 * p.stride_time_s, **kw
    )
    assert full.ok
    i = next(k for k, e in enumerate(full.events) if e.name == "touchdown" and e.leg == 0)
    e = full.events[i]
    z = sec.coords(e.t, e.y_after)
    n = round(e.t / p.stride_time_s - z[0] + p.clock_phase0)
    t_r = sec.time(n, z)
    assert abs(t_r - e.t) < 1e-9  # s: the phase coordinate gives the crossing time
    y_r = sec.to_state(z, x=e.y_after[S.X])
    # the derived heel position and touchdown angle equal the engine's reset (1e-9 m, rad)
    assert abs(y_r[S.L_ANCHOR] - e.y_after[S.L_ANCHOR]) < 1e-9
    assert abs(y_r[S.L_ANGLE0] - e.y_after[S.L_ANGLE0]) < 1e-9
    rest = simulate_reference(
        p, y_r, sec.contacts, t0=t_r, duration=t0 + 2 * p.stride_time_s - t_r, **kw
    )
    assert rest.ok
    a = [(x.t, x.name, x.leg) for x in full.events[i + 1 :]]
    b = [(x.t, x.name, x.leg) for x in rest.events]
    assert [x[1:] for x in a] == [x[1:] for x in b]
    assert np.max(np.abs(np.subtract([x[0] for x in a], [x[0] for x in b]))) < 1e-9  # s
    assert np.max(np.abs(full.y_final[:4] - rest.y_final[:4])) < 1e-9  # m, m/s


@pytest.mark.parametrize("feedback", [True, False])
def test_multipliers_agree_strobe_and_touchdown(strobe, touchdown, feedback):
    # Nonzero multipliers (|lambda| > 1e-6) are a property of the orbit, not the section.
    # Saltation products on both sections: measured agreement ~1e-8 (the section charts
    # are differentiated by central differences, ~1e-10); tolerance 1e-6.
    a = salt_multipliers(strobe, feedback=feedback).multipliers
    b = salt_multipliers(touchdown, feedback=feedback).multipliers
    a, b = a[np.abs(a) > 1e-6], b[np.abs(b) > 1e-6]
    assert a.size == b.size == 4  # strobe: 6 - 2 structural zeros; touchdown: 5 - 1
    assert _match(a, b) < 1e-6
    # finite differences of the touchdown map itself (step 1e-5, rtol 1e-11: truncation
    # ~1e-8 plus noise ~1e-6 at worst; measured ~2e-7) against the strobe product
    params = touchdown.params
    if not feedback:
        from fowalk.stability.orbits import frozen_placement

        params, _ = frozen_placement(touchdown)
        assert not params.fp_feedback
    J = map_jacobian(touchdown.z, params, touchdown.section, step=1e-5)
    c = np.linalg.eigvals(J)
    c = c[np.abs(c) > 1e-6]
    assert c.size == 4 and _match(a, c) < 1e-6
    expected = 0.528273801 if feedback else 1.314162931  # tests/test_saltation.py
    assert abs(np.abs(b).max() - expected) < 1e-7


@pytest.fixture(scope="module")
def apex():
    p = preset("bslip")
    sec = make_section(p, "apex")
    o = find_orbit(p, sec, initial_guess(p, sec, start="apex"))
    assert o.converged, o.message
    return o


def test_bslip_apex_orbit(apex):
    names = apex.section.names
    z = dict(zip(names, apex.z, strict=True))
    assert names == ("y", "energy", "foot_l_rel")
    assert abs(z["y"] - APEX_Y) < 1e-8  # m: the symmetric orbit of test_bslip
    assert z["energy"] == 816.0  # J: held by Newton (the orbits form an energy family)
    assert abs(z["foot_l_rel"]) < 1e-9  # m: symmetric, the leg is vertical at the apex
    assert 1.1 < apex.speed_mps < 1.2  # m/s
    # restartable: the crossing state rebuilt from (y, E, foot_l_rel) is the engine's
    m = stride_map(apex.z, apex.params, apex.section, keep=True)
    tr = m.result
    y_r = apex.section.to_state(apex.section.coords(tr.t1, tr.y1), x=tr.y1[S.X])
    assert np.max(np.abs(y_r[:5] - tr.y1[:5])) < 1e-9  # x, y, vx, vy, foot (m, m/s)


def test_bslip_multipliers_one_trivial(apex):
    r = salt_multipliers(apex)
    st = verdict(r.multipliers, apex.section)
    # energy is conserved: one multiplier is 1 (variational rtol 1e-12; 1e-6 asked)
    ((k, why),) = [s for s in st.structural if s[1] == ENERGY_REASON]
    assert abs(r.multipliers[k] - 1.0) < 1e-6
    # the energy row of DP is (0, 1, 0) to the integration error
    assert np.max(np.abs(r.jacobian[1] - [0.0, 1.0, 0.0])) < 1e-6
    # finite differences of the apex map agree (step 1e-5 scaled, measured ~1e-8)
    J = map_jacobian(apex.z, apex.params, apex.section, step=1e-5)
    assert _match(np.linalg.eigvals(J), r.multipliers) < 1e-6
    print("bslip apex multipliers", r.multipliers, "nontrivial max", st.max_nonstructural_modulus)


def test_section_choices_are_checked():
    with pytest.raises(ValueError, match="bslip"):
        make_section(preset("bslip"), "touchdown")
    with pytest.raises(ValueError, match="apex section is for the autonomous bslip"):
        make_section(preset("case2"), "apex")
    with pytest.raises(ValueError, match="retraction_m"):
        make_section(dataclasses.replace(preset("bslip"), retraction_m=0.1), "apex")
    sec = make_section(preset("case2"), "touchdown")
    with pytest.raises(ValueError, match="shape"):
        sec.to_state(np.zeros(3))
    assert sec.to_state(np.array([0.0, 0.9, 1.2, -0.4, -0.3])).shape[0] > N_PHYS
