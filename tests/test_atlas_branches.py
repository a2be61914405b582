"""The atlas's one-parameter branches: targets from the registry, points as AtlasPoints."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fowalk.atlas.branches import BranchStatus, branch_targets, reading_branch, reading_branches
from fowalk.model.params import ParameterError, preset
from fowalk.model.walker_readings import OPEN_PARAMETERS, READINGS
from fowalk.util import dumps


def test_targets_cover_the_registry():
    p = preset("case2")
    targets = branch_targets(p)
    blends = [r.blend for r in READINGS if r.blend is not None]
    assert [t[0] for t in targets if t[2] == "blend"] == blends
    assert all(t[1] == 1.0 for t in targets if t[2] == "blend")
    for op in OPEN_PARAMETERS:
        ends = sorted(t[1] for t in targets if t[0] == op.field)
        v = getattr(p, op.field)
        # both bounds for a value strictly inside, only the far one on a bound
        assert ends == sorted(b for b in (op.lo, op.hi) if b != v)


def test_bad_targets_are_named():
    with pytest.raises(ParameterError, match="no_such_field"):
        reading_branches("case2", targets=["no_such_field"])
    with pytest.raises(ParameterError, match="mass_kg"):
        reading_branches("case2", targets=["mass_kg"])  # a field, but no atlas branch


def test_setup_failure_is_a_status():
    # the interval must be inside the field's range: a status, not a traceback
    b = reading_branch("case2", "ka_ss_Nmprad", -1.0, max_points=2)
    assert b.status is BranchStatus.FAILED and "p_to" in b.message
    assert b.points == () and np.isnan(b.reached) and np.isnan(b.fraction("both"))


@pytest.mark.slow
def test_branch_points_are_atlas_points(tmp_path):
    from fowalk.atlas.point import evaluate_point
    from fowalk.continuation.storage import load_branch, write_branch

    (b,) = reading_branches("case2", targets=[("foot_length_m", 0.30)], max_points=12,
                            frozen_readings=("com", "stance-foot"))  # fmt: skip
    assert b.status is BranchStatus.OK, b.message
    assert len(b.points) == len(b.branch.points) >= 3
    first = b.points[0]
    # the start is case 2's gait at 1.2 m/s: its frozen map is unstable (1.2619, the same
    # gait as the sensitivities' base) and its toe pulls (-0.43 BW), a known fact
    assert first.frozen_max_modulus == pytest.approx(1.2619, abs=1e-3)
    assert "no_pulling_contact" in first.admissibility.failed
    for q, p in zip(b.points, b.p, strict=True):
        # the speed is held by fp_offset_m at every point (the corrector's tolerance 1e-10
        # on the scaled speed row)
        assert q.speed_mps == pytest.approx(1.2, abs=1e-8)
        assert q.params().foot_length_m == p  # the point's own parameter value
        assert q.free_value == q.x[-1] and q.names[-1] == "fp_offset_m"
    # a point's unknowns and section seed evaluate_point, whose Newton from them lands on
    # the same gait: the same frozen multipliers to the FD noise (about 1e-7, gaits module)
    q = b.points[-1]
    again = evaluate_point(q.params(), seed=q, frozen_readings=("com", "stance-foot"))
    assert again.ok and "seed" in again.message, again.message
    for r in ("com", "stance-foot"):
        lam, lam2 = np.abs(q.frozen_multipliers[r]), np.abs(again.frozen_multipliers[r])
        assert lam[0] == pytest.approx(lam2[0], abs=1e-6), r
    assert again.free_value == pytest.approx(q.free_value, abs=1e-8)
    # frozen boundaries sit where the points' frozen max|lambda| crosses 1
    for s in b.frozen_boundaries:
        lo, hi = b.points[s.index], b.points[s.index + 1]
        assert (lo.frozen_max_modulus - 1) * (hi.frozen_max_modulus - 1) <= 0
    d = json.loads(dumps(b.to_dict(points=True)))
    assert d["n_points"] == len(b.points) and d["status"] == "ok"
    write_branch(tmp_path / "b.nc", b.branch, preset("case2"))
    back = load_branch(tmp_path / "b.nc")
    assert np.allclose(back.p, b.p, rtol=0, atol=0)


@pytest.mark.slow
def test_frozen_blend_branch_ends_at_the_stance_foot_reading():
    from fowalk.atlas.point import evaluate_point

    (b,) = reading_branches("case2", targets=["fp_frozen_blend"])
    # a blend at 0 has the parameter scale 0.01: the branch's step is widened so that it
    # reaches 1 within the default number of points
    assert b.status is BranchStatus.OK and b.end.value == "completed", b.message
    assert b.reached == 1.0
    # the blend changes only what freezing holds: the orbit and the feedback map are the
    # same at every point (Newton to 1e-10 in the scaled unknowns; FD multipliers ~1e-7)
    x0 = b.points[0].x
    for q in b.points:
        assert np.allclose(q.x, x0, rtol=0, atol=1e-8)
        assert q.max_modulus == pytest.approx(b.points[0].max_modulus, abs=1e-6)
    # and its end is the stance-foot reading (the same runtime values): the frozen
    # multipliers evaluate_point computes for that reading at the same gait
    pt = evaluate_point(preset("case2"), frozen_readings=("stance-foot",))
    end = b.points[-1].frozen_multipliers["com"]
    assert np.allclose(np.abs(end)[:3], np.abs(pt.frozen_multipliers["stance-foot"])[:3],
                       rtol=0, atol=1e-6)  # fmt: skip
