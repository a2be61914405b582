"""Global search of the open parameters for an admissible gait stable with placement frozen.

:func:`search` runs :func:`scipy.optimize.differential_evolution` over the continuous open
parameters (the model's ``OPEN_PARAMETERS``, each within its a-priori range) for one
combination of the discrete readings. Each candidate is one gait at the imposed speed,
:func:`fowalk.atlas.point.evaluate_point` from the preset's own gait by the homotopy (never
from a neighbour or any state of the worker that evaluates it), so a candidate's value is a
function of its parameters alone.

Objective (smaller is better), three tiers that never overlap:

- an admissible gait scores its frozen max|λ| (the largest frozen-map multiplier modulus
  under the objective's frozen-placement reading), capped at :data:`ADMISSIBLE_CAP`;
- a gait that is not admissible scores ``INADMISSIBLE + min(violation, VIOLATION_CAP)``,
  the violation being :attr:`fowalk.atlas.admissible.Admissibility.violation` (the sum of
  the criteria's distances beyond their limits, each in its a-priori unit), which is > 0;
- no gait (no gait reached, a fall, a failed solver, parameters the model refuses) scores
  :data:`NO_GAIT`.

So every admissible gait ranks before every inadmissible one, which ranks before no gait,
and among inadmissible gaits the search is drawn towards the admissible region. The caps
only order the tiers; the recorded points keep their true values.

Parallel evaluation. Differential evolution with ``updating="deferred"`` evaluates a whole
generation (``popsize * N`` trial vectors) through the map-like callable ``workers`` and
updates the population once the generation is complete; here that callable sends each
vector as a one-cell block to :func:`fowalk.sweeps.grid.execute` (serial, joblib's loky
pool, or a dask cluster) and puts the results back in the generation's order. The
optimiser's random numbers come from ``seed`` alone and every value is deterministic, so
the search (every vector, value and the best point) is identical on every backend.

Every evaluated point is kept: the result reports the distribution of frozen max|λ| over
the admissible gaits (and over all gaits), not only the best one.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from fowalk.atlas.point import FROZEN_READINGS, AtlasPoint, PointStatus, evaluate_point
from fowalk.model.params import ParameterError
from fowalk.model.registry import model_of
from fowalk.model.registry import preset as get_preset
from fowalk.sweeps.grid import BACKENDS, execute, n_workers
from fowalk.util import get_logger, progress

__all__ = [
    "ADMISSIBLE_CAP",
    "ANY_READING",
    "FULL_BUDGET",
    "INADMISSIBLE",
    "NO_GAIT",
    "QUANTILES",
    "QUICK_BUDGET",
    "VIOLATION_CAP",
    "SearchResult",
    "SearchStatus",
    "distribution",
    "frozen_value",
    "score",
    "search",
    "search_all",
]

_log = get_logger(__name__)

#: Score of a candidate without a gait (no gait, a fall, a failure, refused parameters).
NO_GAIT = 100.0
#: Base score of a gait that is not admissible (plus its capped violation).
INADMISSIBLE = 10.0
#: Cap of the violation added to :data:`INADMISSIBLE` (keeps the tier below :data:`NO_GAIT`).
VIOLATION_CAP = 80.0
#: Cap of an admissible gait's frozen max|λ| in the score (keeps it at or below
#: :data:`INADMISSIBLE`; an admissible gait with max|λ| >= 10 scores 10).
ADMISSIBLE_CAP = INADMISSIBLE
#: ``frozen_reading`` value that scores a gait by its most stable frozen-placement reading
#: (the smallest frozen max|λ| over the readings evaluated at the orbit).
ANY_READING = "any"
#: Quantiles of frozen max|λ| in :func:`distribution`.
QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)

#: A budget that runs in well under a minute on 2 free cores: 4 gaits of the initial
#: population (a smoke test of the search and its backends, not a search). Case 2 over the
#: 9 open parameters, measured on a shared 2-core machine: 5.7 s CPU per gait on average
#: (max 11.6 s; a gait not reached costs more than one found, 6.8 s against 2.3 s).
QUICK_BUDGET = {"popsize": 1, "maxiter": 0, "max_evaluations": 4}
#: The budget of a full search of one combination: a population of 5 per parameter (45
#: for 9) over 30 generations, 1395 gaits, about 1395 x 5.7 s / 2 cores = 66 min on 2
#: free cores (an estimate from the cost per gait, not a convergence study).
FULL_BUDGET = {"popsize": 5, "maxiter": 30, "max_evaluations": None}


class SearchStatus(enum.Enum):
    """Outcome of :func:`search`; ``value`` is the code written to JSON."""

    FOUND = "found"
    NO_ADMISSIBLE = "no_admissible"
    NO_GAIT = "no_gait"
    FAILED = "failed"

    @property
    def message(self) -> str:
        """General description (the result's ``message`` gives the particulars)."""
        return _STATUS_MESSAGES[self]


_STATUS_MESSAGES = {
    SearchStatus.FOUND: "admissible gaits were found; best is the one of least frozen max|λ|",
    SearchStatus.NO_ADMISSIBLE: "gaits were found but none of them is admissible",
    SearchStatus.NO_GAIT: "no candidate had a gait at the imposed speed",
    SearchStatus.FAILED: "the search itself failed",
}


def _modulus(lam) -> float:
    return float(np.abs(lam).max()) if lam is not None and np.size(lam) else math.nan


def frozen_value(point: AtlasPoint, reading: str) -> float:
    """The point's frozen max|λ| under ``reading`` (:data:`ANY_READING`: the least over the
    readings evaluated); nan if not computed."""
    if reading == ANY_READING:
        vals = [_modulus(v) for v in point.frozen_multipliers.values()]
        vals = [v for v in vals if math.isfinite(v)]
        return min(vals) if vals else math.nan
    return _modulus(point.frozen_multipliers.get(reading))


def score(point: AtlasPoint, reading: str) -> float:
    """The objective of one evaluated candidate (module doc: three tiers).

    Parameters
    ----------
    point : AtlasPoint
    reading : str
        The frozen-placement reading scored (``fp_frozen_reading`` value or
        :data:`ANY_READING`).

    Returns
    -------
    float
        In ``[0, ADMISSIBLE_CAP]`` for an admissible gait, in ``(INADMISSIBLE,
        INADMISSIBLE + VIOLATION_CAP]`` for an inadmissible one, :data:`NO_GAIT` otherwise.
    """
    if point.status is not PointStatus.OK or point.admissibility is None:
        return NO_GAIT
    if not point.admissibility.ok:
        v = float(point.admissibility.violation)
        # a failed criterion always violates (> 0); a nan measure counts as the cap
        v = VIOLATION_CAP if not math.isfinite(v) else min(max(v, 0.0), VIOLATION_CAP)
        return INADMISSIBLE + v
    lam = frozen_value(point, reading)
    # an admissible gait without its frozen map has no value to compare: no claim there
    return NO_GAIT if not math.isfinite(lam) else min(lam, ADMISSIBLE_CAP)


# ----------------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class _Objective:
    """One candidate's evaluation: picklable plain data, sent to the workers."""

    preset: str
    combination: tuple[tuple[str, object], ...]
    fields: tuple[str, ...]
    reading: str
    free: str
    speed: float
    engine: str
    frozen_readings: tuple[str, ...]

    def params(self, v: np.ndarray):
        values = {**dict(self.combination), **dict(zip(self.fields, map(float, v), strict=True))}
        return dataclasses.replace(get_preset(self.preset), **values)

    def point(self, v: np.ndarray) -> AtlasPoint:
        """The gait of vector ``v`` (shape (N,), the fields' units)."""
        try:
            prm = self.params(v)
        except (ParameterError, ValueError) as exc:  # a combination the model refuses
            return self._refused(v, str(exc))
        return evaluate_point(prm, preset=self.preset, free=self.free, speed=self.speed,
                              engine=self.engine, frozen_readings=self.frozen_readings)  # fmt: skip

    def _refused(self, v, message: str) -> AtlasPoint:
        nan = math.nan
        values = {**dict(self.combination), **dict(zip(self.fields, map(float, v), strict=True))}
        reading = str(values.get("fp_frozen_reading", self.frozen_readings[0]))
        return AtlasPoint(
            settings=tuple(sorted(values.items())), preset=self.preset,
            status=PointStatus.FAILED, message=f"parameters refused: {message}", free=self.free,
            free_value=nan, speed_mps=nan, period_s=nan, x=np.zeros(0), names=(),
            multipliers=np.zeros(0, dtype=complex), frozen_multipliers={}, admissibility=None,
            human={}, monitors={}, frozen_reading=reading,
        )  # fmt: skip

    def __call__(self, v: np.ndarray) -> float:
        return score(self.point(v), self.reading)


@dataclass(frozen=True)
class _Cells:
    """``execute``'s evaluate: flat indices into one generation's vectors -> their points."""

    objective: _Objective
    vectors: np.ndarray

    def __call__(self, cells: np.ndarray) -> dict[str, np.ndarray]:
        out = np.empty(len(cells), dtype=object)
        seconds = np.empty((len(cells), 2))
        for i, c in enumerate(cells):
            t0, c0 = time.perf_counter(), time.process_time()
            out[i] = self.objective.point(self.vectors[int(c)])
            seconds[i] = time.perf_counter() - t0, time.process_time() - c0
        return {"point": out, "seconds": seconds}


class _Recorder:
    """The ``workers`` map-like of differential evolution: evaluates a generation through
    :func:`~fowalk.sweeps.grid.execute` and keeps every point in evaluation order."""

    def __init__(self, objective: _Objective, *, backend, scheduler, n_jobs, bar, cap) -> None:
        self.objective, self.bar, self.cap = objective, bar, cap
        self.capped = False  # True: the cap is below the budget (stop there, not at maxiter)
        self.backend, self.scheduler, self.n_jobs = backend, scheduler, n_jobs
        self.vectors: list[np.ndarray] = []
        self.points: list[AtlasPoint] = []
        self.scores: list[float] = []
        self.seconds: list[float] = []
        self.generations = 0

    def __call__(self, func, iterable: Iterable) -> list[float]:
        vectors = np.array([np.asarray(v, dtype=float) for v in iterable])
        n_all = len(vectors)
        # past the cap the members are not evaluated: they score inf (never accepted)
        vectors = vectors[: max(0, self.cap - len(self.points))]
        if vectors.size == 0:
            return [math.inf] * n_all
        cells = [np.array([i]) for i in range(len(vectors))]  # one evaluation per task
        got: list[AtlasPoint | None] = [None] * len(vectors)
        seconds = np.full((len(vectors), 2), math.nan)
        jobs = execute(_Cells(self.objective, vectors), cells, backend=self.backend,
                       scheduler=self.scheduler, n_jobs=self.n_jobs)  # fmt: skip
        for block, res in jobs:
            for c, pt, sec in zip(block, res["point"], res["seconds"], strict=True):
                got[int(c)], seconds[int(c)] = pt, sec
            self.bar.update(len(block))
        scores = [score(pt, self.objective.reading) for pt in got]
        self.vectors.extend(vectors)
        self.points.extend(got)
        self.scores.extend(scores)
        self.seconds.extend(seconds)
        self.generations += 1
        _log.info("search generation %d: %d evaluated, best score so far %.6g",
                  self.generations - 1, len(self.points), min(self.scores))  # fmt: skip
        return scores + [math.inf] * (n_all - len(scores))

    def stop(self, intermediate_result) -> bool:
        """Differential evolution's callback: stop once the cap is reached."""
        return len(self.points) >= self.cap > 0 and self.capped


# --------------------------------------------------------------------------- result
def _quantiles(values: Sequence[float]) -> dict:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    out: dict = {"n": int(v.size), "n_stable": int((v < 1.0).sum())}
    for q in QUANTILES:
        out[f"q{round(100 * q):02d}"] = float(np.quantile(v, q)) if v.size else math.nan
    return out


def distribution(points: Sequence[AtlasPoint], readings: Sequence[str] = FROZEN_READINGS) -> dict:
    """Counts of the points and quantiles of their frozen max|λ|, per frozen reading.

    Parameters
    ----------
    points : sequence of AtlasPoint
    readings : sequence of str
        The frozen-placement readings (``fp_frozen_reading`` values).

    Returns
    -------
    dict
        ``counts`` (points, gaits, admissible, by status, by failed criterion),
        ``admissible`` and ``all`` (over the gaits): ``{reading: {"n", "n_stable", "q00",
        "q05", "q25", "q50", "q75", "q95", "q100"}}`` of frozen max|λ| (``n_stable``:
        below 1), and ``max_modulus`` (with feedback) over the admissible gaits and over
        all gaits.
    """
    gaits = [p for p in points if p.status is PointStatus.OK]
    adm = [p for p in gaits if p.admissible]
    by_status = {s.value: sum(p.status is s for p in points) for s in PointStatus}
    failed: dict[str, int] = {}
    for p in gaits:
        for name in p.admissibility.failed if p.admissibility is not None else ():
            failed[name] = failed.get(name, 0) + 1
    return {
        "counts": {"points": len(points), "gaits": len(gaits), "admissible": len(adm),
                   "status": by_status, "failed_criteria": dict(sorted(failed.items()))},
        "admissible": {r: _quantiles([frozen_value(p, r) for p in adm]) for r in readings},
        "all": {r: _quantiles([frozen_value(p, r) for p in gaits]) for r in readings},
        "max_modulus": {"admissible": _quantiles([p.max_modulus for p in adm]),
                        "all": _quantiles([p.max_modulus for p in gaits])},
    }  # fmt: skip


@dataclass(frozen=True)
class SearchResult:
    """One differential-evolution search of the open parameters (:func:`search`).

    Attributes
    ----------
    preset : str
    combination : dict
        The discrete readings' settings (``{field: value}``) held during the search.
    fields : tuple of str
        The searched parameters, in the order of ``vectors``' columns.
    bounds : tuple of (float, float)
        Their ranges (the fields' units).
    reading : str
        The frozen-placement reading the objective scores (or ``"any"``).
    status : SearchStatus
    message : str
    best : AtlasPoint or None
        The admissible point of least score (least frozen max|λ|); None if no admissible
        gait was found. Ties go to the earliest evaluation.
    best_score : float
        Its score (nan without one).
    n_evaluations, n_gaits, n_admissible : int
        Candidates evaluated, those with a gait, those admissible.
    distribution : dict
        :func:`distribution` of every evaluated point.
    budget : dict
        ``popsize``, ``maxiter``, ``seed``, ``population`` (members per generation),
        ``max_evaluations``, ``generations`` (run), ``optimizer`` (scipy's message).
    vectors : ndarray, shape (n_evaluations, len(fields))
        Every evaluated vector, in evaluation order.
    scores : ndarray, shape (n_evaluations,)
        Their scores.
    points : tuple of AtlasPoint
        Every evaluated point, in evaluation order.
    elapsed_s : float
        Wall-clock time of the search (s).
    seconds : ndarray, shape (n_evaluations, 2)
        Wall-clock and CPU time of each evaluation in its worker (s). These timings are
        the only fields a rerun changes.
    """

    preset: str
    combination: dict
    fields: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]
    reading: str
    status: SearchStatus
    message: str
    best: AtlasPoint | None
    best_score: float
    n_evaluations: int
    n_gaits: int
    n_admissible: int
    distribution: dict
    budget: dict
    vectors: np.ndarray = field(repr=False)
    scores: np.ndarray = field(repr=False)
    points: tuple[AtlasPoint, ...] = field(repr=False)
    elapsed_s: float = math.nan
    seconds: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)

    @property
    def found(self) -> bool:
        """An admissible gait was found."""
        return self.best is not None

    def evaluations(self) -> list[dict]:
        """One row per evaluation: the vector, score, status, admissibility, max|λ|."""
        rows = []
        for v, s, p, t in zip(self.vectors, self.scores, self.points, self.seconds, strict=True):
            rows.append({
                "values": dict(zip(self.fields, map(float, v), strict=True)),
                "score": float(s), "status": p.status.value, "admissible": p.admissible,
                "failed": [] if p.admissibility is None else list(p.admissibility.failed),
                "violation": math.nan if p.admissibility is None else p.admissibility.violation,
                "max_modulus": p.max_modulus,
                "frozen_max_modulus": {r: _modulus(lam)
                                       for r, lam in p.frozen_multipliers.items()},
                "message": p.message if p.status is not PointStatus.OK else "",
                "seconds": float(t[0]), "cpu_seconds": float(t[1]),
            })  # fmt: skip
        return rows

    def to_dict(self, *, evaluations: bool = True) -> dict:
        """Plain data (JSON-able with :func:`fowalk.util.jsonable`); with ``evaluations``
        one row per evaluated point (:meth:`evaluations`)."""
        out = {
            "preset": self.preset, "combination": dict(self.combination),
            "fields": list(self.fields), "bounds": [list(b) for b in self.bounds],
            "reading": self.reading, "status": self.status.value, "message": self.message,
            "best": None if self.best is None else self.best.to_dict(),
            "best_score": self.best_score, "n_evaluations": self.n_evaluations,
            "n_gaits": self.n_gaits, "n_admissible": self.n_admissible,
            "distribution": self.distribution, "budget": dict(self.budget),
            "elapsed_s": self.elapsed_s,
        }  # fmt: skip
        if evaluations:
            out["evaluations"] = self.evaluations()
        return out


# --------------------------------------------------------------------------- search
#: Failures of the search's machinery that become a FAILED status: a worker that died or a
#: broken pool (RuntimeError subclasses), the system (OSError, MemoryError), numerics.
_OUTCOMES = (RuntimeError, OSError, MemoryError, ValueError, ArithmeticError)


def _bounds(base, bounds) -> tuple[tuple[str, ...], tuple[tuple[float, float], ...]]:
    """``bounds`` (OpenParameter-like items, a ``{field: (lo, hi)}`` mapping, or None for the
    model's ``OPEN_PARAMETERS``) as validated fields and ranges."""
    if bounds is None:
        bounds = getattr(model_of(base).module, "OPEN_PARAMETERS", None)
        if not bounds:
            name = model_of(base).name
            raise ParameterError(f"bounds = None: model {name!r} declares no OPEN_PARAMETERS; "
                                 "give bounds = {field: (lo, hi), ...}")  # fmt: skip
    if isinstance(bounds, Mapping):
        items = [(k, *v) for k, v in bounds.items()]
    else:
        items = [(b.field, b.lo, b.hi) for b in bounds]
    if not items:
        raise ParameterError("bounds is empty; give at least one field to search")
    fields = {f.name: f for f in dataclasses.fields(base)}
    names, ranges = [], []
    for name, lo, hi in items:
        f = fields.get(name)
        md = {} if f is None else f.metadata
        if f is None or "choices" in md or md.get("bool") or md.get("valid") is None:
            raise ParameterError(f"bounds: {name!r} is not a continuous parameter of "
                                 f"{type(base).__name__}")  # fmt: skip
        lo, hi = float(lo), float(hi)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"bounds: {name} = ({lo!r}, {hi!r}) is not valid; valid: "
                                 "finite lo < hi")  # fmt: skip
        md["valid"].check(f"bounds: {name} lo", lo)
        md["valid"].check(f"bounds: {name} hi", hi)
        if name in names:
            raise ParameterError(f"bounds: {name!r} is given twice")
        names.append(name)
        ranges.append((lo, hi))
    return tuple(names), tuple(ranges)


def _check_budget(popsize, maxiter, max_evaluations, seed, backend) -> None:
    checks = [("popsize", popsize, 1), ("maxiter", maxiter, 0)]
    if max_evaluations is not None:
        checks.append(("max_evaluations", max_evaluations, 1))
    for name, v, least in checks:
        if not (isinstance(v, int | np.integer) and not isinstance(v, bool) and v >= least):
            raise ParameterError(f"{name} = {v!r} is not valid; an integer >= {least}")
    if not (isinstance(seed, int | np.integer) and not isinstance(seed, bool) and seed >= 0):
        raise ParameterError(f"seed = {seed!r} is not valid; an integer >= 0")
    if backend not in BACKENDS:
        raise ParameterError(f"backend = {backend!r} is not valid; choose one of: {BACKENDS}")


def _check_options(base, free, speed, engine, frozen_readings) -> None:
    from fowalk.sim.api import ENGINES

    f = {g.name: g for g in dataclasses.fields(base)}.get(free)
    if f is None or "choices" in f.metadata or f.metadata.get("bool") or "valid" not in f.metadata:
        raise ParameterError(f"free = {free!r} is not a continuous parameter of "
                             f"{type(base).__name__}")  # fmt: skip
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise ParameterError(f"speed = {speed!r} is not valid; a speed > 0 m/s")
    if engine not in ENGINES:
        raise ParameterError(f"engine = {engine!r} is not valid; valid: {', '.join(ENGINES)}")
    g = {g.name: g for g in dataclasses.fields(base)}.get("fp_frozen_reading")
    if g is None:
        return  # a model without readings: its one frozen map, "frozen"
    valid = tuple(g.metadata["choices"])
    bad = [r for r in frozen_readings if r not in valid]
    if bad or not frozen_readings:
        raise ParameterError(f"frozen_readings = {frozen_readings!r} is not valid; valid: a "
                             f"non-empty subset of {', '.join(valid) or 'none'}")  # fmt: skip


def _reading(base, combination: Mapping, frozen_reading: str | None,
             frozen_readings: tuple[str, ...]) -> str:  # fmt: skip
    r = frozen_reading
    if r is None:
        r = combination.get("fp_frozen_reading", getattr(base, "fp_frozen_reading", "frozen"))
    if not hasattr(base, "fp_frozen_reading"):
        frozen_readings = ("frozen",)  # the one frozen map of a model without readings
    valid = (*frozen_readings, ANY_READING)
    if r not in valid:
        raise ParameterError(f"frozen_reading = {r!r} is not valid; valid: {', '.join(valid)}")
    return str(r)


def search(
    preset: str,
    *,
    combination: Mapping[str, object] | None = None,
    bounds=None,
    seed: int = 0,
    popsize: int = QUICK_BUDGET["popsize"],
    maxiter: int = QUICK_BUDGET["maxiter"],
    max_evaluations: int | None = QUICK_BUDGET["max_evaluations"],
    backend: str = "loky",
    scheduler: str | None = None,
    n_jobs: int | None = None,
    frozen_reading: str | None = None,
    speed: float = 1.2,
    free: str = "fp_offset_m",
    engine: str = "fast",
    frozen_readings: tuple[str, ...] = FROZEN_READINGS,
    progress_bar: bool | None = False,
) -> SearchResult:
    """Differential evolution over the open parameters for one combination of readings.

    The objective (module doc) is, for an admissible gait, its frozen max|λ| under
    ``frozen_reading`` (at most 10); an inadmissible gait scores 10 plus its summed
    normalised criterion violations (at most 80 of them); no gait scores 100. Each
    candidate is :func:`~fowalk.atlas.point.evaluate_point` from the preset's gait by the
    homotopy, so the result does not depend on the backend. Differential evolution is
    scipy's ``best1bin`` with dithered mutation (0.5, 1), recombination 0.7, a Latin
    hypercube initial population, ``updating="deferred"``, ``polish=False`` and ``tol=0``
    (the budget is spent unless every member has the same score).

    Parameters
    ----------
    preset : str
        The base preset (its gait starts every homotopy).
    combination : Mapping of str to object, optional
        The discrete readings' settings held during the search (e.g. one item of
        ``combinations()``); default: the preset's own.
    bounds : sequence of OpenParameter or Mapping of str to (float, float), optional
        The searched fields and ranges; default the model's ``OPEN_PARAMETERS``.
    seed : int
        Seed of the optimiser's random numbers (the only randomness).
    popsize : int
        Members per searched field (population ``max(5, popsize * N)``).
    maxiter : int
        Generations after the initial population; at most ``population * (maxiter + 1)``
        evaluations.
    max_evaluations : int, optional
        A cap on the evaluations: the first ``max_evaluations`` candidates in the
        optimiser's order are evaluated (the rest of their generation, even of the initial
        population, scores inf and is never accepted) and the search stops there. None: no
        cap.
    backend : {"serial", "loky", "dask"}
        Where the candidates of a generation are evaluated
        (:func:`fowalk.sweeps.grid.execute`).
    scheduler : str, optional
        Dask scheduler address; None starts one local cluster for the whole search.
    n_jobs : int, optional
        Local worker processes (default all cores).
    frozen_reading : str, optional
        The ``fp_frozen_reading`` the objective scores, or ``"any"`` (the least frozen
        max|λ| over ``frozen_readings``); default the combination's (else the preset's).
    speed : float
        Imposed mean speed (m/s).
    free : str
        The field that holds the speed.
    engine : {"fast", "reference"}
    frozen_readings : tuple of str
        The frozen-placement readings evaluated at every gait.
    progress_bar : bool or None
        A progress bar over the evaluations (None: on a terminal).

    Returns
    -------
    SearchResult
        A failure of the search is its ``status`` and ``message``, never an exception.

    Raises
    ------
    ParameterError
        An unknown preset, a bad combination, bounds, budget, backend or reading.
    """
    from scipy.optimize import differential_evolution

    combination = dict(combination or {})
    base0 = get_preset(preset)
    base = dataclasses.replace(base0, **combination)  # validates the combination
    fields, ranges = _bounds(base, bounds)
    _check_budget(popsize, maxiter, max_evaluations, seed, backend)
    frozen_readings = tuple(frozen_readings)
    reading = _reading(base, combination, frozen_reading, frozen_readings)
    objective = _Objective(preset, tuple(sorted(combination.items())), fields, reading, free,
                           float(speed), engine, frozen_readings)  # fmt: skip
    _check_options(base, free, speed, engine, frozen_readings)
    population = max(5, int(popsize) * len(fields))
    n_max = population * (int(maxiter) + 1)
    if max_evaluations is not None:
        n_max = min(n_max, int(max_evaluations))
    budget = {
        "popsize": int(popsize),
        "maxiter": int(maxiter),
        "seed": int(seed),
        "population": population,
        "max_evaluations": n_max,
    }
    cluster = None
    t0 = time.perf_counter()
    with progress(total=budget["max_evaluations"], desc=f"search {preset}", unit="gait",
                  enabled=progress_bar) as bar:  # fmt: skip
        rec = _Recorder(objective, backend=backend, scheduler=scheduler, n_jobs=n_jobs, bar=bar,
                        cap=n_max)  # fmt: skip
        rec.capped = n_max < population * (int(maxiter) + 1)
        try:
            if backend == "dask" and scheduler is None:
                from distributed import LocalCluster

                cluster = LocalCluster(n_workers=n_workers(n_jobs), threads_per_worker=1,
                                       processes=True, dashboard_address=None)  # fmt: skip
                rec.scheduler = cluster.scheduler_address
            res = differential_evolution(objective, ranges, maxiter=int(maxiter),
                                         popsize=int(popsize), tol=0.0, atol=0.0,
                                         callback=rec.stop,
                                         rng=int(seed), polish=False, updating="deferred",
                                         workers=rec, init="latinhypercube")  # fmt: skip
            failure, optimizer = None, str(res.message)
        except _OUTCOMES as exc:  # a worker or solver failure is an outcome
            failure, optimizer = f"{type(exc).__name__}: {exc}", "did not finish"
        finally:
            if cluster is not None:
                cluster.close()
    budget.update(generations=max(rec.generations - 1, 0), optimizer=optimizer)
    elapsed = time.perf_counter() - t0
    _log.info("search %s %s: %d evaluations in %.1f s", preset, combination,
              len(rec.points), elapsed)  # fmt: skip
    return _result(preset, combination, fields, ranges, reading, rec, budget, failure, elapsed)


def _readings_of(objective: _Objective, points) -> tuple[str, ...]:
    """The frozen readings asked for, then any other the points carry (a model without
    readings: ``"frozen"``)."""
    keys = dict.fromkeys(objective.frozen_readings)
    for p in points:
        keys.update(dict.fromkeys(p.frozen_multipliers))
    if not hasattr(get_preset(objective.preset), "fp_frozen_reading"):
        keys = dict.fromkeys(k for k in keys if k not in FROZEN_READINGS) or {"frozen": None}
    return tuple(keys)


def _result(preset, combination, fields, ranges, reading, rec: _Recorder, budget, failure,
            elapsed) -> SearchResult:  # fmt: skip
    points = tuple(rec.points)
    scores = np.asarray(rec.scores, dtype=float)
    gaits = sum(p.status is PointStatus.OK for p in points)
    adm = [i for i, p in enumerate(points) if p.status is PointStatus.OK and p.admissible]
    best_i = min(adm, key=lambda i: (scores[i], i)) if adm else None
    best = None if best_i is None else points[best_i]
    n = len(points)
    if failure is not None:
        status, message = SearchStatus.FAILED, f"after {n} evaluations: {failure}"
    elif best is not None:
        lam = frozen_value(best, reading)
        status = SearchStatus.FOUND
        message = (f"{len(adm)} of {n} candidates admissible; least frozen max|λ| "
                   f"({reading}) {lam:.6g} ({'stable' if lam < 1.0 else 'unstable'})")  # fmt: skip
    elif gaits:
        status = SearchStatus.NO_ADMISSIBLE
        message = f"{gaits} of {n} candidates have a gait, none admissible"
    else:
        status = SearchStatus.NO_GAIT
        message = f"none of {n} candidates has a gait"
    return SearchResult(
        preset=preset, combination=dict(combination), fields=fields, bounds=ranges,
        reading=reading, status=status, message=message, best=best,
        best_score=math.nan if best_i is None else float(scores[best_i]), n_evaluations=n,
        n_gaits=gaits, n_admissible=len(adm),
        distribution=distribution(points, _readings_of(rec.objective, points)),
        budget=budget, vectors=np.asarray(rec.vectors, dtype=float).reshape(n, len(fields)),
        scores=scores, points=points, elapsed_s=float(elapsed),
        seconds=np.asarray(rec.seconds, dtype=float).reshape(n, 2),
    )  # fmt: skip


def search_all(
    preset: str,
    *,
    combinations: Sequence[Mapping[str, object]] | None = None,
    frozen_reading: str | None = ANY_READING,
    **options,
) -> tuple[SearchResult, ...]:
    """:func:`search` for every orbit-changing combination of the readings.

    The frozen-placement readings do not change the orbit, so they are not combined: every
    gait's frozen multipliers are evaluated under each of them, and by default the
    objective scores the most stable one (``frozen_reading="any"``); each result's
    ``distribution`` has every reading's quantiles.

    Parameters
    ----------
    preset : str
    combinations : sequence of Mapping, optional
        The settings of each search; default the model's
        ``combinations(orbit_changing_only=True)`` (the default combination first).
    frozen_reading : str, optional
        As for :func:`search` (None: each combination's own reading).
    **options
        Passed to :func:`search` (``bounds``, ``seed``, ``popsize``, ``maxiter``,
        ``backend``, ...).

    Returns
    -------
    tuple of SearchResult
        One per combination, in order.
    """
    if combinations is None:
        module = model_of(get_preset(preset)).module
        readings = getattr(module, "READINGS", ())
        if readings:
            from fowalk.model.walker_readings import combinations as combine

            combinations = combine(readings, orbit_changing_only=True)
        else:
            combinations = [{}]
    return tuple(search(preset, combination=c, frozen_reading=frozen_reading, **options)
                 for c in combinations)  # fmt: skip
