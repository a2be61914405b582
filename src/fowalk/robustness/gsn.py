"""The gait sensitivity norm (Hobbelen & Wisse 2007, IEEE T-RO 23:1213).

A periodic gait's stride map, linearised about its fixed point in the disturbances of each
stride, is a discrete linear system

    ``v_{k+1} = A v_k + B e_k``,   ``g_k = C v_k + D e_k``,

with ``v`` the deviation of the state at the section, ``e`` unit-variance white inputs (the
heights of the stride's footholds relative to the previous ones, m; a horizontal push of the
mass, m/s) and ``g`` the deviations of gait indicators (step or stride time, length, speed,
heel-off timing). The gait sensitivity norm is the H2 norm of that system: the root of the
summed stationary variances of the indicators, ``sqrt(trace(D D^T + C W C^T))`` with ``W =
A W A^T + B B^T``. It says how strongly the gait reacts to the disturbances it is meant to
reject; :func:`gsn_monte_carlo` checks the prediction against walkers on random ground.

The coordinates (the charts below) are relative to the stance foothold, so that the
linear map is the same at every stride on uneven ground: the mass height of the walker is
measured from its stance foot's foothold; the passive models' post-impact angles are
relative already.

* The walker (ankle, point-foot): the stroboscopic section of the stride map (left single
  support at the section's clock phase) plus ``d``, the height of the swing foot's foothold
  relative to the stance foothold (the engines set it at lift-off, so it is part of the
  state at the section), plus three entries that remember the last left touchdown (time,
  mass position and heel position relative to the section's), from which the indicators
  between touchdowns are formed: ``stride_time`` (s), ``stride_length`` (m, of the left
  heel), ``speed`` (m/s, of the mass) and, for the ankle model, ``heel_off`` (the left clock
  phase at heel-off). A map iteration is a stride, with two footholds: ``ground_l`` (where
  the left foot lands, relative to the right's foothold) and ``ground_r`` (the right foot's
  next foothold, relative to the left's).
* The passive models (one step per map iteration, at heel strike): the dynamic state just
  after the impact, one foothold (``ground``) and the indicators ``step_time``,
  ``step_length`` (along the slope) and ``speed``.

The Jacobians are central finite differences of single strides (a push splits the stride
in two runs at ``push_phase``; ``d`` is varied through two strides, because a run starts
with its swing foot's foothold at the stance foot's height).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from fowalk.maps.returnmap import crossing_index
from fowalk.robustness._charts import (
    RTOL,
    _Chart,
    _jacobians,
    _StepChart,
    _WalkerChart,
)
from fowalk.stability.orbits import (
    NoFeedback,
    StrideFailed,
    find_orbit,
    frozen_placement,
    map_jacobian,
)
from fowalk.util import dumps

__all__ = ["GSNCheck", "GSNResult", "GSNStatus", "gait_sensitivity", "gsn_monte_carlo", "h2_norm"]


def _plain(d: dict) -> dict:
    """``d`` as plain JSON data (numpy and complex values through :func:`fowalk.util.dumps`)."""
    return json.loads(dumps(d))


#: A multiplier of modulus at or above ``1 - UNIT_TOL`` counts as unstable: finite
#: differences resolve the multipliers to about 1e-7 (the bslip's exact energy multiplier 1
#: comes out as 1 +- 1e-8), and at modulus 1 the H2 norm is unbounded.
UNIT_TOL = 1e-6
#: Default finite-difference step: relative to the section's scales for the state, m for a
#: foothold, m/s for a push. Central differences: truncation ~ eps^2, noise ~ RTOL / eps,
#: both below 1e-6 of the entries at 1e-5.
EPS = 1e-5
FP_VALUES = ("on", "frozen", "n/a")
INPUTS = ("ground", "push")


class GSNStatus(enum.Enum):
    """Outcome of :func:`gait_sensitivity`; ``value`` is the code written to JSON."""

    OK = "ok"
    UNSTABLE = "unstable"
    NO_GAIT = "no_gait"
    FAILED = "failed"

    @property
    def message(self) -> str:
        """General description of the status."""
        return _MESSAGES[self]

    @property
    def ok(self) -> bool:
        """True for :attr:`OK`."""
        return self is GSNStatus.OK


_MESSAGES = {
    GSNStatus.OK: "the gait sensitivity norm was computed",
    GSNStatus.UNSTABLE: "the linearised stride map is not stable (max |lambda| >= 1): the "
    "indicator variances grow without bound",
    GSNStatus.NO_GAIT: "no periodic gait was found",
    GSNStatus.FAILED: "a stride of the linearisation failed",
}


def h2_norm(A: Any, B: Any, C: Any, D: Any) -> float:
    """H2 norm of the discrete system ``v+ = A v + B e``, ``g = C v + D e``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    D : array_like, shape (p, m)

    Returns
    -------
    float
        ``sqrt(trace(D D^T + C W C^T))``, ``W`` the solution of ``W = A W A^T + B B^T``
        (:func:`scipy.linalg.solve_discrete_lyapunov`): the root of the summed stationary
        variances of ``g`` under unit white noise ``e``, equal to ``sqrt(||D||_F^2 +
        sum_{k>=0} ||C A^k B||_F^2)``.

    Raises
    ------
    ValueError
        ``max |eig A| >= 1`` (the sum diverges), or the shapes do not fit.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C, D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if A.shape != (n, n) or B.shape != (n, m) or C.shape != (p, n) or D.shape != (p, m):
        raise ValueError(f"shapes do not fit: A {A.shape}, B {B.shape}, C {C.shape}, D "
                         f"{D.shape}; expected (n, n), (n, m), (p, n), (p, m)")  # fmt: skip
    rho = float(np.max(np.abs(np.linalg.eigvals(A)))) if n else 0.0
    if not rho < 1.0:
        raise ValueError(f"A has max |eig| = {rho:.6g} >= 1: the H2 norm is unbounded")
    W = scipy.linalg.solve_discrete_lyapunov(A, B @ B.T)
    return float(np.sqrt(np.trace(D @ D.T + C @ W @ C.T)))


def _variances(A, B, C, D) -> np.ndarray:
    W = scipy.linalg.solve_discrete_lyapunov(A, B @ B.T)
    return np.diag(C @ W @ C.T + D @ D.T)


@dataclass(frozen=True)
class GSNResult:
    """The gait sensitivity norm of one gait under one foot-placement mode.

    Attributes
    ----------
    status : GSNStatus
    fp : str
        ``"on"`` (the model's own map), ``"frozen"`` (the walker's placement held at the
        gait's values) or ``"n/a"`` (a model without feedback).
    norm : float or None
        The GSN (the units of the indicators mixed: s, m, m/s, 1 per unit input); None
        unless OK.
    per_indicator : dict of str to float
        Each indicator's share ``sqrt((C W C^T + D D^T)_ii)``: its stationary standard
        deviation per unit input standard deviation (its unit per m or m/s of input).
    inputs, indicators : tuple of str
        Column names of ``B``/``D`` and row names of ``C``/``D``.
    units : dict of str to str
        Units of the inputs and indicators.
    A, B, C, D : ndarray
        The linearised map, shapes (n, n), (n, m), (p, n), (p, m).
    max_abs_multiplier : float
        ``max |eig A|`` (nan if not computed).
    message : str
        What was done, what was left out and why.
    coordinates : tuple of str
        Names of the state entries of ``v``.
    baseline : dict of str to float
        The indicators on the gait.
    v0 : ndarray, shape (n,)
        The fixed point in the chart's coordinates.
    map_params : object
        The parameters of the map (the frozen ones for ``fp="frozen"``); not in
        :meth:`to_dict`.
    section : object
        The orbit's section; not in :meth:`to_dict`.
    """

    status: GSNStatus
    fp: str
    norm: float | None
    per_indicator: dict[str, float]
    inputs: tuple[str, ...]
    indicators: tuple[str, ...]
    units: dict[str, str]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    max_abs_multiplier: float
    message: str
    coordinates: tuple[str, ...] = ()
    baseline: dict[str, float] = field(default_factory=dict)
    v0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    map_params: object = field(default=None, repr=False, compare=False)
    section: object = field(default=None, repr=False, compare=False)

    @property
    def multipliers(self) -> np.ndarray:
        """Eigenvalues of ``A``, by decreasing modulus (complex)."""
        if self.A.size == 0:
            return np.zeros(0, complex)
        ev = np.linalg.eigvals(self.A)
        return ev[np.argsort(-np.abs(ev), kind="stable")]

    def to_dict(self) -> dict:
        """The result as plain JSON-able data."""
        return _plain({
            "status": self.status.value, "fp": self.fp, "norm": self.norm,
            "per_indicator": self.per_indicator, "inputs": list(self.inputs),
            "indicators": list(self.indicators), "units": self.units,
            "coordinates": list(self.coordinates), "baseline": self.baseline,
            "A": self.A, "B": self.B, "C": self.C, "D": self.D,
            "max_abs_multiplier": self.max_abs_multiplier, "message": self.message,
        })  # fmt: skip


def _map_params(orbit, fp: str):
    """The parameters of the map and the fp label: the model's own map, or the walker's
    placement held at the orbit's values (``held_placement`` with the frozen values)."""
    from fowalk.sweeps.switchoff import held_placement

    model = orbit.section.model
    if getattr(model.module, "freeze", None) is None:
        return (
            orbit.params,
            "n/a",
            "" if fp == "n/a" else f"model {model.name!r} has no foot placement: fp n/a",
        )
    if fp == "n/a":
        raise ValueError(f"fp = 'n/a' is for models without foot placement; {model.name!r} "
                         "has it: choose 'on' or 'frozen'")  # fmt: skip
    if fp == "on":
        return orbit.params, "on", ""
    _, info = frozen_placement(orbit, rtol=RTOL)
    return (
        held_placement(orbit.params, info, 0.0),
        "frozen",
        (f"placement held at dx = {info['frozen_dx_m']:.6g} m"),
    )


def _make_chart(params, section, period, push_phase, engine) -> _Chart:
    if section.model.name == "walker":
        return _WalkerChart(params, section, period, push_phase, engine)
    return _StepChart(params, section, period, push_phase, engine)


def _fail(status, fp, msg, **kw) -> GSNResult:
    e = np.zeros((0, 0))
    base = dict(per_indicator={}, inputs=(), indicators=(), units={}, A=e, B=e, C=e, D=e,
                max_abs_multiplier=math.nan)  # fmt: skip
    base.update(kw)
    return GSNResult(status, fp, None, message=msg, **base)


def gait_sensitivity(
    params,
    *,
    fp: str = "on",
    inputs: tuple[str, ...] = INPUTS,
    push_phase: float = 0.25,
    indicators: tuple[str, ...] | None = None,
    eps: float | None = None,
    engine: str = "fast",
) -> GSNResult:
    """The gait sensitivity norm of the periodic gait of ``params``.

    Parameters
    ----------
    params : ModelParams
        The gait is :func:`fowalk.stability.orbits.find_orbit` of it (its default section).
    fp : {"on", "frozen", "n/a"}
        The walker's foot placement with its feedback, or held at the gait's values
        (:func:`fowalk.sweeps.switchoff.held_placement`); a model without placement is
        ``"n/a"`` whatever is asked.
    inputs : tuple of str
        ``"ground"`` (the footholds' heights relative to the previous foothold, m: two
        columns per walker stride, one per passive step) and ``"push"`` (a horizontal
        velocity change of the mass, m/s, at ``push_phase`` of the stride).
    push_phase : float
        Fraction of the stride (of the gait's return time) at which the push acts, in (0, 1).
    indicators : tuple of str, optional
        A subset of the chart's indicators (module doc); default all.
    eps : float, optional
        Finite-difference step (default :data:`EPS`).
    engine : {"fast", "reference"}

    Returns
    -------
    GSNResult
        A stride that fails is :attr:`GSNStatus.FAILED`, no gait :attr:`GSNStatus.NO_GAIT`, an
        unstable map :attr:`GSNStatus.UNSTABLE` (norm None, the max ``|lambda|`` in the
        result); an input the model or engine cannot take is left out and named in the
        message.

    Raises
    ------
    ValueError
        ``fp``, ``inputs``, ``push_phase``, ``indicators`` or ``eps`` out of range.
    """
    if fp not in FP_VALUES:
        raise ValueError(f"fp = {fp!r} is not valid; choose one of {', '.join(FP_VALUES)}")
    bad = [i for i in inputs if i not in INPUTS]
    if bad or not inputs:
        raise ValueError(f"inputs = {inputs!r} is not valid; choose from {', '.join(INPUTS)}")
    if not 0.0 < push_phase < 1.0:
        raise ValueError(f"push_phase = {push_phase!r} is out of range (0, 1)")
    eps = EPS if eps is None else float(eps)
    if not (math.isfinite(eps) and 0.0 < eps < 1e-2):
        raise ValueError(f"eps = {eps!r} is out of range (0, 0.01)")
    try:
        orbit = find_orbit(params, engine=engine)
    except RuntimeError as exc:
        return _fail(GSNStatus.NO_GAIT, fp, f"no gait: {exc}")
    if not orbit.converged:
        return _fail(GSNStatus.NO_GAIT, fp, f"no gait: {orbit.message}")
    try:
        p_map, fp_used, note = _map_params(orbit, fp)
    except (NoFeedback, StrideFailed) as exc:
        return _fail(GSNStatus.FAILED, fp, f"freezing the placement failed: {exc}")
    notes = [note] if note else []
    sec = orbit.section
    if (
        getattr(sec.spec, "guard", None) is not None
    ):  # a section with its own guard (the bslip apex): no chart
        return _guarded(orbit, p_map, fp_used, notes, engine)
    try:
        chart = _make_chart(p_map, sec, orbit.period_s, push_phase, engine)
    except StrideFailed as exc:
        return _fail(GSNStatus.FAILED, fp_used, str(exc))
    avail = tuple(chart.indicators)
    ind = avail if indicators is None else tuple(indicators)
    if not ind or any(k not in avail for k in ind):
        raise ValueError(f"indicators = {indicators!r} is not valid for model "
                         f"{chart.model.name!r}; choose from {', '.join(avail)}")  # fmt: skip
    try:
        v0, base = _fixed_point(chart, orbit.z)
        cols = _input_columns(chart, v0, inputs, notes)
        A, B, C, D = _jacobians(chart, v0, cols, eps)
    except StrideFailed as exc:
        return _fail(GSNStatus.FAILED, fp_used, f"{exc}", coordinates=tuple(chart.names))
    rows = [list(chart.indicators).index(k) for k in ind]
    C, D = C[rows], D[rows]
    units = {**{k: chart.indicators[k] for k in ind},
             **{c: getattr(chart, "input_units", {}).get(c, "m/s" if c == "push" else "m")
                for c in cols}}  # fmt: skip
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    kw = dict(inputs=tuple(cols), indicators=ind, units=units, A=A, B=B, C=C, D=D,
              max_abs_multiplier=rho, coordinates=tuple(chart.names), v0=v0,
              baseline={k: float(base[k]) for k in ind}, map_params=p_map, section=sec)  # fmt: skip
    if rho >= 1.0 - UNIT_TOL:
        msg = "; ".join([f"max |lambda| = {rho:.6g} >= 1 - {UNIT_TOL:g}: not stable", *notes])
        return GSNResult(GSNStatus.UNSTABLE, fp_used, None, per_indicator={}, message=msg, **kw)
    var = _variances(A, B, C, D)
    share = {k: float(np.sqrt(max(x, 0.0))) for k, x in zip(ind, var, strict=True)}
    norm = float(np.sqrt(np.sum(var)))
    msg = "; ".join([f"GSN over {', '.join(cols)} -> {', '.join(ind)}", *notes])
    return GSNResult(GSNStatus.OK, fp_used, norm, per_indicator=share, message=msg, **kw)


def _fixed_point(chart: _Chart, z: np.ndarray) -> tuple[np.ndarray, dict[str, float]]:
    """The chart's fixed point (the walker's memory entries from one stride) and the
    indicators on it."""
    if isinstance(chart, _WalkerChart):
        v = np.concatenate([z, np.zeros(4)])
        v1, _ = chart.run(v)
        v = np.concatenate([z, [0.0], v1[chart.nz + 1 :]])
    else:
        t0, y0 = chart.sec.start(z)
        v = np.asarray(y0[: chart.n], dtype=float)
    v1, g = chart.run(v)
    return v, g


def _input_columns(chart: _Chart, v0: np.ndarray, inputs, notes: list[str]) -> tuple[str, ...]:
    cols: list[str] = []
    if "ground" in inputs:
        why = ""
        if not chart.model.has_ground:
            why = f"model {chart.model.name!r} declares no GROUND (flat ground only)"
        else:
            hs = [0.0, 0.0, 1e-6] if isinstance(chart, _WalkerChart) else [1e-6]
            try:
                chart.run(v0, heights=hs)
            except NotImplementedError as exc:
                why = f"the {chart.engine} engine does not run uneven ground yet ({exc})"
        if why:
            notes.append(f"ground input left out: {why}")
        else:
            cols += list(chart.ground_inputs)
    if "push" in inputs:
        if chart.push is None:
            notes.append(f"push input left out: model {chart.model.name!r} has no push")
        else:
            cols.append("push")
    if not cols:
        raise StrideFailed("no input left: " + "; ".join(notes))
    return tuple(cols)


def _guarded(orbit, p_map, fp_used, notes, engine) -> GSNResult:
    """A section with its own guard (the bslip apex): only the multipliers, from the
    project's map Jacobian; a neutral or unstable map is UNSTABLE, else no chart."""
    try:
        A = map_jacobian(orbit.z, p_map, orbit.section, step=EPS, engine=engine, rtol=RTOL)
    except StrideFailed as exc:
        return _fail(GSNStatus.FAILED, fp_used, str(exc))
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    sec = orbit.section
    e = np.zeros((0, 0))
    kw = dict(per_indicator={}, inputs=(), indicators=(), units={}, A=A, B=e, C=e, D=e,
              max_abs_multiplier=rho, coordinates=sec.names, v0=np.asarray(orbit.z),
              map_params=p_map, section=sec)  # fmt: skip
    if rho >= 1.0 - UNIT_TOL:
        why = f"max |lambda| = {rho:.6g} >= 1 - {UNIT_TOL:g} on the {sec.name} section" + (
            f" (conserved: {', '.join(sec.conserved)}: the gaits form a family, a "
            "disturbance moves the gait along it for good)"
            if sec.conserved
            else ""
        )
        return GSNResult(GSNStatus.UNSTABLE, fp_used, None, message="; ".join([why, *notes]), **kw)
    return GSNResult(
        GSNStatus.FAILED,
        fp_used,
        None,
        message=(f"the {sec.name} section has its own guard: no GSN chart for it"),
        **kw,
    )


# ---------------------------------------------------------------------------------------
# Monte-Carlo check
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GSNCheck:
    """Indicator variances of walkers on random ground against the linear prediction.

    Attributes
    ----------
    predicted : dict of str to float
        Variance of each indicator (its unit squared) that the linearised map predicts,
        averaged over the same strides as ``simulated``.
    simulated : dict of str to float
        Mean over walkers of each walker's mean squared deviation from the gait's value.
    stderr : dict of str to float
        Standard error of ``simulated`` (the spread over the independent walkers).
    n_walkers, n_steps : int
        Walkers run and map iterations (strides or steps) each.
    sigma : float
        Standard deviation of each foothold's height change (m).
    z_scores : dict of str to float
        ``(simulated - predicted) / stderr``.
    strides_used : tuple of int
        First and last map iteration (1-based) in the averages.
    falls : int
        Walkers that did not finish (left out of the averages).
    message : str
    """

    predicted: dict[str, float]
    simulated: dict[str, float]
    stderr: dict[str, float]
    n_walkers: int
    n_steps: int
    sigma: float
    z_scores: dict[str, float] = field(default_factory=dict)
    strides_used: tuple[int, int] = (0, 0)
    falls: int = 0
    message: str = ""

    def agrees(self, k: float = 3.0) -> bool:
        """Whether every indicator's simulated variance is within ``k`` standard errors."""
        return all(abs(z) <= k for z in self.z_scores.values())

    def to_dict(self) -> dict:
        """The check as plain JSON-able data."""
        return _plain(dataclasses.asdict(self))


def _predicted(A, B, C, D, sigma: float, ks: range) -> np.ndarray:
    """Mean over map iterations ``ks`` (1-based) of the indicator variances from a start on
    the gait: ``Var g_k = C W_{k-1} C^T + sigma^2 D D^T``, ``W_k = A W_{k-1} A^T + sigma^2 B B^T``,
    ``W_0 = 0``."""
    n = A.shape[0]
    W = np.zeros((n, n))
    Q, R = sigma**2 * B @ B.T, sigma**2 * D @ D.T
    acc = np.zeros(C.shape[0])
    for k in range(1, ks.stop):
        if k in ks:
            acc += np.diag(C @ W @ C.T + R)
        W = A @ W @ A.T + Q
    return acc / len(ks)


def gsn_monte_carlo(
    params, result: GSNResult, *, sigma: float, n_walkers: int, n_steps: int, seed: int
) -> GSNCheck:
    """Walk ``n_walkers`` walkers from the gait over random footholds with the batch engine
    and compare the indicator variances with the prediction of ``result``.

    Each foothold's height change is ``N(0, sigma^2)``, independent (the heights are a
    random walk, the white input of the GSN; :func:`fowalk.sim.ground.gaussian_heights`
    gives walker ``i`` its changes from ``seed`` and ``i``). The walker's first foothold
    is at the start height (its swing foot at the start lands there). Only the ground
    columns of ``result`` enter the prediction (the batch engine applies no push) and only
    the indicators the batch's section states give (not ``heel_off``).

    Parameters
    ----------
    params : ModelParams
        The parameters ``result`` was computed for (the map's own are in ``result``).
    result : GSNResult
        An OK result with ground inputs.
    sigma : float
        m, >= 0.
    n_walkers, n_steps : int
        Walkers (>= 2) and map iterations each (>= 3).
    seed : int

    Returns
    -------
    GSNCheck

    Raises
    ------
    ValueError
        ``result`` is not OK or has no ground input, or an argument is out of range.
    """
    from fowalk.sim.engine import simulate_batch
    from fowalk.sim.ground import gaussian_heights

    if result.status is not GSNStatus.OK:
        raise ValueError(f"result has status {result.status.value}; the check needs an OK result")
    gcols = [i for i, c in enumerate(result.inputs) if c.startswith("ground")]
    if not gcols:
        raise ValueError("result has no ground input (inputs = "
                         f"{result.inputs!r}); the check walks on random ground")  # fmt: skip
    if n_walkers < 2 or n_steps < 3:
        raise ValueError(f"n_walkers = {n_walkers}, n_steps = {n_steps}; need >= 2 and >= 3")
    from fowalk.model.registry import model_of

    sec, p = result.section, result.map_params
    if model_of(params).name != sec.model.name:
        raise ValueError(f"params are of model {model_of(params).name!r}; result is of "
                         f"{sec.model.name!r}")  # fmt: skip
    walker = sec.model.name == "walker"
    K = int(n_steps)
    if walker:
        chart = _WalkerChart(p, sec, sec.period, 0.5, "fast")
        t0 = sec.time(crossing_index(p))
        y0 = sec.to_state(result.v0[: chart.nz])
        inc = gaussian_heights(sigma, n_walkers, 2 * K + 4, seed=seed)
        inc[:, 0] = 0.0  # foothold 1: the start's swing foot lands at the start height
    else:
        chart = _StepChart(p, sec, 1.0, 0.5, "fast")
        t0, y0 = 0.0, chart.start(result.v0)
        inc = gaussian_heights(sigma, n_walkers, K + 3, seed=seed)
    heights = np.cumsum(inc, axis=1)
    b = simulate_batch(p, np.tile(y0, (n_walkers, 1)), sec.mode, t0=t0, n_strides=K,
                       rtol=1e-10, ground=heights)  # fmt: skip
    ok = np.asarray(b.outcomes) == 0
    g = _batch_indicators(b, chart, walker)
    # batch stride j (section j to j + 1) is map iteration k = j + 1 (the walker's section
    # 0 is the start, not a touchdown: its first full stride is j = 1)
    j0 = 1 if walker else 0
    ks = range(j0 + 1, K + 1)
    names = [k for k in result.indicators if k in g]
    rows = [result.indicators.index(k) for k in names]
    pred = _predicted(result.A, result.B[:, gcols], result.C[rows], result.D[rows][:, gcols],
                      sigma, ks)  # fmt: skip
    predicted, simulated, stderr, zs = {}, {}, {}, {}
    for i, k in enumerate(names):
        dev = g[k][ok, j0:] - result.baseline[k]
        s = np.mean(dev**2, axis=1)
        simulated[k] = float(np.mean(s))
        stderr[k] = float(np.std(s, ddof=1) / np.sqrt(s.size))
        predicted[k] = float(pred[i])
        zs[k] = (simulated[k] - predicted[k]) / stderr[k] if stderr[k] > 0 else math.inf
    falls = int(np.sum(~ok))
    msg = (
        f"{int(ok.sum())} of {n_walkers} walkers finished {K} iterations; ground sigma "
        f"{sigma:g} m per foothold change; iterations {ks.start}..{ks.stop - 1}"
    )
    return GSNCheck(predicted, simulated, stderr, int(n_walkers), K, float(sigma), zs,
                    (ks.start, ks.stop - 1), falls, msg)  # fmt: skip


def _batch_indicators(b, chart: _Chart, walker: bool) -> dict[str, np.ndarray]:
    """Per-iteration indicators ``(N, K)`` from a batch's section states."""
    st = np.asarray(b.stride_times)
    ss = np.asarray(b.section_states)
    if walker:
        from fowalk.model.equations import S

        return {"stride_time": st, "stride_length": np.diff(ss[:, :, S.L_ANCHOR], axis=1),
                "speed": np.asarray(b.stride_speeds)}  # fmt: skip
    step = np.diff(ss[:, :, chart.pos], axis=1)
    return {"step_time": st, "step_length": step, "speed": step / st}
