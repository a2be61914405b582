"""Mean first-passage time (MFPT) on random ground, by Monte Carlo over censored walks.

A gait on uneven ground is *metastable* (Byl & Tedrake 2009, IJRR 28:1040): it falls
eventually, after a number of steps whose mean, the MFPT, measures its robustness. Here
``N`` walkers start on the gait's section state and walk on independent Gaussian foothold
heights (:func:`fowalk.sim.ground.gaussian_heights`) for at most ``max_steps`` steps (one
step is one foothold, ``BatchResult.footholds``); a walker that reaches the cap is
*right-censored*: it would have fallen later, and how much later is unknown.

Estimators (:func:`estimate_survival`), with ``s_i`` the steps walker ``i`` completed and
``F`` the falls:

* the **MFPT**: under a constant per-step fall hazard ``p`` (the geometric law that a
  metastable gait follows after its first few steps, since its state relaxes to the
  quasi-stationary distribution), the censored-data maximum-likelihood estimate is
  ``p = F / R`` with ``R = sum_i s_i + F`` the steps *at risk* (each fall also attempted
  the step it fell on), and ``MFPT = 1 / p = R / F``: the mean number of steps attempted
  up to and including the one that fails, the quantity ``(I - Q)^-1 1`` of the Markov
  chain counts (:mod:`fowalk.robustness.markov`);
* its **interval**: the exact (Garwood 1936) Poisson interval on ``F`` for the exposure
  ``R``, ``chi2.ppf(a/2, 2F) / 2R <= p <= chi2.ppf(1 - a/2, 2F + 2) / 2R``, inverted; with
  no falls only the lower bound of the MFPT exists (:attr:`MFPTStatus.NO_FALLS`);
* the **survival curve** ``S(n) = P(a walker completes n steps)``: Kaplan-Meier
  (:func:`scipy.stats.ecdf` on :class:`scipy.stats.CensoredData`: falls at step
  ``s_i + 1``, censoring at ``s_i``), with its pointwise log-log confidence band. It does
  not assume a constant hazard, so a curve that is not a straight line on a log axis says
  that the MLE's assumption fails (e.g. falls crowded into the first steps).

:func:`mfpt_monte_carlo` runs one ``(fp, sigma)`` in this process; :func:`run_mfpt` runs a
curve of them as cells ``(fp, sigma, walker)`` through the sweep executor
(:mod:`fowalk.sweeps.grid`), journalled in a resumable NetCDF file
(:mod:`fowalk.sweeps.gridfile`).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fowalk.model.params import ParameterError

__all__ = [
    "CELL_VARS",
    "FORMAT",
    "FP_SETTINGS",
    "TERRAINS",
    "GaitStart",
    "MFPTFileError",
    "MFPTStatus",
    "SurvivalEstimate",
    "estimate_survival",
    "gait_start",
    "mfpt_monte_carlo",
    "garwood_interval",
    "read_mfpt",
    "run_mfpt",
    "walk_block",
]

#: Foot-placement settings: feedback on, placement frozen at the gait's values, or no
#: placement to speak of (passive models).
FP_SETTINGS = ("on", "frozen", "n/a")
#: Foothold heights: ``iid`` (``z_k`` independent N(0, sigma^2): the ground of
#: :meth:`fowalk.sim.ground.Ground.gaussian`) or ``walk`` (the height *changes*
#: ``z_k - z_{k-1}`` independent N(0, sigma^2): a random-walk profile, the per-step terrain
#: of Byl & Tedrake, under which a 1-D section is a Markov chain for models whose steps
#: depend on the height change only).
TERRAINS = ("iid", "walk")
#: Outcome codes of the batch engine (``list(Outcome)``) that end a walk as a fall.
_FALL_CODES = (1, 2, 3)  # fell, nonphysical, zeno
_SOLVER_CODE = 4


class MFPTStatus(enum.Enum):
    """Outcome of an MFPT estimate; ``value`` is the code written to JSON."""

    OK = "ok"
    NO_FALLS = "no_falls"
    NO_GAIT = "no_gait"
    FAILED = "failed"

    @property
    def message(self) -> str:
        """General description (the estimate's ``message`` gives the particular reason)."""
        return _STATUS_MESSAGES[self]


_STATUS_MESSAGES = {
    MFPTStatus.OK: "walkers fell: the MFPT is estimated with its interval",
    MFPTStatus.NO_FALLS: "no walker fell: the MFPT has only a lower bound",
    MFPTStatus.NO_GAIT: "no periodic gait to start the walkers on",
    MFPTStatus.FAILED: "a solver or method failed",
}


@dataclass(frozen=True)
class SurvivalEstimate:
    """Survival of ``walkers`` walks of at most ``max_steps`` steps (:func:`estimate_survival`).

    Attributes
    ----------
    sigma : float
        Standard deviation of the foothold heights (m).
    fp : str
        Foot-placement setting (:data:`FP_SETTINGS`).
    walkers, falls, censored, max_steps : int
        Walks, walks that fell, walks censored (reached ``max_steps``, or ended by a solver
        failure), the cap (steps).
    steps : ndarray of int, shape (walkers,)
        Steps (footholds) completed before the fall or the cap.
    fell : ndarray of bool, shape (walkers,)
        Whether the walk fell.
    mfpt : float
        Mean first-passage time (steps): the constant-hazard MLE ``R / F`` (module doc);
        with :attr:`MFPTStatus.NO_FALLS` the lower end of ``interval`` (the MLE is
        infinite); NaN without walks.
    interval : tuple of float
        ``level`` confidence interval of the MFPT (steps; the upper end ``inf`` without falls).
    level : float
        Confidence level of ``interval`` and of the survival band.
    survival_t : ndarray, shape (n,)
        Steps ``0 = t_0 < t_1 < ...`` at which the Kaplan-Meier curve is given.
    survival, survival_lo, survival_hi : ndarray, shape (n,)
        ``S(t)``: fraction of walkers that complete ``t`` steps, and its pointwise band.
    status : MFPTStatus
    message : str
    """

    sigma: float
    fp: str
    walkers: int
    falls: int
    censored: int
    max_steps: int
    steps: np.ndarray
    fell: np.ndarray
    mfpt: float
    interval: tuple[float, float]
    level: float
    survival_t: np.ndarray
    survival: np.ndarray
    survival_lo: np.ndarray
    survival_hi: np.ndarray
    status: MFPTStatus
    message: str

    @property
    def steps_at_risk(self) -> int:
        """``R``: steps completed plus the steps fallen on."""
        return int(np.sum(self.steps)) + self.falls

    def to_dict(self) -> dict:
        """Plain JSON-able data (the per-walker arrays as lists; an infinite or NaN number,
        e.g. the interval's upper end without falls, as ``None``: JSON has neither)."""

        def num(x):
            return float(x) if math.isfinite(x) else None

        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, MFPTStatus):
                v = v.value
            elif isinstance(v, tuple):
                v = [num(x) for x in v]
            elif isinstance(v, float):
                v = num(v)
            out[f.name] = v
        out["steps_at_risk"] = self.steps_at_risk
        return out


def _empty(sigma, fp, walkers, max_steps, level, status, message) -> SurvivalEstimate:
    """An estimate without walks (no gait, or a setup that failed)."""
    e = np.zeros(0)
    return SurvivalEstimate(float(sigma), fp, int(walkers), 0, 0, int(max_steps),
                            np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool), math.nan,
                            (math.nan, math.nan), float(level), e, e, e, e, status,
                            message)  # fmt: skip


def _kaplan_meier(steps, fell, level) -> tuple[np.ndarray, ...]:
    """Kaplan-Meier curve ``(t, S, lo, hi)`` from ``t = 0`` (``S = 1``)."""
    from scipy import stats

    data = stats.CensoredData(uncensored=steps[fell] + 1.0, right=steps[~fell].astype(float))
    sf = stats.ecdf(data).sf
    with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # "undefined at some observations"
        ci = sf.confidence_interval(level, method="log-log")
        lo, hi = ci.low.probabilities, ci.high.probabilities
    s = sf.probabilities
    # log-log is undefined where S is 0 or 1: the band is the point there (no variance)
    lo = np.where(np.isfinite(lo), lo, s)
    hi = np.where(np.isfinite(hi), hi, s)
    t = np.concatenate([[0.0], sf.quantiles])
    return t, np.concatenate([[1.0], s]), np.concatenate([[1.0], lo]), np.concatenate([[1.0], hi])


def garwood_interval(falls: int, at_risk: float, level: float = 0.95) -> tuple[float, float]:
    """The exact Poisson (Garwood) ``level`` interval of the MFPT ``at_risk / falls``.

    Parameters
    ----------
    falls : int
        Falls observed (``F >= 0``).
    at_risk : float
        Steps at risk ``R > 0`` (the Poisson exposure).
    level : float
        Confidence level in (0, 1).

    Returns
    -------
    tuple of float
        ``(lo, hi)`` (steps); ``hi = inf`` when ``falls == 0``.
    """
    from scipy.stats import chi2

    a = 1.0 - level
    rate_hi = chi2.ppf(1.0 - a / 2.0, 2 * falls + 2) / (2.0 * at_risk)
    rate_lo = chi2.ppf(a / 2.0, 2 * falls) / (2.0 * at_risk) if falls > 0 else 0.0
    return float(1.0 / rate_hi), (math.inf if rate_lo == 0.0 else float(1.0 / rate_lo))


def estimate_survival(
    steps: Any,
    fell: Any,
    *,
    sigma: float,
    fp: str,
    max_steps: int,
    level: float = 0.95,
    message: str = "",
) -> SurvivalEstimate:
    """The MFPT, its interval and the Kaplan-Meier survival from censored walks.

    Parameters
    ----------
    steps : array_like of int, shape (N,)
        Steps (footholds) each walk completed before it fell or was censored (>= 0).
    fell : array_like of bool, shape (N,)
        True where the walk fell; False where it was censored.
    sigma : float
        Height spread of the ground (m; recorded only).
    fp : str
        Foot-placement setting (recorded only).
    max_steps : int
        The cap of the walks (steps; recorded only).
    level : float
        Confidence level in (0, 1) of the interval and the survival band.
    message : str
        Added to the estimate's message (e.g. solver failures counted as censored).

    Returns
    -------
    SurvivalEstimate

    Raises
    ------
    ParameterError
        ``steps`` and ``fell`` of other shapes, negative steps, or ``level`` out of (0, 1).
    """
    steps = np.asarray(steps)
    fell = np.asarray(fell, dtype=bool)
    if steps.ndim != 1 or fell.shape != steps.shape:
        raise ParameterError(f"steps and fell have shapes {steps.shape} and {fell.shape}; "
                             "expected two arrays of shape (N,)")  # fmt: skip
    if steps.size and (steps.min() < 0 or not np.all(steps == np.round(steps))):
        raise ParameterError("steps has a negative or fractional value; valid range: "
                             "integers >= 0")  # fmt: skip
    if not 0.0 < level < 1.0:
        raise ParameterError(f"level = {level!r} is out of range; valid range (0, 1)")
    steps = steps.astype(np.int64)
    n, falls = int(steps.size), int(fell.sum())
    note = f"; {message}" if message else ""
    if n == 0:
        return _empty(sigma, fp, 0, max_steps, level, MFPTStatus.FAILED, f"no walks{note}")
    at_risk = float(steps.sum() + falls)
    lo, hi = garwood_interval(falls, max(at_risk, 1.0), level)
    if falls:
        status, mfpt = MFPTStatus.OK, at_risk / falls
        text = (f"{falls} of {n} walkers fell in {at_risk:.0f} steps at risk: MFPT "
                f"{mfpt:.4g} steps ({100 * level:g} % interval {lo:.4g} .. {hi:.4g})")  # fmt: skip
    else:
        status, mfpt = MFPTStatus.NO_FALLS, lo
        text = (f"no walker fell in {at_risk:.0f} steps at risk: MFPT > {lo:.4g} steps "
                f"({100 * level:g} % lower bound)")  # fmt: skip
    t, s, s_lo, s_hi = _kaplan_meier(steps, fell, level)
    return SurvivalEstimate(float(sigma), fp, n, falls, n - falls, int(max_steps), steps, fell,
                            float(mfpt), (lo, hi), float(level), t, s, s_lo, s_hi, status,
                            text + note)  # fmt: skip


# =======================================================================================
# The walks
# =======================================================================================
@dataclass(frozen=True)
class GaitStart:
    """Where the walkers of one ``fp`` setting start: the gait's section state.

    Attributes
    ----------
    params : ModelParams
        Parameters the walkers run with (``fp="frozen"``: placement held at the gait's
        values, :func:`fowalk.sweeps.switchoff.held_placement`).
    t0 : float
        Start time (s).
    y0 : ndarray, shape (n_state,)
        Start state (the gait's section state, lifted to the full state).
    contacts0 : ndarray of int, shape (k,)
        Start mode as its parts.
    per_stride : int
        Footholds per stride event of the batch engine (the walker: 2).
    """

    params: Any
    t0: float
    y0: np.ndarray
    contacts0: np.ndarray
    per_stride: int


class _NoGait(RuntimeError):
    """No gait to start on (the orbit solver failed)."""


def _has_feedback(params) -> bool:
    from fowalk.model.registry import model_of

    return getattr(model_of(params).module, "freeze", None) is not None


def check_fp(params, fp: str) -> str:
    """The setting ``fp`` for ``params``: a model without feedback has only ``n/a`` (``on``
    is read as ``n/a``); raises :class:`ParameterError` for an unknown or impossible one."""
    if fp not in FP_SETTINGS:
        raise ParameterError(f"fp = {fp!r} is not valid; choose one of: {FP_SETTINGS}")
    if _has_feedback(params):
        if fp == "n/a":
            raise ParameterError("fp = 'n/a' is not valid for a model with foot placement; "
                                 "choose 'on' or 'frozen'")  # fmt: skip
        return fp
    if fp == "frozen":
        raise ParameterError("fp = 'frozen' is not valid: the model has no foot placement to "
                             "freeze; choose 'n/a'")  # fmt: skip
    return "n/a"


def gait_start(params, fp: str = "on") -> GaitStart:
    """The section state of ``params``' gait (:func:`fowalk.stability.orbits.find_orbit`,
    default section) as a batch start, for foot-placement setting ``fp``.

    Raises
    ------
    ParameterError
        ``fp`` is not valid for the model (:func:`check_fp`).
    RuntimeError
        No gait (``_NoGait``), or its frozen placement could not be read.
    """
    from fowalk.maps.returnmap import section_start
    from fowalk.sim.engine import simulate_batch
    from fowalk.stability.orbits import find_orbit, frozen_placement
    from fowalk.sweeps.switchoff import held_placement

    fp = check_fp(params, fp)
    orbit = find_orbit(params)
    if not orbit.converged:
        raise _NoGait(f"the orbit solver found no gait: {orbit.message}")
    sec = orbit.section
    run_params = orbit.params
    if fp == "frozen":
        _, info = frozen_placement(orbit)
        run_params = held_placement(orbit.params, info, 0.0)
    t0, y0 = section_start(orbit.z, orbit.params, sec)
    parts = np.asarray(sec.model.decode(int(sec.mode)), dtype=np.int64)
    # footholds per stride event: two strides on flat ground from the gait
    probe = simulate_batch(run_params, y0[None, :], parts[None, :], t0=float(t0), n_strides=2,
                           n_jobs=1, ground=np.zeros((1, 8)))  # fmt: skip
    per_stride = max(1, int(probe.footholds[0]) // 2)
    return GaitStart(run_params, float(t0), np.asarray(y0, dtype=float), parts, per_stride)


def _heights(sigma, n, m, *, seed, first_walker, terrain) -> np.ndarray:
    """Foothold heights ``z_1..z_m`` (m) of walkers ``first_walker ..`` (shape (n, m))."""
    from fowalk.sim.ground import gaussian_heights

    z = gaussian_heights(float(sigma), n, m, seed=seed, first_walker=first_walker)
    return np.cumsum(z, axis=1) if terrain == "walk" else z


def walk_block(
    start: GaitStart,
    sigma: float,
    walkers: np.ndarray,
    *,
    max_steps: int,
    seed: int,
    terrain: str = "iid",
    threads: int = 1,
) -> dict[str, np.ndarray]:
    """Walk walkers ``walkers`` (contiguous indices, shape (n,)) on their own ground.

    Returns
    -------
    dict
        ``steps`` (n,) int64: footholds completed, capped at ``max_steps``; ``fell`` (n,)
        int8: 1 if the walk fell before the cap; ``outcome`` (n,) int8: the batch engine's
        outcome code.
    """
    from fowalk.sim.engine import simulate_batch

    walkers = np.asarray(walkers, dtype=np.int64)
    n = walkers.size
    if n and not np.array_equal(walkers, walkers[0] + np.arange(n)):
        raise ValueError("walk_block needs contiguous walker indices")
    k = start.per_stride
    n_strides = -(-int(max_steps) // k) + 1  # one stride more than the cap needs
    m = n_strides * k + 2
    z = _heights(sigma, n, m, seed=seed, first_walker=int(walkers[0]) if n else 0,
                 terrain=terrain)  # fmt: skip
    b = simulate_batch(start.params, np.repeat(start.y0[None, :], n, axis=0),
                       np.repeat(start.contacts0[None, :], n, axis=0), t0=start.t0,
                       n_strides=n_strides, n_jobs=threads, ground=z)  # fmt: skip
    footholds = np.asarray(b.footholds, dtype=np.int64)
    outcome = np.asarray(b.outcomes, dtype=np.int64)
    steps = np.minimum(footholds, int(max_steps))
    fell = np.isin(outcome, _FALL_CODES) & (footholds < int(max_steps))
    return {"steps": steps, "fell": fell.astype(np.int8), "outcome": outcome.astype(np.int8)}


def _solver_note(outcome: np.ndarray, steps: np.ndarray, max_steps: int) -> str:
    bad = (outcome == _SOLVER_CODE) & (steps < max_steps)
    if not bad.any():
        return ""
    return (f"{int(bad.sum())} walks ended by a solver failure, counted as censored at "
            f"their step (first at step {int(steps[bad].min())})")  # fmt: skip


def check_walks(n_walkers: int, max_steps: int, sigma: float) -> None:
    """Raise :class:`ParameterError` for a bad walker count, cap or height spread."""
    if not (isinstance(n_walkers, int | np.integer) and 1 <= n_walkers <= 10**6):
        raise ParameterError(f"n_walkers = {n_walkers!r} is out of range; valid range "
                             "[1, 1000000]")  # fmt: skip
    if not (isinstance(max_steps, int | np.integer) and max_steps >= 1):
        raise ParameterError(f"max_steps = {max_steps!r} is out of range; valid range [1, inf)")
    if not (isinstance(sigma, int | float | np.floating) and math.isfinite(sigma) and sigma >= 0):
        raise ParameterError(f"sigma = {sigma!r} is out of range; valid range [0, inf) m")


def mfpt_monte_carlo(
    params,
    sigma: float,
    *,
    fp: str = "on",
    n_walkers: int = 200,
    max_steps: int = 1000,
    seed: int = 0,
    n_jobs: int = -1,
    first_walker: int = 0,
    terrain: str = "iid",
) -> SurvivalEstimate:
    """Monte Carlo MFPT of ``params``' gait on Gaussian ground of spread ``sigma``.

    Walkers ``first_walker .. first_walker + n_walkers - 1`` start on the gait's section
    state (:func:`gait_start`) and walk on their own heights (walker ``i``'s from
    ``SeedSequence(seed, spawn_key=(i,))``, so a walker's ground does not depend on how
    many walk or in which block), on the batch engine, for at most ``max_steps`` steps.

    Parameters
    ----------
    params : ModelParams
    sigma : float
        Standard deviation of the foothold heights (m, >= 0).
    fp : {"on", "frozen", "n/a"}
        Foot placement: feedback on, or frozen at the gait's values; ``n/a`` for a
        model without placement (``on`` is read as ``n/a`` there).
    n_walkers : int
        Walks (1 .. 10^6).
    max_steps : int
        Cap (steps, i.e. footholds; >= 1).
    seed : int
        Root seed of the ground.
    n_jobs : int
        Threads of the batch engine (-1: all cores).
    first_walker : int
        Index of the first walker (its seed's spawn key).
    terrain : {"iid", "walk"}
        Heights independent per foothold, or height changes independent (:data:`TERRAINS`).

    Returns
    -------
    SurvivalEstimate
        :attr:`MFPTStatus.NO_GAIT` if the gait is not found, :attr:`MFPTStatus.FAILED`
        if its frozen placement cannot be read; solver failures during the walks are
        censored and named in the message.

    Raises
    ------
    ParameterError
        A bad ``sigma``, ``fp``, ``n_walkers``, ``max_steps`` or ``terrain``.
    """
    check_walks(n_walkers, max_steps, sigma)
    if terrain not in TERRAINS:
        raise ParameterError(f"terrain = {terrain!r} is not valid; choose one of: {TERRAINS}")
    fp = check_fp(params, fp)
    try:
        start = gait_start(params, fp)
    except _NoGait as exc:
        return _empty(sigma, fp, n_walkers, max_steps, 0.95, MFPTStatus.NO_GAIT, str(exc))
    except RuntimeError as exc:
        return _empty(sigma, fp, n_walkers, max_steps, 0.95, MFPTStatus.FAILED,
                      f"{type(exc).__name__}: {exc}")  # fmt: skip
    from fowalk.sweeps.grid import n_workers

    walkers = int(first_walker) + np.arange(int(n_walkers))
    res = walk_block(start, sigma, walkers, max_steps=int(max_steps), seed=seed,
                     terrain=terrain, threads=n_workers(n_jobs))  # fmt: skip
    note = _solver_note(res["outcome"], res["steps"], int(max_steps))
    return estimate_survival(res["steps"], res["fell"].astype(bool), sigma=float(sigma), fp=fp,
                             max_steps=int(max_steps), message=note)  # fmt: skip


# =======================================================================================
# The curve: cells (fp, sigma, walker) through the sweep executor, in a resumable file
# =======================================================================================
#: ``format`` attribute of an MFPT file.
FORMAT = "fowalk-mfpt-1"
_KEY_ATTRS = ("format", "params_json", "spec_json")
#: Per-walker variables of an MFPT file: ``name: (dtype, fill, attrs)``.
CELL_VARS = {
    "steps": (
        np.int64,
        -1,
        {"long_name": "steps (footholds) completed before the fall or the cap", "units": "1"},
    ),  # fmt: skip
    "fell": (np.int8, -1, {"long_name": "1 fell before the cap, 0 censored, -1 not computed"}),
    "outcome": (
        np.int8,
        -1,
        {
            "long_name": "batch engine outcome code (0 ok, 1 fell, "
            "2 nonphysical, 3 zeno, 4 solver failure)"
        },
    ),  # fmt: skip
    "done": (np.int8, 0, {"long_name": "walk finished (1) or not yet computed (0)"}),
}


class MFPTFileError(ValueError):
    """An MFPT file is corrupt or was made with other settings."""


class WalkCells:
    """The picklable ``evaluate`` of :func:`fowalk.sweeps.grid.run_grid` for an MFPT curve:
    a block of cells ``(fp, sigma, walker)`` (flat, C order) walked per ``(fp, sigma)``."""

    def __init__(self, starts: dict, fps: tuple, sigmas: np.ndarray, n_walkers: int, *,
                 max_steps: int, seed: int, terrain: str, threads: int) -> None:  # fmt: skip
        self.starts, self.fps, self.sigmas = starts, tuple(fps), np.asarray(sigmas)
        self.shape = (len(self.fps), len(self.sigmas), int(n_walkers))
        self.max_steps, self.seed, self.terrain = int(max_steps), int(seed), terrain
        self.threads = int(threads)

    def __call__(self, cells: np.ndarray) -> dict[str, np.ndarray]:
        cells = np.asarray(cells, dtype=np.int64)
        i_fp, i_sig, i_w = np.unravel_index(cells, self.shape)
        out = {k: np.empty(cells.size, dtype=CELL_VARS[k][0]) for k in ("steps", "fell", "outcome")}
        group = i_fp * self.shape[1] + i_sig
        for g in np.unique(group):
            sel = np.flatnonzero(group == g)  # contiguous walkers: the block is a flat range
            fp, sigma = self.fps[int(i_fp[sel[0]])], float(self.sigmas[int(i_sig[sel[0]])])
            res = walk_block(self.starts[fp], sigma, i_w[sel], max_steps=self.max_steps,
                             seed=self.seed, terrain=self.terrain,
                             threads=self.threads)  # fmt: skip
            for k in out:
                out[k][sel] = res[k]
        return out


def _dataset(params, spec: dict, arrays: dict):
    import xarray as xr

    from fowalk.sweeps.storage import versions

    dims = ("fp", "sigma", "walker")
    shape = arrays["done"].shape
    coords = {
        "fp": ("fp", np.array(spec["fp"], dtype=object)),
        "sigma": ("sigma", np.asarray(spec["sigmas"], dtype=float), {"units": "m"}),
        "walker": ("walker", np.arange(shape[2], dtype=np.int64)),
    }
    data = {k: (dims, arrays[k], dict(a)) for k, (_, _, a) in CELL_VARS.items()}
    attrs = {"format": FORMAT, "title": "fowalk mean first-passage time walks",
             "params_json": json.dumps(params.to_dict()), "spec_json": json.dumps(spec),
             "software_versions_json": json.dumps(versions())}  # fmt: skip
    return xr.Dataset(data, coords=coords, attrs=attrs)


def read_mfpt(path) -> Any:
    """Load an MFPT file (an ``xarray.Dataset``, journal merged in).

    Raises
    ------
    MFPTFileError
        The file is missing, corrupt, of another format, or its journal is foreign.
    """
    from fowalk.sweeps.gridfile import GridFileError, merge_journal, open_dataset, settings_key

    try:
        ds = open_dataset(path, what="MFPT file", format=FORMAT,
                          json_attrs=("params_json", "spec_json"))  # fmt: skip
        for var in CELL_VARS:
            if var not in ds:
                raise MFPTFileError(f"{str(path)!r} is a corrupt MFPT file: no {var!r}")
        return merge_journal(ds, path, settings_key(ds, _KEY_ATTRS))
    except GridFileError as exc:
        raise MFPTFileError(str(exc)) from None


def _resume(out, params, spec: dict):
    """The arrays of file ``out`` if it holds this curve; raises if it holds another."""
    from fowalk.sweeps.gridfile import settings_diff

    ds = read_mfpt(out)
    want = {"params": json.loads(json.dumps(params.to_dict())),
            "spec": json.loads(json.dumps(spec))}  # fmt: skip
    got = {"params": json.loads(ds.attrs["params_json"]), "spec": json.loads(ds.attrs["spec_json"])}
    diffs = settings_diff(got, want)
    if diffs:
        raise MFPTFileError(f"MFPT file {str(out)!r} was made with different settings: "
                            + "; ".join(diffs[:3]) + ". Resuming would mix two curves: write "
                            "to another file or delete it")  # fmt: skip
    return {k: np.array(ds[k].values, dtype=CELL_VARS[k][0]) for k in CELL_VARS}


def _starts(params, fps, pending) -> tuple[dict, dict]:
    """The gait start of every ``fp`` with pending walks, and the failure of the others."""
    starts, failed = {}, {}
    for fp in fps:
        if not pending[fp]:
            continue
        try:
            starts[fp] = gait_start(params, fp)
        except _NoGait as exc:
            failed[fp] = (MFPTStatus.NO_GAIT, str(exc))
        except RuntimeError as exc:
            failed[fp] = (MFPTStatus.FAILED, f"{type(exc).__name__}: {exc}")
    return starts, failed


def run_mfpt(
    params,
    sigmas,
    *,
    fp=("on", "frozen"),
    n_walkers: int = 200,
    max_steps: int = 1000,
    seed: int = 0,
    backend: str = "loky",
    scheduler: str | None = None,
    out=None,
    block: int = 50,
    n_jobs: int | None = None,
    terrain: str = "iid",
    progress_bar: bool | None = False,
) -> dict[tuple[str, float], SurvivalEstimate]:
    """An MFPT curve: :func:`mfpt_monte_carlo` for every ``(fp, sigma)``, in parallel.

    The cells ``(fp, sigma, walker)`` run in blocks of ``block`` walkers through
    :func:`fowalk.sweeps.grid.run_grid` (backend ``serial``, ``loky`` or ``dask``). With
    ``out``, every finished block is journalled at once next to the NetCDF file
    (:mod:`fowalk.sweeps.gridfile`); a rerun with the same settings resumes it and never
    recomputes a finished block (a walker's result does not depend on its block).

    Parameters
    ----------
    params : ModelParams
    sigmas : sequence of float
        Height spreads (m, >= 0).
    fp : str or tuple of str
        Foot-placement settings (:data:`FP_SETTINGS`); a model without placement runs
        ``n/a`` once, whatever is asked.
    n_walkers, max_steps, seed, terrain
        As :func:`mfpt_monte_carlo` (the same for every cell).
    backend, scheduler, n_jobs
        Executor (:func:`fowalk.sweeps.grid.execute`); ``n_jobs`` worker processes.
    out : str or Path, optional
        The resumable NetCDF file.
    block : int
        Walkers per block (>= 1).
    progress_bar : bool or None
        Progress bar on stderr (``None``: on a terminal).

    Returns
    -------
    dict
        ``(fp, sigma) -> SurvivalEstimate``; a setting without a gait has status
        :attr:`MFPTStatus.NO_GAIT` (its walks stay pending in the file).

    Raises
    ------
    ParameterError
        A bad sigma, fp, count, cap, block, terrain or backend.
    MFPTFileError
        ``out`` is corrupt or holds another curve.
    """
    from fowalk.sweeps.grid import BACKENDS, n_workers, run_grid
    from fowalk.sweeps.gridfile import (
        BlockJournal,
        clear_journal,
        remove_stale_temporaries,
        settings_key,
        write_dataset,
    )

    sig = np.atleast_1d(np.asarray(sigmas, dtype=float))
    for s in sig:
        check_walks(n_walkers, max_steps, float(s))
    if sig.ndim != 1 or sig.size == 0:
        raise ParameterError(f"sigmas = {sigmas!r} is not valid; expected a 1-D list of sigmas")
    if backend not in BACKENDS:
        raise ParameterError(f"backend = {backend!r} is not valid; choose one of: {BACKENDS}")
    if terrain not in TERRAINS:
        raise ParameterError(f"terrain = {terrain!r} is not valid; choose one of: {TERRAINS}")
    if not (isinstance(block, int | np.integer) and block >= 1):
        raise ParameterError(f"block = {block!r} is out of range; valid range [1, inf)")
    fps = tuple(dict.fromkeys(f for f in ((fp,) if isinstance(fp, str) else fp)))
    bad = [f for f in fps if f not in FP_SETTINGS]
    if bad or not fps:
        raise ParameterError(f"fp = {fp!r} is not valid; choose from {FP_SETTINGS}")
    if not _has_feedback(params):  # one setting: the model as it is
        fps = ("n/a",)
    shape = (len(fps), sig.size, int(n_walkers))
    spec = {"fp": list(fps), "sigmas": [float(s) for s in sig], "n_walkers": int(n_walkers),
            "max_steps": int(max_steps), "seed": int(seed), "terrain": terrain}  # fmt: skip
    arrays, journal = None, None
    if out is not None:
        remove_stale_temporaries(out)
        if Path(out).exists():
            arrays = _resume(out, params, spec)
    if arrays is None:
        arrays = {k: np.full(shape, fill, dtype=dt) for k, (dt, fill, _) in CELL_VARS.items()}
        if out is not None:
            clear_journal(out)
            write_dataset(out, _dataset(params, spec, arrays))
    if out is not None:
        journal = BlockJournal(out, settings_key(_dataset(params, spec, arrays), _KEY_ATTRS))
    pending = {f: not (arrays["done"][i] == 1).all() for i, f in enumerate(fps)}
    starts, failed = _starts(params, fps, pending)
    todo = np.flatnonzero((arrays["done"] == 0).reshape(-1))
    ok_fp = np.isin(np.unravel_index(todo, shape)[0], [fps.index(f) for f in starts])
    threads = n_workers(n_jobs) if backend == "serial" else 1
    evaluate = WalkCells(starts, fps, sig, n_walkers, max_steps=int(max_steps), seed=int(seed),
                         terrain=terrain, threads=threads)  # fmt: skip
    try:
        run_grid(todo[ok_fp], evaluate, arrays, backend=backend, scheduler=scheduler,
                 n_jobs=n_jobs, block_size=int(block), journal=journal,
                 progress_bar=progress_bar, desc="mfpt walks")  # fmt: skip
    finally:
        if journal is not None:
            write_dataset(out, _dataset(params, spec, arrays))
            journal.clear()
    return _estimates(arrays, fps, sig, failed, max_steps=int(max_steps))


def _estimates(arrays, fps, sig, failed, *, max_steps) -> dict:
    out = {}
    for i, f in enumerate(fps):
        for j, s in enumerate(sig):
            key = (f, float(s))
            if f in failed:
                out[key] = _empty(s, f, arrays["done"].shape[2], max_steps, 0.95, *failed[f])
                continue
            steps, fell = arrays["steps"][i, j], arrays["fell"][i, j]
            note = _solver_note(arrays["outcome"][i, j], steps, max_steps)
            out[key] = estimate_survival(steps, fell == 1, sigma=float(s), fp=f,
                                         max_steps=max_steps, message=note)  # fmt: skip
    return out
