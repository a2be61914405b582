"""``fowalk atlas``: bad input is a named error (exit 2), ``--json`` keys, and the verdict's
rules on hand-built points (``fowalk.atlas.run.summarize``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fowalk.atlas.run import AtlasRecord, summarize, switch_off_candidates
from fowalk.cli import main
from fowalk.cli.atlas import JSON_KEYS


def _rec(fm: float, adm: bool | None, reading: str = "com", k: int = 0) -> AtlasRecord:
    return AtlasRecord("map:test", "case2", (("foot_length_m", 0.2 + 0.01 * k),), reading, fm, adm)


# --- the verdict's rules ------------------------------------------------------------------
def test_no_admissible_frozen_stable_point_is_false():
    recs = [_rec(0.9, False, k=0), _rec(1.2, True, k=1), _rec(1.1, True, k=2)]
    s = summarize(recs)
    assert s["claim_holds"] is False
    assert (s["points"], s["admissible_points"], s["frozen_stable_points"]) == (3, 2, 1)
    assert s["admissible_frozen_stable_points"] == 0
    # the best admissible point is the smallest frozen max|λ| among admissible ones only
    assert s["min_frozen_max_modulus"] == 1.1
    assert "foot_length_m=0.22" in s["argmin"] and "fp_frozen_reading=com" in s["argmin"]


def test_claim_needs_a_passed_switch_off_at_an_admissible_point():
    recs = [_rec(0.9, False, k=0), _rec(0.95, True, k=1)]
    # an inadmissible point that passes does not make the claim hold
    assert summarize(recs, {0: {"passed": True}})["claim_holds"] is None  # 1 left unchecked
    assert summarize(recs, {0: {"passed": True}, 1: {"passed": False}})["claim_holds"] is False
    s = summarize(recs, {1: {"passed": True}})
    assert s["claim_holds"] is True and s["switch_off_passed_points"] == 1
    # a failed check (passed None) is not a pass
    assert summarize(recs, {1: {"passed": None, "status": "failed"}})["claim_holds"] is False


def test_unchecked_admissible_stable_points_leave_it_undecided():
    recs = [_rec(0.9, True, k=k) for k in range(5)]
    s = summarize(recs, {0: {"passed": False}})
    assert s["claim_holds"] is None and s["unchecked_admissible_frozen_stable_points"] == 4


def test_distribution_is_over_all_and_admissible_points_per_reading():
    recs = [_rec(0.5 + 0.1 * k, k % 2 == 0, reading=r, k=k)
            for k in range(6) for r in ("com", "leg-angle")]  # fmt: skip
    d = summarize(recs)["distribution"]
    assert d["all_readings"]["all"]["count"] == 12
    assert d["com"]["admissible"]["count"] == 3
    assert d["com"]["all"]["q00"] == pytest.approx(0.5) and d["com"]["all"]["q100"] == 1.0
    # NaN moduli (no frozen map) are not points of the distribution
    assert summarize([_rec(math.nan, True)])["distribution"]["com"]["all"] is None


def test_switch_off_candidates_admissible_first_then_one_per_region():
    recs = [_rec(0.7, False, k=0), _rec(0.99, True, k=1), _rec(0.8, True, k=2), _rec(1.5, True)]
    idx, left = switch_off_candidates(recs, 2)
    assert idx == [2, 1] and left == 1  # admissible by modulus, then the inadmissible one
    # two regions (sources): their best points first, then their second ones
    a = [AtlasRecord("branch:a", "case2", (("x", k),), "com", 0.5 + 0.01 * k, True)
         for k in range(3)]  # fmt: skip
    b = [AtlasRecord("map:b", "case2", (("x", k),), "com", 0.9 + 0.01 * k, True) for k in range(2)]
    recs = a + b
    assert switch_off_candidates(recs, 3) == ([0, 3, 1], 2)


# --- bad input: exit code 2, the option named ---------------------------------------------
@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--readings", "nosuch"], ["readings", "nosuch", "ankle"]),
        (["--readings", ","], ["--readings"]),
        (["--n", "1"], ["--n", "1", "[2, 512]"]),
        (["--n", "many"], ["--n", "many"]),
        (["--max-points", "0"], ["--max-points"]),
        (["--backend", "threads"], ["--backend", "threads"]),
        (["--scheduler", "tcp://x:1"], ["--scheduler", "dask"]),
        (["--preset", "nosuch"], ["preset", "nosuch"]),
        (["--open", "mass_kg"], ["--open", "mass_kg", "foot_length_m"]),
        (["--sensitivities", "nosuch"], ["--sensitivities", "nosuch"]),
        (["--preset", "simplest-walker", "--readings", "ankle"], ["ankle", "no readings"]),
        (["--switch-checks", "-1"], ["--switch-checks"]),
    ],
)
def test_bad_input_exits_2_naming_it(argv, words, capsys, tmp_path):
    assert main(["atlas", "--quick", "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "summary.json").exists()  # refused before anything ran


def test_unknown_map_exits_2(capsys, tmp_path):
    from fowalk.atlas.maps import MAPS

    assert main(["atlas", "--quick", "--maps", "pushoff,nosuch", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "nosuch" in err and all(m in err for m in MAPS)


# --- --json -----------------------------------------------------------------------------
def test_json_keys_for_a_model_without_readings(capsys, tmp_path):
    # a model without readings or open parameters: an empty atlas, every stage an outcome
    argv = ["atlas", "--quick", "--preset", "simplest-walker", "--maps", "none", "--out",
            str(tmp_path), "--json"]  # fmt: skip
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert set(s) == set(JSON_KEYS)
    assert s["points"] == 0 and s["claim_holds"] is False and s["argmin"] is None
    assert s["stages"]["branches"]["simplest-walker"]["status"] == "skipped"
    assert s["stages"]["switch_off"]["all"]["status"] == "skipped"
    full = json.loads((tmp_path / "summary.json").read_text())
    assert full["settings"]["name"] == "quick" and full["records"] == []


@pytest.mark.slow  # a branch of 40 points, four switch-off checks, one homotopy
def test_atlas_on_the_ankle_blend(capsys, tmp_path):
    from fowalk.atlas.point import evaluate_point

    argv = ["atlas", "--quick", "--readings", "ankle", "--open", "none", "--maps", "none",
            "--sensitivities", "none", "--out", str(tmp_path), "--json"]  # fmt: skip
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["stages"]["branches"]["case2"]["status"] == "ok"
    full = json.loads((tmp_path / "summary.json").read_text())
    recs = full["records"]
    assert len(recs) == s["points"] > 0
    assert s["frozen_stable_points"] == sum(r["frozen_stable"] for r in recs)
    assert s["admissible_points"] == sum(bool(r["admissible"]) for r in recs)
    checked = full["switch_off"].get("points", [])
    assert len(checked) == s["switch_off_checked_points"]
    assert all(r["frozen_stable"] for r in checked)  # only frozen-stable points are checked
    assert all(r["check"]["status"] for r in checked)  # each check an outcome
    # a point's --set pairs reach the same gait by another path (the homotopy from the
    # preset, not the continuation along the blend): the frozen max|λ| agrees within the
    # finite-difference Jacobians' error (1e-6 between methods at case 2's gait,
    # tests/test_report.py), 1e-5 allowing another section chart
    from fowalk.model.params import parse_set, with_overrides
    from fowalk.model.registry import preset

    # a point inside the branch (its far end is a grazing, which a homotopy need not reach)
    def blend(r):  # the preset's own gait sets no blend: 0
        return next((float(x.split("=")[1]) for x in r["set"] if "neutral_blend=" in x), 0.0)

    r = min((r for r in recs if r["reading"] == "com"), key=lambda r: abs(blend(r) - 0.02))
    params = with_overrides(preset("case2"), parse_set(r["set"]))
    pt = evaluate_point(params, preset="case2")
    assert pt.ok, pt.message
    lam = pt.frozen_multipliers[r["reading"]]
    assert abs(float(np.max(np.abs(lam))) - r["frozen_max_modulus"]) < 1e-5
