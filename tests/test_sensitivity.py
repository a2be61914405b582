"""Sensitivities of the frozen map's dominant multiplier: closed-form maps and case 2."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fowalk.atlas.sensitivity import SensitivityStatus, sensitivities, sensitivity_of
from fowalk.continuation.maps import delayed_logistic, henon


def _henon_frozen(x, prm):
    # the frozen map of the toy is the map itself: its Jacobian, in closed form
    return np.array([[-2 * prm["a"] * x[0], 1.0], [prm["b"], 0.0]])


def _henon_exact(a: float, b: float) -> tuple[np.ndarray, float, float]:
    """Fixed point, dominant |lambda| and d|lambda|/da of the classic Henon map.

    Fixed point: a x^2 + (1 - b) x - 1 = 0, x = (sqrt((1 - b)^2 + 4 a) - (1 - b)) / (2 a),
    y = b x. Multipliers: lambda^2 + 2 q lambda - b = 0 with q = a x, so the dominant one
    is -q - sqrt(q^2 + b), |lambda| = q + sqrt(q^2 + b), and with
    dq/da = 1 / sqrt((1 - b)^2 + 4 a): d|lambda|/da = dq/da (1 + q / sqrt(q^2 + b)).
    """
    s = math.sqrt((1 - b) ** 2 + 4 * a)
    x = (s - (1 - b)) / (2 * a)
    q = a * x
    r = math.sqrt(q * q + b)
    return np.array([x, b * x]), q + r, (1 + q / r) / s


@pytest.mark.parametrize("bounds", [(-math.inf, math.inf), (0.2, math.inf), (-math.inf, 0.2)])
def test_henon_closed_form(bounds):
    a, b, h = 0.2, 0.3, 1e-3
    x, mod, exact = _henon_exact(a, b)
    prob = henon(a, b, frozen=_henon_frozen)
    # start off the fixed point: the sensitivity corrects it first
    s = sensitivity_of(prob, x + 1e-3, a, h, bounds=bounds, width=2.0)
    assert s.status is SensitivityStatus.OK, s.message
    assert s.stencil == {(-math.inf, math.inf): "central", (0.2, math.inf): "forward",
                         (-math.inf, 0.2): "backward"}[bounds]  # fmt: skip
    # Newton stops at a residual <= 1e-10: the fixed point to about 1e-10 / |1 - lambda|, the
    # multiplier (d lambda / dx ~ 2 a) to a few 1e-11
    assert abs(s.multiplier) == pytest.approx(mod, abs=1e-9)
    # Both second-order estimates err by c h^2 (c ~ |f'''| / 6 < 2 here); their own error
    # estimate (the same stencil at 2 h) must cover the distance to the closed form, and be
    # of the size h^2 predicts (analytic Jacobians: no finite-difference noise).
    assert abs(s.eig - exact) <= s.error
    assert abs(s.fd - exact) <= s.error
    assert s.error <= 20 * h * h
    assert s.scaled == pytest.approx(2.0 * s.eig, rel=1e-15)


def test_complex_pair_closed_form():
    # delayed logistic: Jacobian [[1, 1 - r], [1, 0]] at its fixed point, a complex pair of
    # modulus sqrt(r - 1) for r > 5/4, so d|lambda|/dr = 1 / (2 sqrt(r - 1)) = 1/sqrt(2) at 1.5
    r, h = 1.5, 1e-3

    def frozen(x, prm):
        return np.array([[prm["r"] * (1 - x[1]), -prm["r"] * x[0]], [1.0, 0.0]])

    prob = delayed_logistic(r, frozen=frozen)
    x = np.full(2, 1 - 1 / r)
    s = sensitivity_of(prob, x, r, h)
    assert s.ok, s.message
    assert abs(s.multiplier) == pytest.approx(math.sqrt(r - 1), abs=1e-9)  # as for Henon
    assert s.gap > 0.1  # the conjugate partner is not the "next" multiplier
    exact = 1 / (2 * math.sqrt(r - 1))
    assert abs(s.eig - exact) <= s.error
    assert abs(s.fd - exact) <= s.error
    assert s.error <= 20 * h * h  # as above: h^2 times a modest third derivative


def test_failure_is_a_status():
    # Henon's fixed points vanish in a fold at a = -(1 - b)^2 / 4 = -0.1225: a stencil across
    # it has no fixed point at its far steps
    x, _, _ = _henon_exact(0.2, 0.3)
    prob = henon(-0.1224, 0.3, frozen=_henon_frozen)
    s = sensitivity_of(prob, x, -0.1224, 1e-3)
    assert s.status is not SensitivityStatus.OK
    assert s.message and math.isnan(s.eig)


def test_bad_input_is_named():
    from fowalk.model.params import ParameterError, preset

    p = preset("case2")
    with pytest.raises(ParameterError, match="fp_offset_m"):
        sensitivities(p, fields=("fp_offset_m",))  # it holds the speed
    with pytest.raises(ParameterError, match="h = 0.5"):
        sensitivities(p, fields=("foot_length_m",), h=0.5)
    with pytest.raises(ParameterError, match="ankle_reading"):
        sensitivities(p, fields=("ankle_reading",))  # a choice, not a number
    with pytest.raises(ParameterError, match="step"):
        sensitivity_of(henon(0.2, 0.3), np.zeros(2), 0.2, 0.1, bounds=(0.0, 0.3))


@pytest.mark.slow
def test_case2_estimates_agree():
    from fowalk.model.params import preset

    # central stencils (an open parameter inside its range) and a forward one (a blend at 0)
    fields = ("foot_length_m", "ka_ss_Nmprad", "pushoff_duration_frac", "ankle_neutral_blend")
    out = sensitivities(preset("case2"), fields=fields, speed=1.2)
    assert [s.field for s in out] == list(fields)
    for s in out:
        assert s.ok, (s.field, s.message)
        # the frozen map of case 2 at 1.2 m/s (fp_offset_m = -0.0026): one real multiplier
        # above 1, 1.2619 (the claim table's 1.314 is at the preset's own 1.1953 m/s), far
        # from the next one (0.19)
        assert abs(s.multiplier) == pytest.approx(1.2619, abs=1e-3)
        assert s.gap > 0.5
        # eig and fd are two second-order estimates from the same re-solved gaits: they
        # differ by O(h^2) plus second-order noise; s.error (the stencil at 2 h, which holds
        # the FD Jacobians' noise over h) bounds that difference
        assert abs(s.eig - s.fd) <= s.error, (s.field, s.eig, s.fd, s.error)
        # and that bound resolves the value: below 0.2 % of it for these parameters
        # (measured 0.008-0.08 %; a parameter where it is not, e.g. toe_unilateral_blend at
        # 0, whose bound is half its value, is reported so by the same number)
        assert s.error <= 2e-3 * abs(s.eig), (s.field, s.eig, s.error)
    # ranked by |d|lambda|/dp| times the atlas width of each parameter
    assert sorted(s.rank for s in out) == [1, 2, 3, 4]
    by_rank = sorted(out, key=lambda s: s.rank)
    assert [abs(s.scaled) for s in by_rank] == sorted((abs(s.scaled) for s in out), reverse=True)


@pytest.mark.slow
def test_case2_from_an_atlas_point():
    from fowalk.atlas.point import evaluate_point
    from fowalk.model.params import preset

    pt = evaluate_point(preset("case2"), speed=1.2, frozen_readings=("com",))
    assert pt.ok, pt.message
    (a,) = sensitivities(pt, fields=("ka_ss_Nmprad",))
    (b,) = sensitivities(preset("case2"), fields=("ka_ss_Nmprad",))
    # the same gait reached two ways (evaluate_point's Newton, design_gait's): the same
    # multiplier and derivative to the Newton tolerance over the step (1e-10 / 0.68 in
    # |lambda| per N m/rad, well inside either record's error bound)
    assert abs(a.multiplier - b.multiplier) <= 1e-7
    assert abs(a.eig - b.eig) <= a.error + b.error
