"""The multiplier entry point, its one result type, the one verdict and the optimal pairing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fowalk.maps.section import make_section, strobe_section
from fowalk.model.params import preset
from fowalk.sim.results import Outcome
from fowalk.stability import (
    METHODS,
    MultiplierResult,
    Status,
    method_agreement,
    multipliers,
    pairing_distance,
    verdict,
)
from fowalk.stability import orbits as orbits_mod
from fowalk.stability.orbits import OrbitStatus, find_orbit
from fowalk.stability.results import ENERGY_REASON, ZERO_REASON

# ---------------------------------------------------------------------------------------
# pairing distance: properties of a distance between multisets
# ---------------------------------------------------------------------------------------
_c = st.complex_numbers(max_magnitude=3.0, allow_nan=False, allow_infinity=False)
_sets = st.integers(1, 7).flatmap(
    lambda n: st.tuples(st.lists(_c, min_size=n, max_size=n), st.lists(_c, min_size=n, max_size=n))
)


@settings(max_examples=200, deadline=None)
@given(_sets, st.randoms(use_true_random=False))
def test_pairing_distance_properties(ab, rnd):
    a, b = (np.array(x, dtype=complex) for x in ab)
    pa, pb = a.copy(), b.copy()
    rnd.shuffle(pa)
    rnd.shuffle(pb)
    d = pairing_distance(a, b)
    # a minimum over all pairings of entries of one cost matrix (|x - y| == |y - x| in
    # IEEE arithmetic): every property holds exactly, ties included
    assert d == pairing_distance(b, a)
    assert pairing_distance(a, pa) == 0.0
    assert pairing_distance(pa, pb) == d
    # not more than the largest distance of any one pairing (here: the given order)
    assert d <= np.max(np.abs(a - b))


def test_pairing_distance_optimal_where_greedy_is_not():
    # greedy in the order of a: 0.4 takes its nearest, 0.0, and leaves 1.0 to 0.0
    # (largest distance 1.0); the optimal pairing 0.4 -> 1.0, 0.0 -> 0.0 gives 0.6
    assert pairing_distance([0.4, 0.0], [0.0, 1.0]) == pytest.approx(0.6, abs=1e-15)
    assert pairing_distance([0.0, 1.0], [1.0, 0.0]) == 0.0
    assert pairing_distance([0.0], [1.0, 2.0]) == float("inf")  # sizes differ
    assert pairing_distance([], []) == 0.0


# ---------------------------------------------------------------------------------------
# the verdict on analytic spectra
# ---------------------------------------------------------------------------------------
def test_verdict_strobe_zeros_and_margin():
    sec = strobe_section(preset("case2"))
    m = np.array([0.5 + 0.3j, 0.5 - 0.3j, 0.9, 0.1, 3e-9, -1e-10])
    v = verdict(m, sec)
    assert [i for i, _ in v.structural] == [4, 5]
    assert all(why == ZERO_REASON for _, why in v.structural)
    assert v.max_modulus == pytest.approx(0.9)
    assert v.max_nonstructural_modulus == pytest.approx(0.9)
    assert v.stable and v.margin == pytest.approx(0.1)


def test_verdict_energy_multiplier_excluded():
    sec = make_section(preset("bslip"), "apex")
    # one multiplier 1 (energy family) and an unstable pair: unstable, margin -0.2
    v = verdict(np.array([1.2, 1.0 + 1e-9, 0.3]), sec)
    assert v.structural == ((1, ENERGY_REASON),)
    assert not v.stable and v.margin == pytest.approx(-0.2)
    # with the others inside the circle the orbit is stable although max |lambda| = 1
    v = verdict(np.array([1.0 - 1e-9, 0.7, -0.2]), sec)
    assert v.max_modulus == pytest.approx(1.0) and v.stable
    assert v.max_nonstructural_modulus == pytest.approx(0.7)


# ---------------------------------------------------------------------------------------
# failures are results
# ---------------------------------------------------------------------------------------
def test_unknown_method_is_a_named_error(gait):
    _, orbit = gait
    with pytest.raises(ValueError, match="method = 'newton' is not valid; valid values: fd"):
        multipliers(orbit, method="newton")
    assert set(METHODS) == {"fd", "saltation", "shooting"}


def _failing_after(n_ok: int, monkeypatch):
    """Make every stride after the first ``n_ok`` fall (a forced failure)."""
    real = orbits_mod.stride_map
    calls = {"n": 0}

    def stride_map(*args, **kw):
        calls["n"] += 1
        m = real(*args, **kw)
        if calls["n"] > n_ok:
            return dataclasses.replace(m, status=Outcome.FELL, message="forced fall")
        return m

    monkeypatch.setattr(orbits_mod, "stride_map", stride_map)


def test_find_orbit_stride_failure_in_jacobian_is_an_outcome(gait, monkeypatch):
    p, orbit = gait
    # a start off the fixed point (Newton must take a step), the first stride fine and
    # every stride of the Jacobian falling: an Orbit with its reason, not an exception
    z0 = orbit.z + 1e-4 * orbit.section.scales
    _failing_after(1, monkeypatch)
    o = find_orbit(p, orbit.section, z0, rtol=1e-9)
    assert not o.converged
    assert o.status is OrbitStatus.STRIDE_FAILED
    assert "differentiating along" in o.message and "forced fall" in o.message


def test_find_orbit_stride_failure_in_newton_is_the_same_outcome(gait, monkeypatch):
    p, orbit = gait
    _failing_after(0, monkeypatch)
    o = find_orbit(p, orbit.section, orbit.z, rtol=1e-9)
    assert o.status is OrbitStatus.STRIDE_FAILED and "forced fall" in o.message


def test_fd_stride_failure_is_a_status(gait, monkeypatch):
    _, orbit = gait
    _failing_after(0, monkeypatch)
    r = multipliers(orbit, method="fd", steps=(1e-5,), rtol=1e-9)
    assert isinstance(r, MultiplierResult)
    assert r.status is Status.STRIDE_FAILED and not r.ok and r.multipliers.size == 0
    assert r.verdict is None and r.stable is None
    assert r.summary()["status"] == "stride_failed"


# ---------------------------------------------------------------------------------------
# every preset x feedback x method (the claim table's orbits)
# ---------------------------------------------------------------------------------------
PRESETS = ("case1", "case2", "case3", "point-foot")
# max |lambda| of the claim table (/work baseline of ``fowalk floquet``, finite differences
# on the fast engine); case 3 with feedback had no entry (its shooting Jacobian failed)
EXPECTED_MAX = {
    ("case1", True): 0.46196893310895176,
    ("case1", False): 1.194047482256119,
    ("case2", True): 0.5282738010567503,
    ("case2", False): 1.3141629300574669,
    ("case3", False): 1.311589735727725,
    ("point-foot", True): 0.8041075487651324,
    ("point-foot", False): 1.1434768098692927,
}


@pytest.fixture(scope="module")
def preset_orbits():
    """The orbits of the claim table, found as ``fowalk floquet`` finds them (fast engine)."""
    cache: dict = {}

    def get(name: str):
        if name not in cache:
            cache[name] = find_orbit(preset(name), engine="fast")
        return cache[name]

    return get


@pytest.mark.slow
@pytest.mark.parametrize("method", sorted(METHODS))
@pytest.mark.parametrize("feedback", [True, False])
@pytest.mark.parametrize("name", PRESETS)
def test_every_method_on_every_preset(preset_orbits, name, feedback, method):
    orbit = preset_orbits(name)
    assert orbit.converged, orbit.message
    r = multipliers(orbit, method=method, feedback=feedback)
    assert r.ok, f"{r.status.value}: {r.message}"
    assert r.method == method and r.multipliers.shape == (orbit.section.dim,)
    # the strobe stride resets both legs' timers: two structural zeros (|lambda| < 1e-6)
    assert sum(why == ZERO_REASON for _, why in r.verdict.structural) == 2
    # against an independent method (the saltation product; for the saltation product
    # itself, the shooting sensitivities): CVODES sensitivities agree to 7e-10 and the FD
    # step study to 2e-7 on case 2 (tests/test_shooting.py, tests/test_saltation.py); 1e-6
    other = "shooting" if method == "saltation" else "saltation"
    ref = multipliers(orbit, method=other, feedback=feedback)
    assert pairing_distance(r.multipliers, ref.multipliers) < 1e-6
    if (name, feedback) in EXPECTED_MAX:
        # the claim table's modulus (fd, fast engine): the same map to 1e-6
        assert abs(r.verdict.max_nonstructural_modulus - EXPECTED_MAX[name, feedback]) < 1e-6
    assert r.verdict.stable == feedback  # with feedback stable, frozen placement unstable


def test_method_agreement_is_a_result(gait):
    # the agreement of one orbit without the orbit checks: three methods, three pairs
    _, orbit = gait
    a = method_agreement(orbit, feedback=True, fixed_point=False)
    assert set(a.results) == set(METHODS)
    assert a.succeeded == ("fd", "saltation", "shooting")
    assert set(a.pairs) == {"fd_vs_saltation", "fd_vs_shooting", "saltation_vs_shooting"}
    # the gait fixture is solved at rtol 1e-9 (tol 1e-8): the methods differentiate the
    # same map at a point 1e-8 from its fixed point; agreement measured ~1e-7
    assert a.max_difference < 1e-5
    d = a.to_dict()
    assert d["methods"]["shooting"]["status"] == "success"
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.feedback = False  # type: ignore[misc]
