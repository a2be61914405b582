"""Hypothesis strategies shared by the property tests (not a test module)."""

from __future__ import annotations

import dataclasses

from hypothesis import reject
from hypothesis import strategies as st

from fowalk.model.params import ParameterError, WalkerParams

FIELDS = {f.name: f for f in dataclasses.fields(WalkerParams)}


def _field_values(name: str, **bounds) -> st.SearchStrategy:
    """Values inside field ``name``'s metadata range (``bounds`` may narrow it)."""
    md = FIELDS[name].metadata
    if "choices" in md:
        return st.sampled_from(md["choices"])
    if md.get("bool"):
        return st.booleans()
    lo, hi = md["range"]
    kw = dict(min_value=lo, max_value=hi, exclude_min=md["open_lo"])
    kw.update(bounds)
    return st.floats(allow_nan=False, allow_infinity=False, **kw)


@st.composite
def valid_params(draw, model: str) -> WalkerParams:
    """A :class:`WalkerParams` of ``model`` with every other field drawn in its range.

    The cross-field rules of ``WalkerParams.__post_init__`` are met by drawing the second
    field of each ordered pair above the first, and the stitch inside the range where the
    retraction quintic does not overshoot.
    """
    v = {n: draw(_field_values(n)) for n in FIELDS if n != "model"}
    v["model"] = model
    # the quintic stays in [0, 1] for a stitch between about 1/3 and 2/3 of the way from
    # the retraction's start to phase 1 (measured; outside it __post_init__ rejects the
    # overshoot), so the stitch is drawn there and the rare edge draw is rejected below
    s0 = v["retraction_start_phase"]
    v["retraction_stitch_phase"] = s0 + draw(st.floats(0.334, 0.666)) * (1.0 - s0)
    ss = v["profile_ss_phase"]
    v["profile_po_phase"] = draw(
        _field_values("profile_po_phase", min_value=max(ss, 0.05), exclude_min=True)
    )
    v["arm_block_end_phase"] = draw(
        _field_values("arm_block_end_phase", min_value=v["arm_block_start_phase"])
    )
    if v["ankle_reading"] == "touchdown-neutral":  # that reading is the blend 1 itself
        v["ankle_neutral_blend"] = 0.0
    if v["fp_frozen_reading"] != "com":  # the blend runs from com to stance-foot
        v["fp_frozen_blend"] = 0.0
    if v["fp_velocity_reading"] != "instantaneous":  # the blend runs from instantaneous
        v["fp_velocity_blend"] = 0.0
    leg = v["leg_length_m"]
    hi = min(0.9, leg)
    v["retraction_m"] = draw(_field_values("retraction_m", max_value=hi, exclude_max=hi == leg))
    try:
        return WalkerParams(**v)
    except ParameterError as exc:
        if "overshoot" not in str(exc):
            raise  # any other rule is met by construction
        reject()
