"""The global search of the open parameters (fowalk.atlas.search).

The objective's tiers, the optimiser's wiring (on a synthetic objective whose minimum is
known), and on case 2 with a small budget: the same search on every backend and on a rerun
with the same seed, because each candidate is evaluated from the preset's gait alone.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fowalk.atlas import search as S
from fowalk.atlas.admissible import Admissibility, Criterion
from fowalk.atlas.point import AtlasPoint, PointStatus
from fowalk.model.params import ParameterError


def _point(status=PointStatus.OK, *, frozen=None, violations=(), reading="com") -> AtlasPoint:
    """A synthetic point: frozen max|λ| per reading, one failed criterion per violation."""
    crit = tuple(Criterion(f"c{i}", 1.0 + v, ">= 1", False, "", lo=1.0 + 2 * v, scale=1.0)
                 for i, v in enumerate(violations))  # fmt: skip
    ok = status is PointStatus.OK
    return AtlasPoint(
        settings=(), preset="case2", status=status, message="", free="fp_offset_m",
        free_value=0.0 if ok else math.nan, speed_mps=1.2, period_s=1.15, x=np.zeros(0),
        names=(), multipliers=np.array([0.5 + 0j]),
        frozen_multipliers={k: np.array([complex(v), 0.1]) for k, v in (frozen or {}).items()},
        admissibility=Admissibility(crit) if ok else None, human={}, monitors={},
        frozen_reading=reading,
    )  # fmt: skip


def test_score_tiers_never_overlap():
    # the worst admissible gait (any max|λ|, here 50) < the least inadmissible one (a tiny
    # violation) < the most inadmissible (a violation of 1e6) < no gait, fall or failure
    adm_best = _point(frozen={"com": 0.7})
    adm_worst = _point(frozen={"com": 50.0})
    inadm_least = _point(frozen={"com": 0.1}, violations=(1e-9,))
    inadm_most = _point(frozen={"com": 0.1}, violations=(1e6, 3.0))
    none = [_point(s) for s in (PointStatus.NO_GAIT, PointStatus.FELL, PointStatus.FAILED)]
    scores = [S.score(p, "com") for p in (adm_best, adm_worst, inadm_least, inadm_most)]
    assert scores[0] == 0.7  # an admissible gait scores its frozen max|λ| itself
    assert scores[0] < scores[1] <= S.INADMISSIBLE < scores[2] < scores[3] < S.NO_GAIT
    assert all(S.score(p, "com") == S.NO_GAIT for p in none)
    # among inadmissible gaits the smaller summed violation ranks first
    assert S.score(_point(violations=(0.5, 0.25)), "com") == S.INADMISSIBLE + 0.75
    assert S.score(_point(violations=(0.5,)), "com") < S.score(_point(violations=(0.9,)), "com")


def test_score_reading_and_missing_frozen_map():
    p = _point(frozen={"com": 1.3, "stance-foot": 0.8, "leg-angle": 2.0})
    assert S.score(p, "com") == 1.3
    assert S.score(p, "stance-foot") == 0.8
    assert S.score(p, S.ANY_READING) == 0.8  # the most stable reading
    # an admissible gait whose frozen map was not computed has no claim: ranks with no gait
    assert S.score(_point(frozen={}), "com") == S.NO_GAIT


def _bowl(objective, v):
    """A synthetic ``_Objective.point``: admissible where x0 < 0.6 with frozen max|λ| =
    0.2 + |x - (0.3, 0.4)|^2, inadmissible (violation x0 - 0.6) beyond; no gait where
    x1 > 0.8."""
    v = np.asarray(v, dtype=float)
    if v[1] > 0.8:
        return _point(PointStatus.NO_GAIT)
    if v[0] >= 0.6:
        return _point(frozen={"com": 0.1}, violations=(v[0] - 0.6 + 1e-3,))
    return _point(frozen={"com": 0.2 + float(np.sum((v - [0.3, 0.4]) ** 2))})


def test_search_wiring_on_a_known_minimum(monkeypatch):
    monkeypatch.setattr(S._Objective, "point", _bowl)
    box = {"foot_length_m": (0.15, 1.0), "retraction_m": (0.0, 0.9)}
    r = S.search("case2", bounds=box, popsize=8, maxiter=30, max_evaluations=None, seed=3,
                 backend="serial")  # fmt: skip
    pop = max(5, 8 * 2)
    assert r.n_evaluations == pop * 31 == r.budget["max_evaluations"] == len(r.points)
    assert r.budget["generations"] == 30 and "callback" not in r.budget["optimizer"]
    assert r.vectors.shape == (r.n_evaluations, 2) and r.scores.shape == (r.n_evaluations,)
    # every vector inside the box
    assert np.all(r.vectors >= [0.15, 0.0]) and np.all(r.vectors <= [1.0, 0.9])
    # the best is the least score over every evaluated point, and it is admissible
    assert r.status is S.SearchStatus.FOUND and r.best is not None and r.best.admissible
    assert r.best_score == r.scores.min()
    # differential evolution on a 2-D quadratic bowl with 496 evaluations: within 1e-3 of
    # its minimum 0.2 (measured: 4e-11); a loose bound, not a tuned one
    assert abs(r.best_score - 0.2) < 1e-3
    # the distribution counts what was evaluated
    d = r.distribution
    assert d["counts"]["points"] == r.n_evaluations
    assert d["counts"]["admissible"] == r.n_admissible == int((r.scores <= S.INADMISSIBLE).sum())
    assert d["counts"]["status"]["no_gait"] == int((r.scores == S.NO_GAIT).sum())
    assert d["admissible"]["com"]["n"] == r.n_admissible
    assert d["admissible"]["com"]["q00"] == r.best_score
    assert d["admissible"]["com"]["n_stable"] == r.n_admissible  # every value < 1 here


def test_max_evaluations_caps_the_search(monkeypatch):
    # the cap cuts even the initial population short (scipy's maxfun): 7 of 16 members
    monkeypatch.setattr(S._Objective, "point", _bowl)
    box = {"foot_length_m": (0.15, 1.0), "retraction_m": (0.0, 0.9)}
    r = S.search("case2", bounds=box, popsize=8, maxiter=30, max_evaluations=7,
                 backend="serial")  # fmt: skip
    assert r.n_evaluations == 7 == r.budget["max_evaluations"] == len(r.scores)
    assert r.budget["generations"] == 0  # stopped after the (cut) initial population
    assert r.best is None or r.best_score == r.scores[r.scores <= S.INADMISSIBLE].min()


def test_bad_input_is_a_named_error():
    with pytest.raises(ParameterError, match="mass_kgx"):
        S.search("case2", bounds={"mass_kgx": (1.0, 2.0)}, backend="serial")
    with pytest.raises(ParameterError, match="ankle_reading"):
        S.search("case2", bounds={"ankle_reading": (0.0, 1.0)}, backend="serial")
    with pytest.raises(ParameterError, match="foot_length_m"):
        S.search("case2", bounds={"foot_length_m": (0.3, 0.2)}, backend="serial")
    with pytest.raises(ParameterError, match="out of range"):
        S.search("case2", bounds={"foot_length_m": (0.2, 2.0)}, backend="serial")
    with pytest.raises(ParameterError, match="popsize"):
        S.search("case2", popsize=0, backend="serial")
    with pytest.raises(ParameterError, match="max_evaluations"):
        S.search("case2", max_evaluations=0, backend="serial")
    with pytest.raises(ParameterError, match="backend"):
        S.search("case2", backend="threads")
    with pytest.raises(ParameterError, match="frozen_reading"):
        S.search("case2", frozen_reading="heel", backend="serial")
    with pytest.raises(ParameterError, match="ankle_reading"):
        S.search("case2", combination={"ankle_reading": "sideways"}, backend="serial")


# --------------------------------------------------------------- case 2, small budget
#: Two open parameters near case 2's values, population 5, one generation: 10 gaits.
_BOX = {"foot_length_m": (0.22, 0.28), "pushoff_angle_deg": (25.0, 35.0)}
_SMALL = {"bounds": _BOX, "popsize": 2, "maxiter": 1, "max_evaluations": None, "seed": 11}


def _same(a: S.SearchResult, b: S.SearchResult) -> None:
    """Identical searches: every vector, score and point (timings aside), bit for bit."""
    assert np.array_equal(a.vectors, b.vectors)
    assert np.array_equal(a.scores, b.scores)
    assert [p.status for p in a.points] == [p.status for p in b.points]
    for p, q in zip(a.points, b.points, strict=True):
        assert np.array_equal(p.multipliers, q.multipliers)
        assert p.frozen_multipliers.keys() == q.frozen_multipliers.keys()
        for k in p.frozen_multipliers:
            assert np.array_equal(p.frozen_multipliers[k], q.frozen_multipliers[k])
    da, db = a.to_dict(evaluations=False), b.to_dict(evaluations=False)
    for d in (da, db):
        d.pop("elapsed_s")
    assert repr(da) == repr(db)  # nan-safe comparison of the whole summary


@pytest.fixture(scope="module")
def serial_search():
    return S.search("case2", backend="serial", **_SMALL)


@pytest.mark.slow
def test_case2_search_serial_equals_loky(serial_search):
    r = serial_search
    assert r.n_evaluations == 10 == r.budget["max_evaluations"]
    assert r.n_gaits > 0  # case 2's own neighbourhood walks
    # the toe of case 2 pulls (-0.43 BW) and a small box around it does not change that
    # verdict by itself: whatever is found, best is None exactly when nothing is admissible
    assert (r.best is None) == (r.n_admissible == 0)
    assert r.status in (S.SearchStatus.FOUND, S.SearchStatus.NO_ADMISSIBLE)
    _same(r, S.search("case2", backend="loky", n_jobs=2, **_SMALL))


@pytest.mark.slow
def test_case2_search_seeded_rerun_is_identical(serial_search):
    _same(serial_search, S.search("case2", backend="serial", **_SMALL))


def test_search_all_runs_every_orbit_changing_combination(monkeypatch):
    from fowalk.model.walker_readings import READINGS, combinations

    seen = []
    monkeypatch.setattr(S, "search", lambda preset, **kw: seen.append(kw) or kw)
    out = S.search_all("case2", popsize=3)
    combos = combinations(READINGS, orbit_changing_only=True)
    assert [kw["combination"] for kw in seen] == combos and len(out) == len(combos)
    # the frozen-placement readings are not combined: none of them is set, and every gait
    # is scored by its most stable one
    assert all("fp_frozen_reading" not in c for c in combos)
    assert all(kw["frozen_reading"] == S.ANY_READING and kw["popsize"] == 3 for kw in seen)


def test_search_all_results_carry_their_combination(monkeypatch):
    monkeypatch.setattr(S._Objective, "point", _bowl)
    box = {"foot_length_m": (0.15, 1.0), "retraction_m": (0.0, 0.9)}
    combos = [{}, {"toe_unilateral_blend": 1.0}]
    out = S.search_all("case2", combinations=combos, bounds=box, popsize=3, maxiter=2,
                       max_evaluations=None, backend="serial")  # fmt: skip
    assert [r.combination for r in out] == combos
    assert all(r.reading == S.ANY_READING and r.n_evaluations == 18 for r in out)
    # the same seed and objective: the combination is the only difference
    assert np.array_equal(out[0].vectors, out[1].vectors)
