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


def test_numbers_come_from_the_orbit_functions(report_dir):
    # the report's multipliers are those of the saltation product at the same orbit: a
    # row with an orbit has a spectrum whose largest modulus is max_modulus (to 1e-12)
    s = json.loads((report_dir / "summary.json").read_text())
    for r in s["orbits"]:
        if r["orbit"]:
            mods = [abs(complex(a, b)) for a, b in r["multipliers"]]
            assert abs(max(mods) - r["max_modulus"]) < 1e-12
            assert r["stable"] == (r["max_modulus"] < 1.0)
