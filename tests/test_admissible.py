"""Admissibility of a gait from its orbit monitors: each criterion at the edges of its limit,
on hand-made monitor dictionaries (no simulation)."""

from __future__ import annotations

import dataclasses
import math

import pytest
from scipy.optimize import brentq

from fowalk.atlas.admissible import (
    BANDS,
    CRITERIA,
    PUSHOFF_ANGLE_TOL_DEG,
    admissibility,
    human_measures,
)
from fowalk.model.equations import smoothstep5
from fowalk.model.params import preset

# A period of 100 s makes every % of the stride an exact binary number of seconds, so the
# band edges are tested exactly (admissibility is a pure function: the period is any number).
T = 100.0


@pytest.fixture(scope="module")
def ankle():
    return preset("case2")


def _monitors(params, **over) -> dict[str, float]:
    """An admissible ankle-model gait: heel-off at 50 %, toe-off at 66 % (a push-off of
    16 s, longer than T_po: the full push-off angle), double support 16 % of the stride."""
    m = {
        "flat_l_s": 50.0, "flat_r_s": 50.0, "pushoff_l_s": 16.0, "pushoff_r_s": 16.0,
        "min_toe_force_l_bw": 0.1, "min_toe_force_r_bw": 0.2,
        "min_clearance_l_m": 0.05, "min_clearance_r_m": 0.04,
        "double_support_s": 16.0, "no_flight_s": 16.0,
    }  # fmt: skip
    m.update(over)
    return m


def test_admissible_gait_all_criteria_hold(ankle):
    a = admissibility(ankle, _monitors(ankle), T)
    assert a.ok and a.failed == () and a.violation == 0.0
    assert tuple(c.name for c in a.criteria) == CRITERIA
    assert all(c.ok is True for c in a.criteria)
    assert a["heel_off"].value == 50.0 and a["toe_off"].value == 66.0


@pytest.mark.parametrize("which", ["heel_off", "toe_off"])
def test_band_edges_are_inclusive(ankle, which):
    lo, hi = BANDS[f"{which}_pct"]
    for edge, inside in ((lo, True), (hi, True), (lo - 0.25, False), (hi + 0.25, False)):
        if which == "heel_off":
            # keep toe-off at 66 % while heel-off moves
            over = {"flat_l_s": edge, "pushoff_l_s": 66.0 - edge}
        else:
            over = {"pushoff_l_s": edge - 50.0}
        a = admissibility(ankle, _monitors(ankle, **over), T)
        assert a[which].ok is inside, (which, edge)
        assert a.ok is inside
        # only the left leg moved: the criterion reports it, the other one is admissible
        assert a[which].value == edge
        # 0.25 % outside a band of width w is a violation 0.25 / w
        assert a[which].violation == pytest.approx(0.0 if inside else 0.25 / (hi - lo))


def test_pulling_toe_at_the_tolerance(ankle):
    strict = dataclasses.replace(ankle, strict_tol_bw=0.0625)
    for force, ok in ((-0.0625, True), (-0.0626, False), (0.0, True)):
        a = admissibility(strict, _monitors(strict, min_toe_force_r_bw=force), T)
        assert a["no_pulling_contact"].ok is ok
        assert a["no_pulling_contact"].value == min(force, 0.1)
    # the default tolerance is 0: any pull fails (case 2 pulls 0.43 BW)
    a = admissibility(ankle, _monitors(ankle, min_toe_force_l_bw=-1e-12), T)
    assert a.failed == ("no_pulling_contact",)


def test_clearance_flight_and_double_support(ankle):
    a = admissibility(ankle, _monitors(ankle, min_clearance_l_m=0.0), T)
    assert a["clearance"].ok
    a = admissibility(ankle, _monitors(ankle, min_clearance_l_m=-1e-9), T)
    assert a.failed == ("clearance",)
    # no_flight > 0 strictly: zero is where double support gives way to flight
    a = admissibility(ankle, _monitors(ankle, no_flight_s=0.0), T)
    assert a.failed == ("no_flight",)
    a = admissibility(ankle, _monitors(ankle, no_flight_s=-2.0), T)
    assert a["no_flight"].violation == pytest.approx(2.0 / (0.01 * T))
    # an absent double-support phase has zero duration
    m = _monitors(ankle)
    del m["double_support_s"]
    a = admissibility(ankle, m, T)
    assert a.failed == ("double_support",)


def test_missing_phase_fails_the_applicable_criterion(ankle):
    m = _monitors(ankle)
    del m["flat_r_s"]
    a = admissibility(ankle, m, T)
    assert a["heel_off"].ok is False and math.isnan(a["heel_off"].value)
    assert a["heel_off"].violation == 1.0
    assert "heel_off" in a.failed and "toe_off" in a.failed


def test_pushoff_angle_at_its_tolerance(ankle):
    t_po = ankle.pushoff_duration_frac * ankle.stride_time_s
    theta = ankle.pushoff_angle_deg
    # the full push-off: the angle is reached exactly
    a = admissibility(ankle, _monitors(ankle, pushoff_l_s=t_po), T)
    assert a["pushoff_angle"].ok and a["pushoff_angle"].value == pytest.approx(theta, abs=1e-12)
    # half of T_po: the quintic smoothstep is 1/2 there (its symmetry s(1 - u) = 1 - s(u))
    a = admissibility(ankle, _monitors(ankle, pushoff_l_s=0.5 * t_po), T)
    assert a["pushoff_angle"].ok is False
    assert a["pushoff_angle"].value == pytest.approx(0.5 * theta, abs=1e-12)
    # the edge: s(u*) = 1 - tol / theta, found independently by a root finder
    u_star = brentq(lambda u: smoothstep5(u)[0] - (1.0 - PUSHOFF_ANGLE_TOL_DEG / theta), 0, 1,
                    xtol=1e-15)  # fmt: skip
    for u, ok in ((u_star + 1e-6, True), (u_star - 1e-6, False)):
        a = admissibility(ankle, _monitors(ankle, pushoff_r_s=u * t_po), T)
        assert a["pushoff_angle"].ok is ok, u


def test_point_foot_criteria_not_applicable():
    pf = preset("point-foot")
    m = {"stance_l_s": 66.0, "stance_r_s": 60.0, "min_clearance_l_m": 0.01,
         "min_clearance_r_m": 0.02, "double_support_s": 13.0, "no_flight_s": 13.0}  # fmt: skip
    a = admissibility(pf, m, T)
    for name in ("no_pulling_contact", "heel_off", "pushoff_angle"):
        assert a[name].ok is None and a[name].violation == 0.0
    assert a["toe_off"].ok and a["toe_off"].value == 60.0  # the leg nearest a band edge
    assert a.ok
    a = admissibility(pf, dict(m, stance_r_s=59.0), T)
    assert a.failed == ("toe_off",) and a["toe_off"].value == 59.0
    h = human_measures(pf, m, T, 1.2)
    assert math.isnan(h["heel_off_pct"]) and math.isnan(h["pushoff_angle_at_toeoff_deg"])
    assert h["toe_off_pct"] == 63.0
    assert h["double_support_pct"] == pytest.approx(26.0)  # 66 + 60 - 100


def test_human_measures(ankle):
    m = _monitors(ankle)
    h = human_measures(ankle, m, 1.0, 1.2)
    # a 1 s stride at 1.2 m/s: two steps of 0.6 m, 120 steps per minute
    assert h["step_length_m"] == pytest.approx(0.6) and h["cadence_spm"] == pytest.approx(120.0)
    h = human_measures(ankle, m, T, 1.2)
    assert h["heel_off_pct"] == 50.0 and h["toe_off_pct"] == 66.0
    # two stances of 66 % in one stride without flight overlap by 2 * 66 - 100 = 32 %
    assert h["double_support_pct"] == pytest.approx(32.0)
    assert h["pushoff_angle_at_toeoff_deg"] == pytest.approx(ankle.pushoff_angle_deg)


def test_to_dict_is_plain_data(ankle):
    from fowalk.util import dumps

    d = admissibility(ankle, _monitors(ankle, min_clearance_r_m=-0.02), T).to_dict()
    assert d["ok"] is False and d["failed"] == ["clearance"]
    assert d["criteria"]["clearance"]["violation"] == pytest.approx(2.0)
    dumps(d)
