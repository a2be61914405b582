"""The atlas point: the gait of a set of readings at an imposed speed, its multipliers with
and without foot placement, its admissibility; failures as statuses."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from fowalk.atlas import FROZEN_READINGS, AtlasPoint, PointStatus, evaluate_point
from fowalk.continuation.gaits import GaitProblem, prepare_gait
from fowalk.maps.section import Section
from fowalk.model.params import ParameterError, preset
from fowalk.model.registry import model_of
from fowalk.util import dumps

# The claim table (``fowalk floquet --json``), case 2 at the preset's own gait: mean speed,
# max|lambda| with feedback and with foot placement frozen (finite differences).
CASE2_SPEED = 1.1953345079064999
CASE2_MAX = 0.5282738010567503
CASE2_FROZEN_MAX = 1.3141629300574669
# Two finite-difference multiplier sets of one orbit differ by the FD error: below 3e-7 at
# the default step against the saltation product on case 2 (fowalk.continuation.gaits
# module doc); the orbits themselves agree to the Newton tolerance (1e-10). 1e-6 is that
# error with a margin of 3.
FD_TOL = 1e-6


def _mod(lam) -> float:
    return float(np.abs(lam).max())


def test_case2_own_gait_against_continuation_start_and_claim_table():
    c2 = preset("case2")
    pt = evaluate_point(c2)
    assert pt.status is PointStatus.OK, pt.message
    assert pt.settings == () and pt.set_pairs() == []
    assert pt.speed_mps == pytest.approx(1.2, rel=1e-9)
    # the continuation start at 1.2 m/s (continue_gait's own start, with the speed held by
    # fp_offset_m): the same orbit, so the same multipliers to the FD error
    prob, x0, p0, _ = prepare_gait(c2, "ka_ss_Nmprad", 450.0, free="fp_offset_m", speed=1.2)
    ev = prob.evaluate(x0, p0, jacobian=False)
    assert prob.names == pt.names
    np.testing.assert_allclose(pt.x, x0, rtol=0, atol=1e-8)
    assert _mod(pt.multipliers) == pytest.approx(_mod(np.linalg.eigvals(ev.map_jacobian)),
                                                 abs=FD_TOL)  # fmt: skip
    assert pt.frozen_max_modulus == pytest.approx(
        _mod(np.linalg.eigvals(ev.frozen_jacobian)), abs=FD_TOL)  # fmt: skip
    # a known fact of case 2: its toe pulls the ground with 0.43 BW in foot-flat
    assert "no_pulling_contact" in pt.admissibility.failed
    assert pt.admissibility["no_pulling_contact"].value == pytest.approx(-0.43, abs=0.01)
    assert not pt.admissible
    # at the claim table's own speed the gait is the preset's (fp_offset_m = 0)
    own = evaluate_point(c2, speed=CASE2_SPEED)
    assert own.free_value == pytest.approx(0.0, abs=1e-9)
    assert own.max_modulus == pytest.approx(CASE2_MAX, abs=FD_TOL)
    assert own.frozen_max_modulus == pytest.approx(CASE2_FROZEN_MAX, abs=FD_TOL)
    assert own.frozen_reading == "com" and set(own.frozen_multipliers) == set(FROZEN_READINGS)
    assert own.feedback_stable and not own.frozen_stable
    json.loads(dumps(own.to_dict()))


def test_other_frozen_readings_equal_a_full_evaluation_under_that_reading():
    c2 = preset("case2")
    pt = evaluate_point(c2)
    assert pt.ok, pt.message
    for reading in ("stance-foot", "leg-angle"):
        # an independent path: the whole gait problem built with that reading
        other = dataclasses.replace(c2, fp_frozen_reading=reading, fp_offset_m=pt.free_value)
        sec = Section.from_model(model_of(other), pt.section["name"], other,
                                 **pt.section["options"])  # fmt: skip
        prob = GaitProblem(other, "mass_kg", free="fp_offset_m", speed=1.2, rechart=False,
                           section=sec)  # fmt: skip
        ev = prob.evaluate(pt.x, c2.mass_kg, jacobian=False)
        assert prob.names == pt.names and np.max(np.abs(ev.residual)) < 1e-9
        # the reading does not change the map with feedback ...
        assert _mod(np.linalg.eigvals(ev.map_jacobian)) == pytest.approx(pt.max_modulus,
                                                                          abs=1e-12)  # fmt: skip
        # ... only the frozen map, computed here at the same orbit
        assert _mod(np.linalg.eigvals(ev.frozen_jacobian)) == pytest.approx(
            _mod(pt.frozen_multipliers[reading]), abs=1e-12)  # fmt: skip
    # the readings freeze different things: the frozen maps differ
    mods = [_mod(pt.frozen_multipliers[r]) for r in FROZEN_READINGS]
    assert min(abs(mods[i] - mods[j]) for i in range(3) for j in range(i)) > 1e-3


def test_seeded_neighbour_equals_the_homotopy_from_the_preset():
    c2 = preset("case2")
    a = evaluate_point(dataclasses.replace(c2, foot_length_m=0.25, ka_ss_Nmprad=450.0))
    assert a.ok, a.message
    assert a.set_pairs() == ["foot_length_m=0.25", "ka_ss_Nmprad=450.0"]
    target = dataclasses.replace(c2, foot_length_m=0.252, ka_ss_Nmprad=450.0)
    seeded = evaluate_point(target, seed=a)
    fresh = evaluate_point(target)
    assert seeded.ok and fresh.ok
    assert "seed" in seeded.message and "homotopy from preset" in fresh.message
    # two paths to one gait: equal to the Newton tolerance (1e-10 scaled) times the scales
    np.testing.assert_allclose(seeded.x, fresh.x, rtol=0, atol=1e-8)
    assert seeded.frozen_max_modulus == pytest.approx(fresh.frozen_max_modulus, abs=FD_TOL)
    assert seeded.params() == target
    # Newton alone (no homotopy after it): the same gait
    alone = evaluate_point(target, seed=a, fallback="newton")
    np.testing.assert_array_equal(alone.x, seeded.x)


def test_point_foot_preset():
    pf = preset("point-foot")
    pt = evaluate_point(pf, preset="point-foot")
    assert pt.ok, pt.message
    assert pt.speed_mps == pytest.approx(1.2, rel=1e-9)
    a = pt.admissibility
    for name in ("no_pulling_contact", "heel_off", "pushoff_angle"):
        assert a[name].ok is None
    assert a["toe_off"].ok is not None
    assert math.isnan(pt.human["heel_off_pct"])
    # the lift-off instant from the stance monitors, the human measures from the same ones
    assert pt.human["toe_off_pct"] == pytest.approx(
        100 * pt.monitors["stance_l_s"] / pt.period_s * 0.5
        + 100 * pt.monitors["stance_r_s"] / pt.period_s * 0.5, rel=1e-12)  # fmt: skip
    assert set(pt.frozen_multipliers) == set(FROZEN_READINGS)
    assert pt.max_modulus < 1.0


def test_a_failing_point_is_a_status_not_a_traceback():
    c2 = preset("case2")
    pt = evaluate_point(c2, speed=5.0)  # no walking gait of case 2 at 5 m/s
    assert isinstance(pt, AtlasPoint)
    assert pt.status in (PointStatus.NO_GAIT, PointStatus.FELL, PointStatus.FAILED)
    assert pt.message and pt.status.message
    assert pt.admissibility is None and not pt.admissible
    assert math.isnan(pt.max_modulus) and not pt.feedback_stable and not pt.frozen_stable
    d = json.loads(dumps(pt.to_dict()))
    assert d["status"] == pt.status.value and d["admissibility"] is None
    # a seed that does not help: the point still ends in a status
    again = evaluate_point(c2, speed=5.0, seed=pt)
    assert again.status is pt.status


@pytest.mark.parametrize(
    ("kw", "field"),
    [({"preset": "case9"}, "preset"), ({"free": "fp_feedback"}, "free"),
     ({"speed": -1.0}, "speed"), ({"engine": "warp"}, "engine"),
     ({"frozen_readings": ("com", "hip")}, "frozen_readings"),
     ({"fallback": "anything"}, "fallback")],
)  # fmt: skip
def test_bad_arguments_are_named_errors(kw, field):
    with pytest.raises(ParameterError, match=field):
        evaluate_point(preset("case2"), **kw)


def test_the_two_homotopies_reach_one_gait():
    # At the preset's offset then along it to the speed, or with the speed held along the
    # path: two paths to the 1.2 m/s gait of case 2 with a 32 deg push-off.
    from fowalk.atlas import point as P
    from fowalk.stability.orbits import guess_section

    c2 = preset("case2")
    target = dataclasses.replace(c2, pushoff_angle_deg=32.0)
    ctx = P._Context(target, "case2", "fp_offset_m", 1.2, "fast", FROZEN_READINGS)
    sec, z0 = guess_section(c2, None)
    ends = []
    for hold in (False, True):
        x, names, s = ctx.homotopy(c2, {"pushoff_angle_deg": 32.0}, sec, z0, sec.names,
                                   hold_speed=hold)  # fmt: skip
        if not hold:
            # the speed drifts at the fixed offset (more than the 1 % Newton takes directly)
            i = names.index("fp_offset_m")
            assert x[i] == c2.fp_offset_m
            x, names, s, note = ctx.restore_speed(x, names, s)
            assert note is None
        ends.append(ctx.finish(s, x, names, "a path"))
    a, b = ends
    assert a.speed_mps == pytest.approx(1.2, rel=1e-9) and b.speed_mps == pytest.approx(
        1.2, rel=1e-9
    )
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-8)  # the Newton tolerance, scaled
    assert a.max_modulus == pytest.approx(b.max_modulus, abs=FD_TOL)
    assert a.frozen_max_modulus == pytest.approx(b.frozen_max_modulus, abs=FD_TOL)


def test_own_frozen_reading_always_computed():
    pt = evaluate_point(preset("case2"), speed=CASE2_SPEED, frozen_readings=("stance-foot",))
    assert list(pt.frozen_multipliers) == ["stance-foot", "com"]
    assert pt.frozen_max_modulus == pytest.approx(CASE2_FROZEN_MAX, abs=FD_TOL)
