"""Any model through the command line: by preset, by file, by installed entry point.

The example model (``examples/damped_slip.py``) is run through the CLI and checked against
an independent integration of its own equations (scipy's ``solve_ivp`` with its event
location, which shares no code with the engines); small models written here check the
entry-point lookup and that every bad model is an ``error:`` line with exit code 2.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fowalk.cli import main
from fowalk.model.interface import load_model
from fowalk.stability.results import pairing_distance

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = str(ROOT / "examples" / "damped_slip.py")


def run(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fowalk.cli", *args], capture_output=True,
                          text=True, timeout=900, env=env)  # fmt: skip


def _json(r: subprocess.CompletedProcess) -> dict:
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stdout  # one JSON object, nothing else on stdout
    return json.loads(lines[0])


def _err(capsys, rc: int) -> str:
    cap = capsys.readouterr()
    assert rc == 2, cap
    assert cap.err.startswith("error: ") and cap.err.count("\n") == 1, cap.err
    return cap.err


# ---------------------------------------------------------------------------------------
# Small models, as a user would write them
# ---------------------------------------------------------------------------------------
#: A unit oscillator that logs each zero crossing of X: modes UP (X > 0) and DOWN.
OSCILLATOR = """
import enum
from dataclasses import dataclass

import numpy as np

from fowalk.model.interface import EventSection, Guard, ModelParams, Transition, param, param_index

NAME = "{name}"


@dataclass(frozen=True)
class Params(ModelParams):
    omega: float = param(1.0, unit="rad/s", range=(0.0, 100.0), open_lo=True,
                         doc="angular frequency", source="chosen for the test")


P = param_index(Params)


class State(enum.IntEnum):
    X = 0
    V = 1


class Mode(enum.IntEnum):
    UP = 0
    DOWN = 1


def flow(t, y, p, mode):
    return (y[State.V], -p[P.omega] * p[P.omega] * y[State.X])


def above(t, y, p):
    return {above}


def below(t, y, p):
    return -y[State.X]


GUARDS = {{Mode.UP: (Guard("down", above{chain}),), Mode.DOWN: (Guard("up", below),)}}
TRANSITIONS = {{(Mode.UP, "down"): Transition({after_down}),
               (Mode.DOWN, "up"): Transition(Mode.UP)}}


def _lift(z, params):
    return 0.0, np.array([0.0, float(z[0])]), Mode.DOWN


SECTIONS = {{"down": EventSection("down", "down", ("V",), _lift)}}


def start(params):
    return 0.0, np.array([1.0, 0.0]), Mode.UP


def measures(result):
    t = result.event_times("down")
    return {{"period_s": float(t[-1] - t[-2])}} if len(t) > 1 else {{}}
"""


def oscillator(path: Path, name: str = "oscillator", **kw: str) -> str:
    """Write the oscillator model (with the replacements ``kw``) to ``path``."""
    fields = {"name": name, "above": "y[State.X]", "chain": "", "after_down": "Mode.DOWN"}
    path.write_text(textwrap.dedent(OSCILLATOR.format(**{**fields, **kw})))
    return str(path)


# ---------------------------------------------------------------------------------------
# The example through the CLI
# ---------------------------------------------------------------------------------------
def test_params_of_the_example(tmp_path, capsys):
    assert main(["params", "--model", EXAMPLE, "--json", "--fields"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    k = rows["stiffness_Npm"]
    assert (k["unit"], k["valid"], k["default"]) == ("N/m", "(0, 1e+07]", 13969.0)
    assert "Geyer" in k["source"]
    assert rows["slope_rad"]["value"] == 0.01
    # the values alone (--json) are a --params file: a round trip gives the same values
    assert main(["params", "--model", EXAMPLE, "--set", "damping_Nspm=45", "--json"]) == 0
    f = tmp_path / "p.json"
    f.write_text(capsys.readouterr().out)
    assert main(["params", "--model", EXAMPLE, "--params", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["damping_Nspm"] == 45.0
    # the text table names unit, range and source
    assert main(["params", "--model", EXAMPLE]) == 0
    out = capsys.readouterr().out
    assert "damping_Nspm" in out and "N s/m" in out and "[0, 10000]" in out


def _event(g, pv):
    """``g`` as a terminal ``solve_ivp`` event, positive to non-positive."""

    def ev(s, x):
        return float(g.fn(s, x, pv, *g.args))

    ev.terminal, ev.direction = True, -1
    return ev


def _independent_step(params, z: np.ndarray, *, rtol: float = 1e-11) -> tuple[float, np.ndarray]:
    """The example's step map from the left midstance ``z = (Y, VX, VY)`` to the next
    midstance, integrated by ``solve_ivp`` with its own event location (the model's
    numpy functions; no engine code)."""
    mod = load_model(EXAMPLE).module
    pv = params.vector()
    t, y, mode = mod._lift(z, params)
    for _ in range(10):
        guards = mod.GUARDS[mode]
        events = [_event(g, pv) for g in guards]
        sol = solve_ivp(lambda s, x, m=mode: mod.flow(s, x, pv, m), (t, t + 5.0), y,
                        events=events, rtol=rtol, atol=rtol, method="DOP853")  # fmt: skip
        i = next(k for k, te in enumerate(sol.t_events) if te.size)
        g = guards[i]
        assert g.kind == "transition", g.name
        t, y = float(sol.t_events[i][0]), sol.y_events[i][0].copy()
        tr = mod.TRANSITIONS.get((mode, g.key)) or mod.TRANSITIONS[(mode, g.name)]
        if tr.reset is not None:
            args = g.args if tr.args is None else tr.args
            y[list(tr.slots)] = tr.reset(t, y, pv, *args)
        mode = tr.next_mode
        if g.name == "midstance":
            return t, y[[mod.State.Y, mod.State.VX, mod.State.VY]]
    raise AssertionError("no midstance within ten events")


def test_simulate_the_example():
    s = _json(run("simulate", "--model", EXAMPLE, "--engine", "reference", "--duration", "5",
                  "--json"))  # fmt: skip
    assert (s["model"], s["preset"], s["outcome"]) == ("damped-slip", "damped-slip", "ok")
    names = [e["name"] for e in s["events"]]
    # every step: touchdown of the swing leg, lift-off of the trailing leg, midstance
    assert names[: 3 * (len(names) // 3)] == ["touchdown", "liftoff", "midstance"] * (
        len(names) // 3)  # fmt: skip
    # ... through the modes of the model's transition table
    modes = {(e["mode_before"], e["mode_after"]) for e in s["events"]}
    assert modes == {("AHEAD", "DOUBLE"), ("DOUBLE", "BEHIND"), ("BEHIND", "AHEAD")}
    # the first step from the default start against the independent integration (the
    # reference engine at rtol 1e-10, solve_ivp's DOP853 at 1e-11): measured 3e-12 s apart;
    # 1e-9 s is a hundred times the integrators' tolerance on a 0.45 s step
    mod = load_model(EXAMPLE).module
    t_mid, _ = _independent_step(mod.Params(), np.array(mod.GAIT_GUESS))
    t_cli = next(e["t"] for e in s["events"] if e["name"] == "midstance")
    assert abs(t_cli - t_mid) < 1e-9
    m = s["measures"]
    assert set(m) == {"step_time_s", "step_length_m", "speed_mps", "double_support_frac"}
    assert abs(m["speed_mps"] - m["step_length_m"] / m["step_time_s"]) < 1e-12
    assert 0.0 < m["double_support_frac"] < 1.0


def test_walker_only_commands_refuse_other_models(capsys):
    err = _err(capsys, main(["switch-off", "--model", EXAMPLE]))
    assert "walker model only" in err and "damped-slip" in err
    err = _err(capsys, main(["switch-off", "--preset", "rimless-wheel"]))
    assert "walker model only" in err and "rimless-wheel" in err
    err = _err(capsys, main(["compare", "--presets", "case2", "rimless-wheel"]))
    assert "walker model only" in err and "rimless-wheel" in err
    err = _err(capsys, main(["simulate", "--preset", "rimless-wheel", "--from-midstride"]))
    assert "--from-midstride" in err
    err = _err(capsys, main(["simulate", "--model", EXAMPLE, "--fig", "x.png"]))
    assert "--fig" in err


def test_run_file_of_another_model(tmp_path, capsys):
    # a built-in model's run is saved and loads back; its figure is the walker's only
    f = tmp_path / "run.npz"
    assert main(["simulate", "--preset", "rimless-wheel", "--engine", "reference",
                 "--duration", "3", "--out", str(f), "--json"]) == 0  # fmt: skip
    s = json.loads(capsys.readouterr().out)
    assert s["out"] == str(f) and f.is_file()
    from fowalk.sim.runfile import load_run

    r = load_run(f)
    assert r.model.name == "rimless-wheel"
    assert [e.t for e in r.events] == [e["t"] for e in s["events"]]  # the same run
    err = _err(capsys, main(["plot", str(f)]))
    assert "walker model only" in err and "rimless-wheel" in err
    # a model from a file has no name to load its run by: refused before the run
    err = _err(capsys, main(["simulate", "--model", EXAMPLE, "--out", str(tmp_path / "x.npz")]))
    assert "--out" in err and "entry point" in err


# ---------------------------------------------------------------------------------------
# Bad models and bad input: one error line, exit code 2
# ---------------------------------------------------------------------------------------
def test_bad_model_files(tmp_path, capsys):
    err = _err(capsys, main(["params", "--model", str(tmp_path / "missing.py")]))
    assert "missing.py" in err and "does not exist" in err

    broken = tmp_path / "broken.py"
    broken.write_text("def flow(:\n")
    err = _err(capsys, main(["simulate", "--model", str(broken)]))
    assert "failed to import" in err and "SyntaxError" in err

    lacking = tmp_path / "lacking.py"
    lacking.write_text(Path(oscillator(tmp_path / "full.py")).read_text().replace(
        "SECTIONS = ", "_SECTIONS = "))  # fmt: skip
    err = _err(capsys, main(["params", "--model", str(lacking)]))
    assert "does not define SECTIONS" in err

    # equations that do not bind: flow returns one entry for a state of two
    short = tmp_path / "short.py"
    short.write_text(
        Path(tmp_path / "full.py")
        .read_text()
        .replace(
            "return (y[State.V], -p[P.omega] * p[P.omega] * y[State.X])", "return (y[State.V],)"
        )
    )
    err = _err(capsys, main(["simulate", "--model", str(short), "--engine", "reference",
                             "--json"]))  # fmt: skip
    assert "flow" in err and "entries" in err

    # equations that do not compile for numba (the compiled engine): a Python builtin
    # numba cannot type; the reference engine runs them (plain Python)
    untyped = tmp_path / "untyped.py"
    untyped.write_text(
        Path(tmp_path / "full.py")
        .read_text()
        .replace(
            "-p[P.omega] * p[P.omega] * y[State.X]",
            "-p[P.omega] * (0.0 * id(p) + 1.0) * y[State.X]",
        )
    )
    err = _err(capsys, main(["simulate", "--model", str(untyped), "--duration", "1", "--json"]))
    assert "does not compile for numba" in err and "flow" in err
    assert main(["simulate", "--model", str(untyped), "--engine", "reference", "--duration",
                 "1", "--json"]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out)["outcome"] == "ok"


def test_bad_preset_and_parameters(tmp_path, capsys):
    f = oscillator(tmp_path / "osc.py")
    err = _err(capsys, main(["params", "--model", f, "--preset", "nonesuch"]))
    assert "nonesuch" in err and "oscillator" in err  # names the valid presets
    err = _err(capsys, main(["params", "--model", f, "--set", "omega=-2"]))
    assert "omega = -2.0 rad/s is out of range; valid range (0, 100] rad/s" in err
    err = _err(capsys, main(["params", "--model", f, "--set", "mass_kg=2"]))
    assert "unknown parameter 'mass_kg'; valid names: omega" in err
    err = _err(capsys, main(["params", "--model", EXAMPLE, "--set", "slope_rad=nan"]))
    assert "slope_rad = nan is not a finite number" in err
    err = _err(capsys, main(["params", "--preset", "rimless-wheel", "--set", "n_spokes=8.5"]))
    assert "n_spokes = '8.5' is not an integer" in err
    # an integer field reads an integer from text and from a file; a float field a float
    assert main(["params", "--preset", "rimless-wheel", "--set", "n_spokes=10", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_spokes"] == 10
    toml = tmp_path / "p.toml"
    toml.write_text("n_spokes = 12\nleg_length_m = 2\n")
    assert main(["params", "--preset", "rimless-wheel", "--params", str(toml), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["n_spokes"], d["leg_length_m"]) == (12, 2.0)
    assert isinstance(d["n_spokes"], int) and isinstance(d["leg_length_m"], float)
    err = _err(capsys, main(["params", "--model", "no-such-model"]))
    assert "no-such-model" in err and "rimless-wheel" in err


def test_guard_that_never_fires_and_one_that_fires_forever(tmp_path):
    # a guard that stays positive: the run reaches its duration, outcome ok, no events
    never = oscillator(tmp_path / "never.py", above="2.0 + y[State.X]")
    s = _json(run("simulate", "--model", never, "--engine", "reference", "--duration", "3",
                  "--json"))  # fmt: skip
    assert s["outcome"] == "ok" and s["events"] == [] and s["message"]
    # a chained guard that is negative at once and stays so after its own transition:
    # an endless chain of simultaneous events is a Zeno outcome with a message
    stuck = oscillator(tmp_path / "stuck.py", above="-1.0 + 0.0 * y[State.X]",
                       chain=", chain=True", after_down="Mode.UP")  # fmt: skip
    s = _json(run("simulate", "--model", stuck, "--engine", "reference", "--duration", "3",
                  "--json"))  # fmt: skip
    assert s["outcome"] == "zeno" and "zeno" in s["message"]


# ---------------------------------------------------------------------------------------
# Installed models: the entry-point group fowalk.models
# ---------------------------------------------------------------------------------------
def test_installed_model_is_found(tmp_path):
    site = tmp_path / "site"
    pkg = site / "mymodels"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    oscillator(pkg / "tiny.py", name="mymodel")
    dist = site / "mymodels-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mymodels\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[fowalk.models]\nmymodel = mymodels.tiny\n")
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]),
    }
    models = {m["name"]: m for m in _json(run("models", "--json", env=env))["models"]}
    assert models["mymodel"]["kind"] == "installed"
    assert models["mymodel"]["module"] == "mymodels.tiny"
    assert models["mymodel"]["presets"] == ["mymodel"]
    assert models["walker"]["presets"][:3] == ["case1", "case2", "case3"]
    s = _json(run("simulate", "--model", "mymodel", "--engine", "reference", "--duration",
                  "20", "--json", env=env))  # fmt: skip
    assert s["model"] == "mymodel" and s["outcome"] == "ok"
    # a unit oscillator crosses zero downwards once per period 2 pi; the events are
    # located to the integrator's tolerance (rtol 1e-10): 1e-8
    assert abs(s["measures"]["period_s"] - 2.0 * np.pi) < 1e-8
    assert [e["name"] for e in s["events"]][:4] == ["down", "up", "down", "up"]


# ---------------------------------------------------------------------------------------
# Orbits of any model: the same JSON object
# ---------------------------------------------------------------------------------------
ORBIT_KEYS = {"converged", "residual", "section", "multipliers", "max_modulus", "stable",
              "method_agreement"}  # fmt: skip


def _check_orbit_json(out: dict) -> np.ndarray:
    """The keys every model's orbit has; returns the multipliers (complex, shape (dim,))."""
    assert ORBIT_KEYS <= set(out), ORBIT_KEYS - set(out)
    assert out["converged"] is True, out.get("message")
    sec = out["section"]
    assert len(sec["names"]) == len(sec["fixed_point"]) == len(out["multipliers"])
    assert all(len(m) == 2 for m in out["multipliers"])  # [re, im] pairs
    mults = np.array([complex(a, b) for a, b in out["multipliers"]])
    assert out["max_modulus"] == pytest.approx(np.abs(mults).max(), rel=1e-12)
    return mults


@pytest.mark.slow
def test_orbit_of_the_example():
    out = _json(run("orbit", "--model", EXAMPLE, "--json"))
    mults = _check_orbit_json(out)
    assert out["section"]["names"] == ["Y", "VX", "VY"]
    z = np.array(out["section"]["fixed_point"])
    params = load_model(EXAMPLE).module.Params()
    # a fixed point of the independent step map too: the orbit's residual plus the two
    # integrations' error over one step (rtol 1e-10 and 1e-11) is ~1e-10; 1e-8
    _, pz = _independent_step(params, z)
    assert np.abs(pz - z).max() < 1e-8
    # its multipliers by central differences of the independent map (h 1e-5: truncation
    # ~h^2, integration error / h ~1e-6); 1e-4
    h = 1e-5
    jac = np.column_stack([(_independent_step(params, z + h * e)[1]
                            - _independent_step(params, z - h * e)[1]) / (2 * h)
                           for e in np.eye(3)])  # fmt: skip
    ref = np.linalg.eigvals(jac)
    assert pairing_distance(mults, ref) < 1e-4
    assert out["stable"] is True and out["max_modulus"] < 1.0
    # fd, saltation and shooting differentiate one map (the walker's measured agreement
    # is ~2e-8); 1e-6
    assert out["method_agreement"] < 1e-6


@pytest.mark.slow
def test_step_and_stride_maps_of_the_example():
    # two sections of one gait: the stride map is the step map applied twice, so at the
    # symmetric gait its multipliers are the squares of the step map's (measured 3e-9
    # apart, the finite differences' own spread ~1e-8); 1e-6
    step = _json(run("orbit", "--model", EXAMPLE, "--engine", "reference", "--json"))
    stride = _json(run("orbit", "--model", EXAMPLE, "--engine", "reference", "--section",
                       "stride", "--json"))  # fmt: skip
    mu_step, mu_stride = _check_orbit_json(step), _check_orbit_json(stride)
    assert pairing_distance(mu_stride, mu_step**2) < 1e-6
    assert abs(stride["period"] - 2 * step["period"]) < 1e-9  # return times, s
    assert np.allclose(stride["section"]["fixed_point"], step["section"]["fixed_point"],
                       rtol=0, atol=1e-8)  # one gait: the Newton tolerance  # fmt: skip
    # all three methods ran on both maps
    for out in (step, stride):
        assert all(m["status"] == "success" for m in out["methods"].values())


@pytest.mark.slow
def test_orbit_of_the_simplest_walker():
    out = _json(run("orbit", "--preset", "simplest-walker", "--set", "slope_rad=0.009",
                    "--json"))  # fmt: skip
    mults = _check_orbit_json(out)
    # the long-period gait of Garcia et al. (1998) at gamma = 0.009: eigenvalues printed
    # as -0.191 +- 0.556 i; fowalk's differ by ~1.6e-3 (docs/validation.md says why); 3e-3
    top = mults[np.argsort(-np.abs(mults))[:2]]
    assert pairing_distance(top, np.array([-0.191 + 0.556j, -0.191 - 0.556j])) < 3e-3
    assert out["stable"] is True
    assert out["method_agreement"] < 1e-6


@pytest.mark.slow
def test_basin_of_the_example(tmp_path):
    out = _json(run("basin", "--model", EXAMPLE, "--axes", "VX,VY", "--grid", "3", "--strides",
                    "80", "--backend", "serial", "--engine", "reference", "--out",
                    str(tmp_path / "b.nc"), "--json"))  # fmt: skip
    assert out["complete"] and out["axes"] == ["VX", "VY"] and out["preset"] == "damped-slip"
    assert sum(out["fractions"].values()) == pytest.approx(1.0, abs=1e-12)
    # the middle cell is the fixed point: it converges (80 steps at |lambda| 0.887 shrink a
    # start error by 7e-5, below the sweep's 1e-3)
    assert out["fraction_converged"] >= 1 / 9
    assert out["fractions"]["undecided"] == 0.0


@pytest.mark.slow
def test_bench_of_the_example_file():
    """``fowalk bench --model FILE`` times both engines on the example and checks them
    against each other: the same events, states within 1e-8 and event times within 1e-9 s
    (the agreement the walker's bench holds, docs/performance.md)."""
    r = run("bench", "--model", EXAMPLE, "--json")
    assert r.returncode == 0, r.stderr
    out = _json(r)
    assert out["model"] == "damped-slip" and out["preset"] == "damped-slip"
    assert out["same_events"] is True
    assert out["max_state_diff"] < 1e-8
    assert out["max_event_time_diff"] < 1e-9
    bad = run("bench", "--model", EXAMPLE, "--preset", "nope")
    assert bad.returncode == 2 and "preset = 'nope' is not valid" in bad.stderr
