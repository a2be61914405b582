"""``fowalk report --quick`` end to end: every promised file and key, non-empty figures."""

import json

import pytest

from fowalk.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["report", "--quick", "--out", str(out), "--json"]) == 0
    return out


@pytest.mark.slow
def test_files_and_figures(report_dir):
    for name in ("summary.json", "summary.md"):
        assert (report_dir / name).stat().st_size > 0
    s = json.loads((report_dir / "summary.json").read_text())
    expected = {
        "floquet_spectra.png",
        "switch_off_case2.png",
        "switch_off_point-foot.png",
        "human_comparison.png",
        "point_foot_vs_ankle.png",
    }
    assert expected <= set(s["figures"])
    for f in s["figures"]:
        data = (report_dir / f).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 2000, f  # a real, non-empty PNG


@pytest.mark.slow
def test_claim_table_keys(report_dir):
    s = json.loads((report_dir / "summary.json").read_text())
    keys = {"preset", "feedback", "mean_speed", "max_modulus", "stable", "basin_fraction",
            "switch_off"}  # fmt: skip
    rows = s["claim_table"]
    assert {(r["preset"], r["feedback"]) for r in rows} == {
        (p, fp) for p in ("case1", "case2", "case3", "point-foot") for fp in ("on", "off")
    }
    for r in rows:
        assert keys <= set(r)
    for key in ("orbits", "bslip", "switch_off", "basins", "human", "settings", "version"):
        assert key in s
    assert {"metrics", "timing"} <= set(s["human"])


@pytest.mark.slow
def test_verdict_against_an_independent_method(report_dir):
    # the report's verdict (saltation product) against finite differences of the stride
    # map (another method, the fast engine) at the report's own fixed point: the FD step
    # study agrees with the saltation product to 2e-7 on case 2 (tests/test_saltation.py),
    # so 1e-6 on the largest non-structural modulus; the verdict must be the same
    import numpy as np

    from fowalk.model.params import preset
    from fowalk.stability import multipliers
    from fowalk.stability.orbits import find_orbit

    s = json.loads((report_dir / "summary.json").read_text())
    rows = [r for r in s["orbits"] if r["preset"] == "case2"]
    assert {r["fp"] for r in rows} == {"on", "off"} and all(r["orbit"] for r in rows)
    orbit = find_orbit(preset("case2"), z0=np.array(rows[0]["fixed_point"]))
    assert orbit.converged
    for r in rows:
        fd = multipliers(orbit, method="fd", feedback=(r["fp"] == "on"), engine="fast",
                         steps=(1e-4, 1e-5, 1e-6))  # fmt: skip
        assert fd.ok, fd.message
        v = fd.verdict
        assert abs(v.max_nonstructural_modulus - r["stability"]["max_nonstructural_modulus"]) < 1e-6
        assert abs(v.max_modulus - r["max_modulus"]) < 1e-6
        assert v.stable == r["stable"] == (r["fp"] == "on")


@pytest.mark.slow
def test_atlas_section(report_dir):
    md = (report_dir / "summary.md").read_text()
    assert "## Where does the ankle-only claim hold?" in md
    assert "coarse quick-mode atlas" in md  # the quick report says its atlas is coarse
    a = json.loads((report_dir / "summary.json").read_text())["atlas"]
    for key in ("points", "admissible_points", "frozen_stable_points",
                "admissible_frozen_stable_points", "switch_off_passed_points", "claim_holds",
                "min_frozen_max_modulus", "argmin", "distribution", "sensitivities",
                "branches", "maps", "search", "elapsed_s", "settings"):  # fmt: skip
        assert key in a, key
    # the counts nest: admissible and frozen-stable points are points of both kinds
    both = a["admissible_frozen_stable_points"]
    assert both <= min(a["admissible_points"], a["frozen_stable_points"]) <= a["points"]
    unchecked = a["unchecked_admissible_frozen_stable_points"]
    if a["claim_holds"] is True:  # a passed switch-off check at an admissible point
        assert both > 0 and a["switch_off_passed_points"] > 0
    else:  # undecided only while admissible frozen-stable points are left unchecked
        assert (a["claim_holds"] is None) == (unchecked > 0)
    # no stage of the quick atlas fails: each ran (or was skipped, the search by default)
    for stage in ("branches", "maps", "sensitivities"):
        for preset_name, outcome in a[stage].items():
            assert outcome["status"] == "ok", (stage, preset_name, outcome["message"])
    assert a["search"]["case2"]["status"] == "skipped"
    for f in a["figures"]:
        assert (report_dir / f).read_bytes()[:8] == PNG_MAGIC, f


@pytest.mark.slow
def test_robustness_section(report_dir):
    from fowalk.robustness.run import PRESETS, sigma_key

    md = (report_dir / "summary.md").read_text()
    assert "## How large a disturbance does each gait survive?" in md
    r = json.loads((report_dir / "summary.json").read_text())["robustness"]
    assert tuple(r["presets"]) == PRESETS  # every preset has its rows
    walker_with_law = {"case1", "case2", "case3", "point-foot"}
    for name, d in r["presets"].items():
        assert d.get("status") != "failed", (name, d.get("message"))
        assert d["fp"] == (["on", "frozen"] if name in walker_with_law else ["n/a"]), name
        assert not d["failures"], (name, d["failures"])  # each part returned an outcome
        for m in d["fp"]:
            for s in r["settings"]["sigmas"]:
                c = d["mfpt"][m][sigma_key(s)]
                assert c["status"] in ("ok", "no_falls"), (name, m, c["message"])
                # every walker either fell or was censored
                assert c["falls"] + c["censored"] == c["walkers"] == r["settings"]["walkers"]
    assert (report_dir / "robustness_survival.png").read_bytes()[:8] == PNG_MAGIC
    assert "robustness_survival.png" in r["figures"]
