"""What times the stance stiffness: the clock-phase profiles or the contact phases.

``stiffness_timing_blend`` ``c`` mixes the two schedules' values (``docs/model.md`` §1 and
§4): ``c = 0`` is the clock-phase profile of the stance phase, ``c = 1`` the paper's
finite-state machine (touchdown values in the loading double support, stance values in
single support, push-off values from heel-off, each held constant within its phase).
Checked here: the end points bit for bit against the profile and against Table 1's knot
values read off the contact phase by hand; the other leg's contact changes nothing at
``c = 0``; and, on walks with the contact-phase switches, the energy ledger (the switches
release stored spring energy at the events, booked by the resets) and the agreement of
the two engines.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from fowalk.model.backend import build
from fowalk.model.equations import FLAT, N_PHYS, STANCE, SWING, TOE, S, slot
from fowalk.model.params import P, preset
from fowalk.model.walker import walking_start
from fowalk.sim.api import simulate
from fowalk.sim.measures import stride_measures

PY = build("python")


def _states(n: int, seed: int = 3) -> list[list[float]]:
    """Random stance-like states: mass above the feet, small velocities, both legs' slots."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        y = np.zeros(len(S))
        y[S.X] = rng.uniform(-0.2, 0.2)
        y[S.Y] = rng.uniform(0.85, 1.0)
        y[S.VX], y[S.VY] = rng.uniform(0.5, 1.5), rng.uniform(-0.3, 0.3)
        for leg in (0, 1):
            y[slot(leg, 0)] = rng.uniform(-0.35, 0.1)
            y[slot(leg, 1)] = rng.uniform(0.0, 0.6)
            y[slot(leg, 2)] = rng.uniform(-0.3, 0.3)
        out.append(list(y))
    return out


PAIRS = [
    (c, o)
    for c, o in itertools.product((FLAT, TOE, STANCE), (SWING, FLAT, TOE, STANCE))
    if (c == STANCE) == (o == STANCE) or o == SWING
]


def test_default_is_the_clock_profile():
    # c = 0 (every preset's default): the stiffness, its rate, the damping and the ankle
    # stiffness are the clock-phase profiles bit for bit, whatever the contacts, and the
    # stance-leg forces do not depend on the other leg's contact.
    p = preset("case2")
    assert p.stiffness_timing_blend == 0.0
    pv = p.vector()
    for y, t in zip(_states(40), np.linspace(0.0, 2.3, 40), strict=True):
        for leg in (0, 1):
            k0, dk0, b0 = PY.leg_stiffness(t, pv, leg)
            ka0 = PY.ankle_stiffness(t, pv, leg)
            for c, o in PAIRS:
                assert PY.stance_stiffness(t, y, pv, leg, c, o) == (k0, dk0, b0)
                assert PY.stance_ankle_stiffness(t, y, pv, leg, c, o) == ka0
                assert PY.stance_leg(t, y, pv, leg, c, o) == PY.stance_leg(t, y, pv, leg, c)


def _table(pv):
    return {
        "td": (pv[P.K_TD], pv[P.Z_TD], pv[P.KA_TD]),
        "ss": (pv[P.K_SS], pv[P.Z_SS], pv[P.KA_SS]),
        "po": (pv[P.K_PO], pv[P.Z_PO], pv[P.KA_SS]),
    }


def _expected_phase(t, pv, leg, c, o) -> str:
    """The contact phase read off by hand from the paper's phases (Fig. 6)."""
    if c == TOE:
        return "po"  # push-off from own heel-off
    if o == SWING:
        return "ss"  # single support
    if o == TOE:
        return "td"  # double-support push-off of the other leg: this one is loading
    # both feet down: the leading leg is in the first half of its stance phase
    sigma = (t / pv[P.T] + pv[P.PHASE0] + 0.5 * leg + 0.25) % 1.0 - 0.25
    leading = sigma < 0.25
    if leading:
        return "td"
    return "po" if c == STANCE else "ss"


@pytest.mark.parametrize("name", ["case2", "case3", "point-foot"])
def test_full_blend_is_the_contact_phase_table(name):
    # c = 1: Table 1's values of the leg's contact phase, bit for bit, with no rate
    # (constant within a phase), at clock phases where the clock profile differs.
    p = dataclasses.replace(preset(name), stiffness_timing_blend=1.0, startup_profiles="own")
    pv = p.vector()
    tab = _table(pv)
    m = pv[P.M]
    seen = set()
    for y, t in zip(_states(60, seed=5), np.linspace(0.0, 2.3, 60), strict=True):
        for leg in (0, 1):
            for c, o in PAIRS:
                if (c == STANCE) != (name == "point-foot"):
                    continue
                ph = _expected_phase(t, pv, leg, c, o)
                seen.add(ph)
                k_, z_, ka_ = tab[ph]
                k, dk, b = PY.stance_stiffness(t, y, pv, leg, c, o)
                ka = PY.stance_ankle_stiffness(t, y, pv, leg, c, o)
                assert (k, dk, ka) == (k_, 0.0, ka_), (c, o, ph)
                assert b == 2.0 * z_ * np.sqrt(k_ * m)
    assert seen == {"td", "ss", "po"}


def _kka(t, y, pv, c, o):
    """``(k, dk, b, k_a)`` of the left leg."""
    return (*PY.stance_stiffness(t, y, pv, 0, c, o), PY.stance_ankle_stiffness(t, y, pv, 0, c, o))


def test_blend_in_between_is_the_mix():
    # 0 < c < 1: (1 - c) clock + c table for k, zeta and k_a; the rate is the clock
    # part's only. Rounding of three products and a sum: 1e-12 relative.
    p0 = preset("case2")
    c = 0.3
    pv0 = p0.vector()
    pv1 = dataclasses.replace(p0, stiffness_timing_blend=1.0).vector()
    pvc = dataclasses.replace(p0, stiffness_timing_blend=c).vector()
    for y, t in zip(_states(20, seed=7), np.linspace(0.1, 2.0, 20), strict=True):
        for cc, o in PAIRS:
            if cc == STANCE:
                continue
            a0, a1, ac = (_kka(t, y, v, cc, o) for v in (pv0, pv1, pvc))
            for i in (0, 3):
                assert ac[i] == pytest.approx((1 - c) * a0[i] + c * a1[i], rel=1e-12)
            assert ac[1] == pytest.approx((1 - c) * a0[1], rel=1e-12, abs=1e-9)


def _walk(c: float, engine: str, duration: float = 12.0):
    p0 = dataclasses.replace(preset("case2"), stiffness_timing_blend=c)
    p, t0, y0, m0 = walking_start(p0)
    return simulate(p, y0, m0, engine=engine, t0=t0, duration=duration, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("c", [0.5, 1.0])
def test_ledger_closes_with_contact_phase_switches(c):
    # The contact-phase values jump at the events (the other leg's lift-off, own
    # heel-off): the stored spring energy jumps with k, and the reset books the jump as
    # released energy. Without that booking a stride would miss about
    # dk (Ld - L)^2 / 2 ~ 5000 N/m x (0.05 m)^2 / 2 ~ 6 J, i.e. a residual near 1e-2 of
    # the energy scale; the tolerance 1e-6 is test_steady_gait's for the clock profiles.
    # (At c = 1 this start falls after about ten strides; the ledger is per stride.)
    r = _walk(c, "reference")
    sm = stride_measures(r)
    assert len(sm) >= 5
    worst = max(s.ledger_residual for s in sm)
    assert worst < 1e-6
    # the switches do release energy: beyond the clock profiles' releases at the lift-offs
    # (1.0 J per stride on this walk); measured 17 J (c = 0.5) and 29 J (c = 1)
    base = max(abs(s.E_released_J) for s in stride_measures(_walk(0.0, "reference")))
    assert max(abs(s.E_released_J) for s in sm) > base + 5.0  # J


def test_engines_agree_with_contact_phase_switches():
    # The compiled and the reference engine take the same steps up to rounding
    # (docs/performance.md); the bench agreement on the default walk is 2.2e-10 in the
    # state and 3.1e-11 s in the event times; 1e-9 (m, m/s, s) in the dynamic entries and
    # 1e-9 s here allow for the rounding growing along the transient from the mid-stride
    # start (measured: 7e-12 and 2e-12 s). The ledger quadratures W_*/IMP_* (tens to
    # thousands of J or N s) are compared relative: 1e-8 (measured 3.4e-10, W_KMOD).
    a = _walk(0.5, "reference", 6.0)
    b = _walk(0.5, "fast", 6.0)
    assert [(e.name, e.leg) for e in a.events] == [(e.name, e.leg) for e in b.events]
    ta = np.array([e.t for e in a.events])
    tb = np.array([e.t for e in b.events])
    assert np.max(np.abs(ta - tb)) < 1e-9
    ya, yb = a.y[-1], b.y[-1]
    assert np.max(np.abs(ya[:N_PHYS] - yb[:N_PHYS])) < 1e-9
    np.testing.assert_allclose(ya[N_PHYS:], yb[N_PHYS:], rtol=1e-8, atol=0.0)


@pytest.mark.parametrize("fp", ["on", "off"])
def test_methods_agree_on_the_contact_phase_gait(fp):
    # At c = 1 the field jumps at the other leg's lift-off and at own heel-off (the
    # stiffness switches): the saltation product must carry the jump of f across those
    # events. Its multipliers against finite differences of the stride map and against
    # multiple shooting, on the 1.2 m/s gait that continuation from case 2 reaches
    # (fp_offset_m -0.0019706 m, `fowalk continue --toward stiffness_timing_blend=1`):
    # agreement 1e-6, the tolerance test_cli.py uses for the claim table's rows.
    from fowalk.stability import method_agreement
    from fowalk.stability.orbits import find_orbit

    p = dataclasses.replace(
        preset("case2"), stiffness_timing_blend=1.0, fp_offset_m=-0.001970581714996719
    )
    # from the branch end's fixed point (strobe section: y, vx, vy, heel_l_rel, tau_r,
    # angle0_r); a walk from the starts falls at c = 1 (the gait is unstable when frozen)
    z0 = np.array([0.95432134, 1.12706877, -0.62578404, -0.15732753, 0.28509168, -0.54852459])
    orbit = find_orbit(p, "strobe", z0, engine="fast")
    assert orbit.converged
    agr = method_agreement(orbit, feedback=(fp == "on"), engine="fast")
    d = agr.to_dict()
    assert d["method_agreement"] < 1e-6
    # measured max |mu|: 0.41393 with feedback, 1.68331 with frozen placement
    mm = agr.results["fd"].to_dict()["max_modulus"]
    assert mm == pytest.approx(0.41393 if fp == "on" else 1.68331, abs=1e-4)
