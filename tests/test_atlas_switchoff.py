"""The switch-off check of an atlas gait (paper Fig. 11)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from fowalk.atlas.point import AtlasPoint, PointStatus
from fowalk.atlas.switchoff import SwitchOffStatus, switch_off_check
from fowalk.model.params import ParameterError, preset
from fowalk.sweeps.switchoff import SETTLE_TOL
from fowalk.util import dumps


def test_bad_input_is_named():
    p = preset("case2")
    with pytest.raises(ParameterError, match="after_s"):
        switch_off_check(p, after_s=0.0)
    with pytest.raises(ParameterError, match="engine"):
        switch_off_check(p, engine="warp")
    with pytest.raises(ParameterError, match="fp_feedback"):
        switch_off_check(dataclasses.replace(p, fp_feedback=False))


def test_point_without_gait_is_a_status():
    nan = math.nan
    pt = AtlasPoint(settings=(), preset="case2", status=PointStatus.NO_GAIT, message="why",
                    free="fp_offset_m", free_value=nan, speed_mps=nan, period_s=nan,
                    x=np.zeros(0), names=(), multipliers=np.zeros(0, complex),
                    frozen_multipliers={}, admissibility=None, human={}, monitors={})  # fmt: skip
    c = switch_off_check(pt)
    assert c.status is SwitchOffStatus.NO_GAIT and not c.passed and "why" in c.message


@pytest.mark.slow
@pytest.mark.parametrize("reading", ["com", "stance-foot"])
def test_case2_frozen_unstable_does_not_pass(reading):
    # Case 2's frozen map has max|lambda| = 1.31 (the claim table): a placement frozen 1 cm
    # off the orbit's value leaves the orbit and does not settle back onto it
    p = dataclasses.replace(preset("case2"), fp_frozen_reading=reading)
    c = switch_off_check(p, before_s=5.0, after_s=40.0)
    assert c.status is SwitchOffStatus.NOT_PASSED, c.message
    assert [b.name for b in c.branches] == ["control", "frozen", "frozen-", "frozen+"]
    control = c.branches[0]
    # the control keeps the feedback: it walks on the orbit (1.1953 m/s, the claim table's
    # case 2 speed) to the experiment's settling tolerance
    assert control.walking and control.settled
    assert control.speed_mps == pytest.approx(1.19533, abs=SETTLE_TOL)
    assert not all(b.walking and b.settled for b in c.branches[2:])
    # at offset 0 the held value is the orbit's own under either reading, so the walk
    # starts on the orbit (~1e-10 off) and leaves it by max|lambda| per stride
    assert c.frozen_reading == reading
    frozen = c.branches[1]
    if reading == "com":
        # max|lambda| = 1.31: ~1e-6 m/s after the 35 strides of 40 s, far below the
        # settling tolerance
        assert frozen.walking and frozen.settled
        assert frozen.speed_mps == pytest.approx(control.speed_mps, abs=SETTLE_TOL)
    else:
        # the stance-foot map's max|lambda| is 2.1 (evaluate_point at 1.2 m/s): from 1e-10 it
        # falls too, but after log(0.1 / 1e-10) / log(0.1 / 0.01) = 9 times as many strides
        # as from 1 cm (measured: 37.8 s against 3.6 and 5.7 s); a held value off by a
        # centimetre or more would fall as early as the offset branches
        last = max(b.fell_after_s for b in c.branches[2:])
        assert not frozen.walking and frozen.fell_after_s >= 3 * last
    d = json.loads(dumps(c.to_dict()))
    assert d["status"] == "not_passed" and d["passed"] is False


@pytest.mark.slow
def test_from_an_atlas_point_walks_its_own_orbit():
    from fowalk.atlas.point import evaluate_point

    pt = evaluate_point(preset("case2"), speed=1.2)
    assert pt.ok, pt.message
    c = switch_off_check(pt, before_s=5.0, after_s=20.0)
    assert c.status in (SwitchOffStatus.PASSED, SwitchOffStatus.NOT_PASSED), c.message
    # the walk starts on the point's own orbit (1.2 m/s at fp_offset_m = -0.0026, not the
    # preset's 1.1953 m/s): before and after the switch with feedback it stays there
    assert c.speed_before_mps == pytest.approx(1.2, abs=SETTLE_TOL)
    assert c.branches[0].settled
    assert c.branches[0].speed_mps == pytest.approx(1.2, abs=SETTLE_TOL)
    assert c.frozen_values["fp_frozen_dx_m"] == pytest.approx(c.report["orbit"]["frozen_dx_m"])


@pytest.mark.parametrize(("after", "passed"), [(1.19, True), (-0.04, False), (1.0, False)])
def test_walking_on_means_near_the_gaits_speed(monkeypatch, after, passed):
    """A frozen walk that settles passes only within SPEED_TOL_FRAC of the gait's speed:
    1.19 after 1.2 m/s is 0.8 % off; stepping in place (-0.04) and 1.0 (17 %) are not."""
    import fowalk.atlas.switchoff as so
    from fowalk.stability.orbits import find_orbit

    def fake(params, **kw):  # run_switch_off's report, every branch settled
        row = {"status": "ok", "steady": {"settled": True, "speed_mps": after}}
        return ({"status": "switched", "orbit": {"frozen_values": {}},
                 "before": {"speed_last_strides_mps": {"speed_mps": 1.2}},
                 "branches": [{"status": "ok", "steady": {"settled": True, "speed_mps": 1.2}},
                              row, row, row]}, {})  # fmt: skip

    monkeypatch.setattr(so, "run_switch_off", fake)
    prm = preset("case2")
    c = so._run(prm, find_orbit(prm), before_s=1.0, after_s=1.0, delta_m=0.01, engine="fast")
    assert c.passed is passed, c.message
    if not passed:
        assert "not within 10 %" in c.message
