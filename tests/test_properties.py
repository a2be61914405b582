"""Property tests (hypothesis): parameter round trips, section charts, the leg mirror.

Each property draws from the valid domain the code declares (a field's metadata range, a
section's coordinates) and checks an identity that must hold for every draw: a dataclass
rebuilt from its dict, JSON or ``--set`` strings is the same; a section chart's
``to_state`` and ``from_state`` are inverse on the section; mirroring the legs twice is
the identity, and the vector field and guards commute with the mirror shifted by half a
clock period (the symmetry the step map rests on).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from strategies import FIELDS, valid_params

from fowalk.maps.section import make_section, strobe_section
from fowalk.model.backend import build
from fowalk.model.equations import FLAT, N_STATE, STANCE, SWING, TOE, S
from fowalk.model.hybrid import leg_contacts
from fowalk.model.params import (
    PRESETS,
    ParameterError,
    WalkerParams,
    on_gait,
    preset,
    with_overrides,
)
from fowalk.model.walker_sections import ENERGY, PHASE, energy
from fowalk.model.walker_sections import mirror as mirror_legs

PY = build("python")
# a few seconds per property on a loaded 2-core machine; no per-example deadline
QUICK = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------
def _as_text(value) -> str:
    """A value as the CLI's ``--set key=value`` would carry it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return value if isinstance(value, str) else repr(value)


def _same_values(a: WalkerParams, b: WalkerParams) -> None:
    assert a == b
    for n in FIELDS:  # same type and bits, not only ==: -0.0 stays -0.0
        x, y = getattr(a, n), getattr(b, n)
        assert type(x) is type(y) and repr(x) == repr(y), (n, x, y)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_params_round_trip(name):
    model = preset(name).model

    @settings(QUICK, max_examples=40)
    @given(p=valid_params(model))
    def check(p):
        _same_values(WalkerParams(**p.to_dict()), p)
        # the run files and journals store parameters as JSON
        _same_values(WalkerParams(**json.loads(json.dumps(p.to_dict()))), p)
        # --set key=value strings applied to the preset
        texts = {k: _as_text(v) for k, v in p.to_dict().items()}
        _same_values(with_overrides(preset(name), texts), p)

    check()


@QUICK
@given(
    name=st.sampled_from([n for n, f in FIELDS.items() if "range" in f.metadata]),
    data=st.data(),
)
def test_out_of_range_value_is_named(name, data):
    md = FIELDS[name].metadata
    lo, hi = md["range"]
    below = st.floats(max_value=lo, exclude_max=not md["open_lo"], allow_nan=False)
    bad = data.draw(st.one_of(below, st.floats(min_value=hi, exclude_min=True)))
    with pytest.raises(ParameterError, match=name) as exc:
        dataclasses.replace(preset("case2"), **{name: bad})
    assert f"{lo:g}, {hi:g}]" in str(exc.value)  # the valid range is in the message


# ---------------------------------------------------------------------------------------
# Sections: to_state and from_state are inverse charts
# ---------------------------------------------------------------------------------------
def _slot_values(names) -> st.SearchStrategy:
    """Plausible values for section coordinates by name (m, m/s, s, rad)."""
    ranges = {"y": (0.6, 1.1), "vx": (-0.5, 2.0), "vy": (-1.0, 1.0), "tau": (0.0, 2.0),
              "angle0": (-1.2, 1.2), "rel": (-0.8, 0.8)}  # fmt: skip

    def rng(n):
        key = "rel" if n.endswith("_rel") else n.split("_")[0]
        lo, hi = ranges[key]
        return st.floats(lo, hi)

    return st.tuples(*(rng(n) for n in names)).map(np.array)


def _rounding(a, b) -> np.ndarray:
    """One ulp of ``|a| + |b|``: the error of ``(z + x) - x`` (relative slots)."""
    return 2.0 * np.spacing(np.abs(a) + np.abs(b))


X_POS = st.floats(-50.0, 50.0)  # m: the mass position the chart puts back


def _strobe_params():
    vn = preset("case2")
    return [vn, dataclasses.replace(vn, ankle_reading="touchdown-neutral"), preset("point-foot")]


@pytest.mark.parametrize("p", _strobe_params(), ids=["ankle", "touchdown-neutral", "point-foot"])
def test_strobe_chart_round_trip(p):
    sec = strobe_section(p)
    assert sec.dim == (7 if p.ankle_reading == "touchdown-neutral" and p.model == "ankle" else 6)

    @QUICK
    @given(z=_slot_values(sec.names), x=X_POS, y=hnp.arrays(np.float64, N_STATE,
           elements=st.floats(-10.0, 10.0)))  # fmt: skip
    def check(z, x, y):
        # chart then coordinates: z back, to one rounding of the relative slots
        y1 = sec.to_state(z, x)
        assert y1[S.X] == x
        np.testing.assert_array_less(np.abs(sec.from_state(y1) - z), _rounding(z, x) + 1e-300)
        # coordinates then chart: the kept slots back, the others zero
        y2 = sec.to_state(sec.from_state(y), x=y[S.X])
        kept = [S.X, *sec.index]
        np.testing.assert_array_less(
            np.abs(y2[kept] - y[kept]), _rounding(y[kept], y[S.X]) + 1e-300
        )
        assert not np.any(np.delete(y2, kept))

    check()


def _touchdown_cases():
    out = []
    for name in ("case2", "point-foot"):
        p = on_gait(preset(name))
        for right in leg_contacts(p.model):
            out.append(pytest.param(p, right, id=f"{name}-{right.name.lower()}"))
    return out


@pytest.mark.parametrize(("p", "right"), _touchdown_cases())
def test_touchdown_chart_round_trip(p, right):
    sec = make_section(p, "touchdown", right=right)
    k_phase = sec.index.index(PHASE)
    rest = [n for n in sec.names if n != "phase_l"]
    pv = p.vector()

    # phases a rounding away from the wrap may come back at the other end of the
    # interval: the same crossing in another period, so the draw keeps 1e-9 clear of it
    @QUICK
    @given(phase=st.floats(-0.25 + 1e-9, 0.75 - 1e-9), n=st.integers(0, 200),
           frac=st.floats(0.6, 0.999), others=_slot_values(rest), x=X_POS)  # fmt: skip
    def check(phase, n, frac, others, x):
        z = np.insert(others, k_phase, phase)
        t = sec.time(n, z)
        ld, _ = PY.rest_length(t, pv, 0)
        z[sec.names.index("y")] = frac * ld  # the landing leg reaches the ground
        y = sec.to_state(z, x)
        z1 = sec.from_state(y, t)
        # phase: t/T + phase0 rounds at ~n ulp of 1 (n <= 200 periods)
        assert abs(z1[k_phase] - phase) < 1e-12
        np.testing.assert_allclose(np.delete(z1, k_phase), np.delete(z, k_phase), rtol=0,
                                   atol=1e-13)  # m, m/s, s, rad; x <= 50 m: (z + x) - x # fmt: skip
        # the derived slots are the touchdown reset: the left ankle, at rest length along
        # the touchdown angle, is on the ground, timer zero
        ax = y[S.L_ANCHOR] - y[S.X]
        assert math.isclose(math.hypot(ax, y[S.Y]), ld, rel_tol=1e-12)
        assert math.isclose(math.atan2(ax, y[S.Y]), y[S.L_ANGLE0], abs_tol=1e-12)
        assert y[S.L_TAU] == 0.0

    check()


@pytest.mark.parametrize("arm_delay", [0.0, 0.05], ids=["preset", "arm-delay"])
def test_apex_chart_round_trip(arm_delay):
    p = dataclasses.replace(preset("bslip"), arm_delay_s=arm_delay)
    sec = make_section(p, "apex")
    assert ("tau_r" in sec.names) == (arm_delay > 0)
    k_e = sec.index.index(ENERGY)

    @QUICK
    @given(y_=st.floats(0.8, 1.05), vx=st.floats(0.0, 2.0), foot=st.floats(-0.4, 0.4),
           tau=st.floats(0.0, 2.0), x=X_POS)  # fmt: skip
    def check(y_, vx, foot, tau, x):
        y = np.zeros(N_STATE)
        y[S.X], y[S.Y], y[S.VX], y[S.L_ANCHOR], y[S.R_TAU] = x, y_, vx, x + foot, tau
        z = sec.from_state(y)
        e = energy(p, y, sec.contacts)
        assert z[k_e] == e
        y1 = sec.to_state(z, x)
        assert y1[S.VY] == 0.0 and y1[S.Y] == y_
        # vx from E - potential: cancellation loses ~eps E / (m vx) m/s; 1e-7 m/s covers
        # vx down to ~1e-8 m/s (the square root near vx = 0)
        assert abs(y1[S.VX] - vx) < 1e-7
        np.testing.assert_allclose(sec.from_state(y1), z, rtol=1e-13, atol=1e-12)

    check()


def test_apex_chart_rejects_energy_below_potential():
    p = preset("bslip")
    sec = make_section(p, "apex")
    y = np.zeros(N_STATE)
    y[S.Y] = 1.0
    pot = energy(p, y, sec.contacts)
    with pytest.raises(ValueError, match="below the potential energy"):
        sec.to_state(np.array([1.0, pot - 1e-6, 0.0]))


# ---------------------------------------------------------------------------------------
# Mirror of the legs
# ---------------------------------------------------------------------------------------
@QUICK
@given(y=hnp.arrays(np.float64, N_STATE, elements=st.floats(allow_nan=True, width=64)))
def test_mirror_twice_is_identity(y):
    before = y.tobytes()
    m = mirror_legs(y)
    assert y.tobytes() == before  # the input is not modified
    assert mirror_legs(m).tobytes() == before  # bit for bit, nan and -0.0 included
    # only the legs' slots move: the mass and the running integrals stay
    body = [S.X, S.Y, S.VX, S.VY, *range(S.W_ACT, N_STATE)]
    assert m[body].tobytes() == y[body].tobytes()


def _mirror_cases():
    out = []
    for name in ("case2", "point-foot"):
        p = on_gait(preset(name))
        cs = leg_contacts(p.model)
        for cl in cs:
            for cr in cs:
                out.append(pytest.param(p, cl, cr, id=f"{name}-{cl.name}-{cr.name}".lower()))
    return out


def _guards(c):
    """Guard functions of one leg in contact ``c`` (hybrid.TRANSITIONS)."""
    return {
        SWING: ("touchdown", "touchdown_armed"),
        FLAT: ("heel_off", "toe_pull"),
        TOE: ("toe_off",),
        STANCE: ("liftoff",),
    }[c]


@pytest.mark.parametrize(("p", "cl", "cr"), _mirror_cases())
def test_vector_field_commutes_with_the_mirror(p, cl, cr):
    """``f(t + T/2, mirror(y); cr, cl) = mirror(f(t, y; cl, cr))``, and each leg's guards
    at the mirrored state are the other leg's: the step map's symmetry (returnmap).

    The two sides differ only by the rounding of the clock phase (``t/T`` vs ``(t +
    T/2)/T + 1/2``, ~1e-16), so the tolerance is relative 1e-12 per component plus 1e-12
    of the largest, as for the CasADi build (test_steady_gait).
    """
    pv = p.vector()
    half = 0.5 * p.stride_time_s

    @QUICK
    @given(
        t=st.floats(0.0, 5.0),
        yb=st.tuples(st.floats(-0.5, 0.5), st.floats(0.85, 1.02), st.floats(0.5, 1.6),
                     st.floats(-0.3, 0.3)),
        legs=st.lists(st.tuples(st.floats(-0.4, 0.4), st.floats(0.0, 0.4), st.floats(-0.4, 0.4)),
                      min_size=2, max_size=2),
        w=hnp.arrays(np.float64, N_STATE - S.W_ACT, elements=st.floats(-5.0, 5.0)),
    )  # fmt: skip
    def check(t, yb, legs, w):
        y = np.zeros(N_STATE)
        y[: S.L_ANCHOR] = yb
        for leg, (rel, tau, ang) in enumerate(legs):
            y[S.L_ANCHOR + 3 * leg : S.L_ANCHOR + 3 * leg + 3] = (y[S.X] + rel, tau, ang)
        y[S.W_ACT :] = w
        ym = mirror_legs(y)
        ref = np.array(PY.rhs(t, list(y), pv, cl, cr))
        got = mirror_legs(np.array(PY.rhs(t + half, list(ym), pv, cr, cl)))
        tol = 1e-12 * (np.abs(ref) + np.max(np.abs(ref)))
        assert np.all(np.abs(got - ref) <= tol), np.max(np.abs(got - ref) / tol)
        for leg, c in ((0, cl), (1, cr)):
            for g in _guards(c):
                a = getattr(PY, g)(t, list(y), pv, leg)
                b = getattr(PY, g)(t + half, list(ym), pv, 1 - leg)
                # a force guard is a difference of terms of size k L ~ 1e4 N, so its
                # rounding is ~1e-12 N whatever its value: 1e-12 of (|a| + m g); a height
                # 1e-12 of (|a| + L0); the arming flag is exactly 0 or 1
                scale = {"touchdown": p.leg_length_m, "touchdown_armed": 0.0}.get(g, p.weight_N)
                assert abs(b - a) <= 1e-12 * (abs(a) + scale), (g, leg, a, b)

    check()
