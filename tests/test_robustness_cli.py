"""``fowalk robustness``, :func:`fowalk.robustness.run.run_robustness`, the survival figure
and the report's section: the plumbing around the GSN and the MFPT.

The two measures are replaced by stand-ins (``fake_parts``) that record how they were
called and return fixed numbers, so that these tests check what this layer does with
them: the input checks (exit code 2 before anything runs), the feedback modes per model,
the JSON shape, the journal path and its resumption, failures as outcomes, the figure and
the report's table. The measures themselves are tested in test_gsn.py and test_mfpt.py.
"""

from __future__ import annotations

import json
import math
import sys
import types
from dataclasses import dataclass, field

import numpy as np
import pytest

from fowalk.cli import main
from fowalk.robustness.run import (
    PRESETS,
    RobustnessResult,
    RobustnessSettings,
    check_request,
    feedback_modes,
    run_robustness,
    sigma_key,
)


# --- stand-ins of the two measures ------------------------------------------------------
class _Status:
    def __init__(self, value: str):
        self.value = value


@dataclass(frozen=True)
class FakeGSN:
    fp: str
    norm: float | None
    status: str = "ok"
    max_abs_multiplier: float = 0.6
    message: str = ""

    def to_dict(self) -> dict:
        return {"status": self.status, "fp": self.fp, "norm": self.norm,
                "max_abs_multiplier": self.max_abs_multiplier, "message": self.message}  # fmt: skip


@dataclass(frozen=True)
class FakeEstimate:
    """The fields of ``SurvivalEstimate`` this layer reads."""

    sigma: float
    fp: str
    walkers: int
    falls: int
    censored: int
    max_steps: int
    mfpt: float
    interval: tuple[float, float]
    status: _Status
    message: str = ""
    survival_t: np.ndarray = field(default_factory=lambda: np.array([]))
    survival: np.ndarray = field(default_factory=lambda: np.array([]))
    survival_lo: np.ndarray = field(default_factory=lambda: np.array([]))
    survival_hi: np.ndarray = field(default_factory=lambda: np.array([]))


def fake_estimate(sigma: float, fp: str, walkers: int, max_steps: int) -> FakeEstimate:
    if sigma == 0.0:  # nobody falls on flat ground: a lower bound, an open interval
        return FakeEstimate(sigma, fp, walkers, 0, walkers, max_steps,
                            float(walkers * max_steps), (float(walkers * max_steps), math.inf),
                            _Status("no_falls"), "no walker fell")  # fmt: skip
    t = np.array([1.0, 2.0, 5.0])
    s = np.array([0.8, 0.5, 0.25])
    falls = walkers - 1
    return FakeEstimate(sigma, fp, walkers, falls, 1, max_steps, 10.0 / sigma,
                        (8.0 / sigma, 12.5 / sigma), _Status("ok"), "", t, s,
                        np.clip(s - 0.1, 0, 1), np.clip(s + 0.1, 0, 1))  # fmt: skip


@pytest.fixture
def fake_parts(monkeypatch):
    """Stand-ins for ``fowalk.robustness.gsn`` and ``fowalk.robustness.mfpt``; returns the
    list of their calls ``(name, args, kwargs)``."""
    import fowalk.robustness.mfpt as real_mfpt

    calls: list = []
    behaviour = {"gsn_raises": None, "mfpt_raises": None, "keys_fp": None}

    def gait_sensitivity(params, *, fp="on", **kw):
        calls.append(("gsn", (params,), {"fp": fp, **kw}))
        if behaviour["gsn_raises"]:
            raise behaviour["gsn_raises"]
        return FakeGSN(fp, 0.25 if fp == "on" else None,
                       "ok" if fp == "on" else "unstable", 0.6 if fp == "on" else 1.7)  # fmt: skip

    def run_mfpt(params, sigmas, *, fp=("on", "frozen"), n_walkers=200, max_steps=1000,
                 seed=0, backend="loky", scheduler=None, out=None, **kw):  # fmt: skip
        kwargs = {"fp": tuple(fp), "n_walkers": n_walkers, "max_steps": max_steps, "seed": seed,
                  "backend": backend, "scheduler": scheduler, "out": out}  # fmt: skip
        calls.append(("mfpt", (params, tuple(sigmas)), kwargs))
        if behaviour["mfpt_raises"]:
            raise behaviour["mfpt_raises"]
        key = behaviour["keys_fp"]
        return {(key or m, float(s)): fake_estimate(float(s), m, n_walkers, max_steps)
                for m in fp for s in sigmas}  # fmt: skip

    gsn = types.ModuleType("fowalk.robustness.gsn")
    gsn.gait_sensitivity = gait_sensitivity
    mfpt = types.ModuleType("fowalk.robustness.mfpt")
    mfpt.run_mfpt = run_mfpt
    mfpt.MFPTFileError = real_mfpt.MFPTFileError
    monkeypatch.setitem(sys.modules, "fowalk.robustness.gsn", gsn)
    monkeypatch.setitem(sys.modules, "fowalk.robustness.mfpt", mfpt)
    return _Calls(calls, behaviour)


class _Calls:
    """The stand-ins' calls, and the switches of their behaviour."""

    def __init__(self, calls: list, behaviour: dict):
        self._calls = calls
        self.behaviour = behaviour

    def of(self, name: str) -> list:
        return [c for c in self._calls if c[0] == name]


def _err(capsys, rc: int) -> str:
    cap = capsys.readouterr()
    assert rc == 2, cap
    assert cap.err.startswith("error: ") and cap.err.count("\n") == 1, cap.err
    return cap.err


# --- bad input: exit code 2, named, before anything runs ---------------------------------
@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--sigma", "-0.001"], ["--sigma", "-0.001", "[0, 1] m"]),
        (["--sigma", "0.002,nan"], ["--sigma", "nan", "finite", "[0, 1]"]),
        (["--sigma", "inf"], ["--sigma", "inf", "[0, 1]"]),
        (["--sigma", "0.002,,x"], ["--sigma", "0.002,,x", "[0, 1] m"]),
        (["--max-steps", "0"], ["--max-steps", "0", "[1, 1e+07]"]),
        (["--walkers", "0"], ["--walkers", "0", "[1, 1e+06]"]),
        (["--walkers", "1000001"], ["--walkers", "1000001", "[1, 1e+06]"]),
        (["--walkers", "2.5"], ["--walkers", "2.5", "integer"]),
        (["--seed", "-1"], ["--seed", "-1", "[0, inf)"]),
        (["--preset", "nosuch"], ["preset", "nosuch", "case2", "rimless-wheel"]),
        (["--fp", "sideways"], ["--fp", "sideways"]),
        (["--backend", "threads"], ["--backend", "threads"]),
        (["--scheduler", "tcp://x:1"], ["--scheduler", "dask"]),
        (["--preset", "rimless-wheel", "--fp", "off"], ["--fp off", "rimless-wheel", "n/a"]),
        (["--preset", "bslip", "--fp", "off"], ["--fp off", "bslip"]),
    ],
)
def test_bad_input_exits_2_naming_it(argv, words, capsys, fake_parts, tmp_path):
    out = tmp_path / "rob.nc"
    err = _err(capsys, main(["robustness", *argv, "--out", str(out)]))
    for w in words:
        assert w in err, (w, err)
    assert not fake_parts.of("gsn") and not fake_parts.of("mfpt")  # refused before any run
    assert not out.exists() and not out.with_suffix(".json").exists()


@pytest.mark.parametrize(
    ("kw", "words"),
    [
        ({"sigmas": (-1e-3,)}, ["sigma", "-0.001"]),
        ({"sigmas": (math.nan,)}, ["sigma", "nan"]),
        ({"sigmas": ()}, ["sigma", "()"]),
        ({"walkers": 0}, ["walkers", "0"]),
        ({"walkers": 10**6 + 1}, ["walkers", "1000001"]),
        ({"max_steps": 0}, ["max_steps", "0"]),
        ({"fp": ("off",)}, ["fp", "'off'", "on, frozen"]),
        ({"fp": ()}, ["fp", "()"]),
        ({"backend": "threads"}, ["backend", "threads", "loky"]),
    ],
)
def test_run_robustness_refuses_bad_input(kw, words, fake_parts):
    from fowalk.model.params import ParameterError

    with pytest.raises(ParameterError) as exc:
        run_robustness("case2", **kw)
    for w in words:
        assert w in str(exc.value), (w, str(exc.value))
    assert not fake_parts.of("gsn") and not fake_parts.of("mfpt")


def test_defaults_of_the_spec():
    # the request's defaults are the documented ones, and they pass the checks
    _, label, modes, sig = check_request("case2")
    assert (label, modes, sig) == ("case2", ("on", "frozen"), (0.002, 0.005, 0.01))


# --- feedback modes ---------------------------------------------------------------------
@pytest.mark.parametrize("name", PRESETS)
def test_feedback_modes_per_model(name):
    from fowalk.model.registry import preset

    has_law = name in ("case1", "case2", "case3", "point-foot")
    modes = feedback_modes(preset(name), ("frozen",))
    assert modes == (("frozen",) if has_law else ("n/a",))


# --- the run and its JSON ---------------------------------------------------------------
def test_json_shape_and_values(capsys, fake_parts, tmp_path):
    out = tmp_path / "rob.nc"
    argv = ["robustness", "--preset", "case2", "--sigma", "0.002,0.01", "--walkers", "7",
            "--max-steps", "30", "--seed", "3", "--backend", "serial", "--out", str(out),
            "--json"]  # fmt: skip
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["preset"] == "case2" and s["fp"] == ["on", "frozen"]
    assert set(s["gsn"]) == {"on", "frozen"} and set(s["mfpt"]) == {"on", "frozen"}
    assert s["gsn"]["on"]["norm"] == 0.25 and s["gsn"]["frozen"]["norm"] is None
    assert s["gsn"]["frozen"]["status"] == "unstable"
    keys = {"estimate", "interval", "walkers", "censored", "falls", "status", "message"}
    for m in ("on", "frozen"):
        assert set(s["mfpt"][m]) == {"0.002", "0.01"}
        for k, sigma in (("0.002", 0.002), ("0.01", 0.01)):
            cell = s["mfpt"][m][k]
            assert set(cell) == keys
            assert cell["estimate"] == pytest.approx(10.0 / sigma)
            assert cell["interval"] == pytest.approx([8.0 / sigma, 12.5 / sigma])
            assert (cell["walkers"], cell["falls"], cell["censored"]) == (7, 6, 1)
            assert cell["status"] == "ok"
    # the request reached the measures as given
    (_, (_, sigmas), kw), = fake_parts.of("mfpt")  # fmt: skip
    assert sigmas == (0.002, 0.01)
    assert kw == {"fp": ("on", "frozen"), "n_walkers": 7, "max_steps": 30, "seed": 3,
                  "backend": "serial", "scheduler": None, "out": str(out)}  # fmt: skip
    assert [c[2]["fp"] for c in fake_parts.of("gsn")] == ["on", "frozen"]
    # the summary next to the journal is the printed object
    assert json.loads(out.with_suffix(".json").read_text()) == s


def test_fp_off_runs_the_frozen_mode_only(capsys, fake_parts):
    assert main(["robustness", "--fp", "off", "--sigma", "0.005", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["fp"] == ["frozen"] and list(s["mfpt"]) == ["frozen"]
    assert fake_parts.of("mfpt")[0][2]["fp"] == ("frozen",)


@pytest.mark.parametrize("keys_fp", [None, "n/a"])
def test_a_passive_model_runs_once_as_n_a(keys_fp, capsys, fake_parts):
    # the measures are asked for the model as it is ("on") and may label it either way
    fake_parts.behaviour["keys_fp"] = keys_fp
    assert main(["robustness", "--preset", "rimless-wheel", "--sigma", "0.005", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["fp"] == ["n/a"] and list(s["gsn"]) == ["n/a"] and list(s["mfpt"]) == ["n/a"]
    assert s["mfpt"]["n/a"]["0.005"]["status"] == "ok"
    assert fake_parts.of("mfpt")[0][2]["fp"] == ("on",)
    assert [c[2]["fp"] for c in fake_parts.of("gsn")] == ["on"]


def test_no_falls_is_a_lower_bound_with_an_open_interval(capsys, fake_parts):
    assert main(["robustness", "--fp", "on", "--sigma", "0", "--walkers", "5",
                 "--max-steps", "40", "--json"]) == 0  # fmt: skip
    cell = json.loads(capsys.readouterr().out)["mfpt"]["on"]["0"]
    assert cell["status"] == "no_falls" and cell["estimate"] == 200.0
    assert cell["interval"] == [200.0, None]  # JSON has no infinity


def test_the_journal_is_handed_on_untouched_for_a_rerun(capsys, fake_parts, tmp_path):
    # resumption is the MFPT's: this layer must neither delete nor rewrite the journal
    out = tmp_path / "rob.nc"
    out.write_bytes(b"journal of an earlier run")
    seen = []
    original = sys.modules["fowalk.robustness.mfpt"].run_mfpt

    def spy(*a, **kw):
        seen.append(out.read_bytes())
        return original(*a, **kw)

    sys.modules["fowalk.robustness.mfpt"].run_mfpt = spy
    for _ in range(2):
        assert main(["robustness", "--sigma", "0.005", "--out", str(out), "--json"]) == 0
    assert seen == [b"journal of an earlier run"] * 2
    assert [c[2]["out"] for c in fake_parts.of("mfpt")] == [str(out)] * 2


def test_a_failing_part_is_an_outcome(capsys, fake_parts):
    fake_parts.behaviour["gsn_raises"] = RuntimeError("no orbit")
    assert main(["robustness", "--sigma", "0.005", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["gsn"]["on"]["status"] == "failed" and "no orbit" in s["gsn"]["on"]["message"]
    assert s["mfpt"]["on"]["0.005"]["status"] == "ok"  # the other part still ran
    fake_parts.behaviour["gsn_raises"] = None
    fake_parts.behaviour["mfpt_raises"] = MemoryError("worker died")
    assert main(["robustness", "--sigma", "0.005"]) == 0
    text = capsys.readouterr().out
    assert "0.25" in text and "failed" in text and "worker died" in text


def test_text_output_has_one_row_per_mode(capsys, fake_parts):
    assert main(["robustness", "--sigma", "0.002,0.01"]) == 0
    out = capsys.readouterr().out
    rows = [ln.split()[0] for ln in out.splitlines()[3:5]]
    assert rows == ["on", "frozen"], out
    assert "unstable (max abs(λ) 1.700)" in out and "1e+03 [800, 1.25e+03]" in out


def test_to_dict_of_a_result_without_runs():
    r = RobustnessResult("case2", ("on",), (0.005,), 3, 10, 0, failures={"mfpt": "X: y"})
    d = r.to_dict()
    assert d["gsn"]["on"]["status"] == "failed"
    assert d["mfpt"]["on"][sigma_key(0.005)]["message"] == "X: y"


# --- the figure -------------------------------------------------------------------------
def _estimates() -> dict:
    """Real estimates of hand-made walks: none falls on flat ground; on rough ground two of
    four fall, after 1 and 3 completed steps (Kaplan-Meier: 3/4, then 2/4), cap 20."""
    from fowalk.robustness.mfpt import estimate_survival

    walks = {0.0: ([20, 20, 20, 20], [False] * 4),
             0.01: ([1, 3, 20, 20], [True, True, False, False])}  # fmt: skip
    return {(m, s): estimate_survival(np.array(st), np.array(fl), sigma=s, fp=m, max_steps=20)
            for m in ("on", "frozen") for s, (st, fl) in walks.items()}  # fmt: skip


def test_draw_survival_into_a_given_ax():
    from matplotlib.figure import Figure

    from fowalk.viz.robustness import draw_survival

    ax = Figure().subplots()
    est = _estimates()
    assert draw_survival(ax, est, title="case2") is ax
    lines = ax.get_lines()
    assert len(lines) == 4  # one per (mode, sigma)
    for line in lines:
        x, y = line.get_xdata(), line.get_ydata()
        assert x[0] == 0 and y[0] == 1.0  # everybody walks at step 0
        assert x[-1] == 20  # to the cap
    by_label = {ln.get_label(): ln for ln in lines}
    bound = est[("on", 0.0)].mfpt  # no falls: the label gives the lower bound
    flat = by_label[f"σ 0 mm, fp on: MFPT > {bound:.3g}"]
    assert np.all(flat.get_ydata() == 1.0)  # nobody fell
    rough = by_label["σ 10 mm, fp frozen: MFPT 23"]  # (1 + 3 + 20 + 20 + 2 falls) / 2
    assert rough.get_linestyle() == "--"
    # the Kaplan-Meier steps by hand: 1 until the first fall, 3/4, then 2/4 to the cap
    assert sorted(set(np.round(rough.get_ydata(), 12))) == [0.5, 0.75, 1.0]
    assert rough.get_ydata()[-1] == 0.5


def test_an_estimate_without_walks_draws_nothing():
    from matplotlib.figure import Figure

    from fowalk.robustness.mfpt import estimate_survival
    from fowalk.viz.robustness import draw_survival

    empty = estimate_survival(np.zeros(0, int), np.zeros(0, bool), sigma=0.01, fp="on",
                              max_steps=20)  # fmt: skip
    ax = draw_survival(Figure().subplots(), {("on", 0.01): empty})
    assert ax.get_lines() == []  # not a flat line at 1, which would read as "nobody fell"


def test_plot_survival_one_panel_per_result(tmp_path):
    from fowalk.viz.robustness import plot_survival

    rs = [RobustnessResult(p, ("on", "frozen"), (0.0, 0.01), 10, 20, 0, mfpt=_estimates())
          for p in ("case1", "case2", "case3")]  # fmt: skip
    fig = plot_survival(rs, tmp_path / "s.png", ncols=2)
    visible = [ax for ax in fig.axes if ax.axison]
    assert [ax.get_title() for ax in visible] == ["case1", "case2", "case3"]
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --- the report's section ---------------------------------------------------------------
def test_report_section_renders_the_table():
    from fowalk.report import format_robustness_section

    st = RobustnessSettings(presets=("case2", "rimless-wheel", "bslip"), sigmas=(0.002, 0.01))
    case2 = RobustnessResult(
        "case2", ("on", "frozen"), st.sigmas, 5, 20, 0,
        gsn={"on": FakeGSN("on", 0.25), "frozen": FakeGSN("frozen", None, "unstable", 0.6, "m")},
        mfpt={(m, s): fake_estimate(s, m, 5, 20) for m in ("on", "frozen") for s in st.sigmas},
    )  # fmt: skip
    wheel = RobustnessResult("rimless-wheel", ("n/a",), st.sigmas, 5, 20, 0,
                             gsn={"n/a": FakeGSN("n/a", 0.5)},
                             mfpt={("n/a", 0.002): fake_estimate(0.0, "n/a", 5, 20)},
                             failures={"mfpt": "solver: one cell"})  # fmt: skip
    presets = {"case2": case2.to_dict(), "rimless-wheel": wheel.to_dict(),
               "bslip": {"status": "failed", "message": "RuntimeError: no gait"}}  # fmt: skip
    r = {"settings": st.to_dict(), "elapsed_s": 12.0, "figures": ["robustness_survival.png"],
         "presets": presets}  # fmt: skip
    md = format_robustness_section(r, "full")
    assert md.startswith("## How large a disturbance does each gait survive?")
    table = [ln for ln in md.splitlines() if ln.startswith("|")]
    head = [c.strip() for c in table[0].strip("|").split("|")]
    assert head == ["preset", "fp", "GSN", "MFPT, σ 2 mm (steps)", "MFPT, σ 10 mm (steps)"]
    rows = [[c.strip() for c in ln.strip("|").split("|")] for ln in table[2:]]
    assert rows[0] == ["case2", "on", "0.25", "5e+03 [4e+03, 6.25e+03]", "1e+03 [800, 1.25e+03]"]
    assert rows[1][:3] == ["case2", "frozen", "unstable (max abs(λ) 0.600)"]
    assert rows[2] == ["rimless-wheel", "n/a", "0.5", "> 100", "failed"]
    assert rows[3][:3] == ["bslip", "—", "failed: RuntimeError: no gait"]
    assert "rimless-wheel, mfpt: solver: one cell" in md and "`robustness_survival.png`" in md


@pytest.mark.parametrize("quick", [False, True])
def test_report_settings_cover_every_preset(quick):
    from fowalk.report import report_robustness_settings

    s = report_robustness_settings(quick)
    assert s.presets == PRESETS and set(s.fp) == {"on", "frozen"}
    check_request("case2", **s.run_kwargs())  # valid


def test_report_stage_writes_the_figure_and_one_journal_per_preset(fake_parts, tmp_path,
                                                                   monkeypatch):  # fmt: skip
    import dataclasses

    import fowalk.report as report

    small = RobustnessSettings(presets=("case2", "compass-gait"), sigmas=(0.01,), walkers=4,
                               max_steps=10)  # fmt: skip
    monkeypatch.setattr(report, "report_robustness_settings",
                        lambda quick: dataclasses.replace(small, name="t"))  # fmt: skip
    r = report._robustness(True, tmp_path, log=False)
    assert list(r["presets"]) == ["case2", "compass-gait"]
    assert [c[2]["out"] for c in fake_parts.of("mfpt")] == [
        str(tmp_path / "robustness" / "case2.nc"),
        str(tmp_path / "robustness" / "compass-gait.nc"),
    ]
    assert r["figures"] == ["robustness_survival.png"]
    assert (tmp_path / "robustness_survival.png").is_file()
    md = report.format_robustness_section(r, "quick")
    rows = [[c.strip() for c in ln.strip("|").split("|")][:2] for ln in md.splitlines()
            if ln.startswith("|")][2:]  # fmt: skip
    assert rows == [["case2", "on"], ["case2", "frozen"], ["compass-gait", "n/a"]]


def test_a_journal_of_another_request_exits_2(capsys, fake_parts, tmp_path):
    from fowalk.robustness.mfpt import MFPTFileError

    fake_parts.behaviour["mfpt_raises"] = MFPTFileError("made with different settings")
    err = _err(capsys, main(["robustness", "--out", str(tmp_path / "r.nc")]))
    assert "--out" in err and "different settings" in err


# --- the real measures, end to end ------------------------------------------------------
@pytest.mark.slow  # two short Monte Carlo runs and orbit searches of case 2
def test_the_real_run_resumes_its_journal(capsys, tmp_path):
    out = tmp_path / "rob.nc"
    argv = ["robustness", "--preset", "case2", "--fp", "on", "--sigma", "0.005,0.02",
            "--walkers", "8", "--max-steps", "20", "--backend", "serial", "--out", str(out),
            "--json"]  # fmt: skip
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["fp"] == ["on"] and not first["failures"], first["failures"]
    assert first["gsn"]["on"]["status"] == "ok" and first["gsn"]["on"]["norm"] > 0
    for cell in first["mfpt"]["on"].values():
        assert cell["falls"] + cell["censored"] == 8
        if cell["status"] == "ok":
            lo, hi = cell["interval"]
            assert lo <= cell["estimate"] <= hi
    assert out.is_file()
    assert main(argv) == 0  # the rerun resumes: the same walks, the same numbers
    again = json.loads(capsys.readouterr().out)
    assert again["mfpt"] == first["mfpt"] and again["gsn"]["on"] == first["gsn"]["on"]
