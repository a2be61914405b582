"""Basins of attraction: 1-D or 2-D slices through a gait's section state, for any model.

A sweep takes a periodic gait (:func:`fowalk.stability.orbits.find_orbit`) on one of its
model's sections (default: the model's first; the walker's stroboscopic section), picks one
or two named section coordinates (e.g. ``vx`` and ``y``), and starts one walk from every
cell of a grid over them (the other coordinates stay at the fixed point; the cell's
section state lifted to a full state, ``Section.lift``).

Where the model has a section at its stride event (``model.stride_event``: the walker's
left touchdown, the rimless wheel's heel strike), each start is walked for ``K`` returns'
stride events (``K`` strides of the walker: one left touchdown per clock period on its
stroboscopic section; ``K`` times the orbit's stride events per return on an event
section) by the compiled batch engine, and classified by its states just after its last
stride events, read in that section's coordinates (and the event time modulo the clock
period, if the model has a clock); the orbit's reference is its own state at the same
event. A model without such a section is walked through ``K`` returns to the sweep's
section and classified at its crossings. The classes:

``converged``
    back on the orbit: the last stride-event state (crossing) is within ``tol`` of one of
    the orbit's own in a period (max-norm over the coordinates, in their units, and the
    event time offset in s; default ``tol = 1e-3``) and the mode matches.
``other_gait``
    settled on a different periodic gait: the states of the last two periods repeat
    within ``tol`` with a period of 1 to 4 events (the smallest is recorded; it needs
    ``K >= 3 period``), more than ``10 tol`` from the orbit; its speed (``sum dx / sum dt``
    over the last period) is recorded.
``fell``
    the walk ended with a failure; ``failure`` is the :class:`~fowalk.sim.results.Outcome`
    (``fell``, ``nonphysical``, ``zeno``, ``solver_failure``).
``undecided``
    still walking, but neither (e.g. converging too slowly, or no stride event for three
    Zeno windows).

Without feedback (``fp = False``) the model's feedback is frozen at its values along the
orbit (:func:`fowalk.stability.orbits.frozen_placement`; the walker's foot placement): the
same orbit, another map. A model without feedback refuses ``fp = False``.

Summary numbers: the fraction of converged cells and the *radius*, the largest radius of a
disc around the fixed point, in coordinates scaled by the orbit's own range (max - min of
that coordinate over one period of the orbit), that holds only converged grid cells. It is
the distance of the nearest non-converged cell (so it is resolved to the grid spacing); if
every cell converged it is the distance to the nearest grid edge and flagged as a lower
bound.

Parallel execution (``backend``): ``serial`` (this process), ``loky`` (joblib's process
pool on all local cores, the default) or ``dask`` (joblib's dask backend on a
``dask.distributed`` cluster: ``scheduler`` is its address, or ``None`` to start a local
cluster). Cells are sent in blocks; every cell's walk is independent and deterministic, so
all backends give identical results. Results are saved after every block
(:mod:`fowalk.sweeps.storage`); running the same sweep again resumes it.

The sweep itself is the model-agnostic :func:`fowalk.sweeps.grid.run_grid`; this module
adds what is particular to basins: the specification (:class:`BasinSpec`), the set-up
from the orbit (:mod:`fowalk.sweeps.basin_setup`), the walk and classification of the
cells (:mod:`fowalk.sweeps.basin_cells`) and the summary (:func:`summarize`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fowalk.model.params import ParameterError, Range
from fowalk.sim.api import ENGINES
from fowalk.sweeps.basin_cells import (
    C_CONVERGED,
    C_FELL,
    C_OTHER,
    C_UNDECIDED,
    CLASSES,
    MAX_PERIOD,
    classify,
)
from fowalk.sweeps.basin_cells import warm_up as _warm_up  # noqa: F401 (warms bench workers)
from fowalk.sweeps.basin_setup import CELL_VARS, DEFAULT_SPAN, from_file, prepare
from fowalk.sweeps.grid import BACKENDS, default_block_size, run_grid
from fowalk.util import get_logger

__all__ = [
    "BACKENDS",
    "CLASSES",
    "C_CONVERGED",
    "C_FELL",
    "C_OTHER",
    "C_UNDECIDED",
    "DEFAULT_SPAN",
    "GRID_CELLS",
    "MAX_STEP",
    "RTOL",
    "MAX_PERIOD",
    "STRIDES",
    "TOL",
    "BasinResult",
    "BasinSpec",
    "classify",
    "run_sweep",
    "summarize",
]

#: Valid values of the sweep settings; the command line's options use the same objects.
GRID_CELLS = Range(2, 512, integer=True)  # cells per axis
STRIDES = Range(1, 1000, integer=True)
TOL = Range(0.0, 1.0, "section units", open_lo=True, open_hi=True)
RTOL = Range(0.0, 1e-3, open_lo=True, open_hi=True)
MAX_STEP = Range(0.0, 1.0, "s", open_lo=True)
_log = get_logger(__name__)


# =======================================================================================
# Sweep specification
# =======================================================================================
@dataclass(frozen=True)
class BasinSpec:
    """What to sweep.

    Attributes
    ----------
    axes : (str, str) or (str,)
        Two distinct coordinate names of the section (``make_section(params,
        section).names``), or one (a 1-D section, or a line through a larger one).
    grid : tuple of int
        Cells along each axis, each in ``[2, 512]`` (an integer: the same on every axis).
    strides : int
        ``K``, strides walked per cell, in ``[1, 1000]``.
    fp : bool
        The model's feedback on (``True``) or frozen at the orbit's values (the walker's
        foot placement).
    span : (float, float) or None
        Half-widths (axis units) of a grid centred on the fixed point (offset mode).
        ``None``: :data:`DEFAULT_SPAN` times the orbit's range (max - min over a period)
        on each side.
    limits : ((lo, hi), (lo, hi)) or None
        Absolute axis values instead of offsets (overrides ``span``).
    engine : {"fast", "reference"}
        Compiled batch engine or the scipy reference engine.
    tol : float
        Convergence / periodicity tolerance (section units; the walker: s, m, m/s), see
        the module docstring.
    rtol : float
        Integrator tolerance (atol is the same number). With the ledger integrals out of
        the error control (``simulate_batch(ledger=False)``) the steps are set by
        ``max_step`` at any rtol down to 1e-9, so 1e-9 costs what 1e-6 does. On 48 x 48
        grids of case1 and case2, rtol 1e-6, 1e-9 and 1e-11 classify all but 0-3 boundary
        cells of 2304 alike (``docs/performance.md``).
    max_step : float
        Largest integrator step (s); the guards are screened at its midpoint and end, and
        checked at its quarter points where that screen is suspicious.
    section : str or None
        The section of the sweep (a name in the model's ``SECTIONS``); ``None``: the
        model's first section valid for the parameters.
    """

    axes: tuple[str, ...] = ("vx", "y")
    grid: tuple[int, int] = (128, 128)
    strides: int = 20
    fp: bool = True
    span: tuple[float, float] | None = None
    limits: tuple[tuple[float, float], tuple[float, float]] | None = None
    engine: str = "fast"
    tol: float = 1e-3
    rtol: float = 1e-9
    max_step: float = 0.02
    section: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "axes", tuple(self.axes))
        g = (self.grid,) * len(self.axes) if np.isscalar(self.grid) else tuple(self.grid)
        object.__setattr__(self, "grid", g)
        if self.span is not None:
            object.__setattr__(self, "span", tuple(float(v) for v in self.span))
        if self.limits is not None:
            object.__setattr__(self, "limits", tuple((float(a), float(b)) for a, b in self.limits))

    @property
    def mode(self) -> str:
        return "absolute" if self.limits is not None else "offset"

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.grid))

    def validate(self, names: tuple[str, ...]) -> None:
        """Raise :class:`ParameterError` naming the field, the value and the valid range."""
        n_ax = len(self.axes)
        if n_ax not in (1, 2):
            raise ParameterError(f"axes = {','.join(self.axes)!r} must name one or two axes")
        for a in self.axes:
            if a not in names:
                raise ParameterError(
                    f"axes: unknown axis {a!r}; valid section coordinates: {', '.join(names)}"
                )
        if n_ax == 2 and self.axes[0] == self.axes[1]:
            raise ParameterError(f"axes = {','.join(self.axes)!r}: the two axes must differ")
        if len(self.grid) != n_ax:
            raise ParameterError(f"grid = {self.grid!r} must be one integer or one per axis")
        for n in self.grid:
            GRID_CELLS.check("grid", n)
        STRIDES.check("strides", self.strides)
        if self.span is not None:
            if len(self.span) != n_ax:
                raise ParameterError(f"span = {self.span!r} must give one half-width per axis")
            for a, s in zip(self.axes, self.span, strict=True):
                if not (math.isfinite(s) and s > 0):
                    raise ParameterError(
                        f"span of {a} = {s!r} is out of range; valid range (0, inf) (axis units)"
                    )
        if self.limits is not None:
            if len(self.limits) != n_ax:
                raise ParameterError(f"limits = {self.limits!r} must give one LO:HI pair per axis")
            for a, (l0, l1) in zip(self.axes, self.limits, strict=True):
                if not (math.isfinite(l0) and math.isfinite(l1) and l1 > l0):
                    raise ParameterError(
                        f"limits of {a} = {l0!r}:{l1!r} is not valid; need finite LO < HI"
                    )
        if self.engine not in ENGINES:
            raise ParameterError(
                f"engine = {self.engine!r} is not valid; choose {', '.join(ENGINES)}"
            )
        TOL.check("tol", self.tol)
        RTOL.check("rtol", self.rtol)
        MAX_STEP.check("max_step", self.max_step)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["axes"] = list(self.axes)
        d["grid"] = [int(n) for n in self.grid]
        d["strides"] = int(self.strides)
        d["span"] = None if self.span is None else list(self.span)
        d["limits"] = None if self.limits is None else [list(v) for v in self.limits]
        return d


# =======================================================================================
# Running a sweep
# =======================================================================================
@dataclass
class BasinResult:
    """A finished (or partly finished) sweep: the dataset and its summary."""

    dataset: Any
    summary: dict


def _open_or_start(spec, params, orbit, out, overwrite):
    """The sweep's set-up and the file's journal (``None`` without ``out``): read from
    ``out`` if it exists (and ``overwrite`` is off), else prepared from the orbit."""
    from fowalk.sweeps.gridfile import BlockJournal
    from fowalk.sweeps.storage import (
        BasinFileError,
        clear_journal,
        journal_key,
        read_basin,
        remove_stale_temporaries,
        require_compatible,
        write_basin,
    )

    if out is not None:
        remove_stale_temporaries(out)
        if Path(out).exists() and not overwrite:
            ds = read_basin(out)
            require_compatible(ds, out, params.to_dict(), spec.to_dict())
            try:
                setup = from_file(ds, spec, params)
            except (KeyError, ValueError, TypeError) as exc:
                raise BasinFileError(f"{str(out)!r} is a corrupt basin file ({exc})") from None
            _log.info("resuming basin file %s", out)
            return setup, BlockJournal(out, journal_key(ds))
    if orbit is None:
        from fowalk.stability.orbits import find_orbit

        orbit = find_orbit(params, spec.section, engine=spec.engine)
    setup = prepare(spec, params, orbit)
    for name, (dt, fill, _) in CELL_VARS.items():
        setup.arrays[name] = np.full(spec.grid, fill, dtype=dt)
    if out is None:
        return setup, None
    clear_journal(out)  # of an overwritten file
    ds = setup.dataset()
    write_basin(out, ds)
    return setup, BlockJournal(out, journal_key(ds))


def run_sweep(
    spec: BasinSpec,
    params,
    *,
    orbit=None,
    out: str | Path | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    n_jobs: int | None = None,
    block_size: int | None = None,
    threads: int = 1,
    overwrite: bool = False,
    progress: bool | None = False,
    label: str | None = None,
    max_blocks: int | None = None,
) -> BasinResult:
    """Run (or resume) a basin sweep.

    Parameters
    ----------
    spec : BasinSpec
    params : ModelParams
        Parameters as requested (the walker: with the preset's foot-placement feedback);
        with ``spec.fp = False`` the feedback is frozen at the orbit's values.
    orbit : Orbit, optional
        The gait of ``params`` (default: :func:`fowalk.stability.orbits.find_orbit`; not needed when
        resuming a file, whose orbit is reused).
    out : path, optional
        Basin file (NetCDF-4). If it exists and was made with the same parameters and
        settings, the sweep resumes; different settings raise
        :class:`~fowalk.sweeps.storage.BasinFileError`.
    backend : {"loky", "serial", "dask"}
    scheduler : str, optional
        Dask scheduler address (``backend="dask"``); ``None`` starts a local cluster.
    n_jobs : int, optional
        Local worker processes (loky, local dask cluster); default all cores.
    block_size : int, optional
        Cells per block (default ``ceil(cells / 64)``, at most 4096).
    threads : int
        Threads of the compiled batch engine inside each block
        (``simulate_batch(n_jobs=...)``: its kernels release the GIL); the reference
        engine and a model classified at its section crossings walk the cells in that
        many Python threads.
    overwrite : bool
        Start over even if ``out`` exists.
    progress : bool or None
        Progress bar on stderr (``None``: only on a terminal).
    label : str, optional
        Name of the parameter set (e.g. the preset) for the summary.
    max_blocks : int, optional
        Stop after this many blocks (for tests and chunked runs; the file stays resumable).

    Returns
    -------
    BasinResult
    """
    from fowalk.maps.section import make_section
    from fowalk.sweeps.storage import write_basin

    if backend not in BACKENDS:
        raise ParameterError(f"backend = {backend!r} is not valid; choose one of: {BACKENDS}")
    names = (orbit.section if orbit is not None else make_section(params, spec.section)).names
    spec.validate(names)
    if block_size is not None and int(block_size) < 1:
        raise ParameterError(f"block_size = {block_size!r} is out of range; valid range [1, inf)")
    t_start = time.perf_counter()
    setup, journal = _open_or_start(spec, params, orbit, out, overwrite)
    pending = np.flatnonzero(setup.arrays["done"].reshape(-1) == 0)
    size = default_block_size(spec.n_cells) if block_size is None else int(block_size)
    try:
        computed = run_grid(
            pending, setup.evaluator(threads), setup.arrays, backend=backend,
            scheduler=scheduler, n_jobs=n_jobs, block_size=size, max_blocks=max_blocks,
            journal=journal, progress_bar=progress, desc="basin",
        )  # fmt: skip
    finally:
        if journal is not None:  # the journal (this run's blocks, a killed one's) into the file
            write_basin(out, setup.dataset())
            journal.clear()
    ds = setup.dataset()
    summary = summarize(ds)
    summary.update(
        computed_cells=int(computed),
        elapsed_s=time.perf_counter() - t_start,
        backend=backend,
        block_size=size,
        preset=label,
        out=None if out is None else str(out),
    )
    return BasinResult(ds, summary)


# =======================================================================================
# Summary
# =======================================================================================
def summarize(ds) -> dict:
    """Fractions per class, the radius, other gaits' speeds, failure kinds."""
    spec = json.loads(ds.attrs["spec_json"])
    orbit = json.loads(ds.attrs["orbit_json"])
    axes = list(spec["axes"])
    names = orbit["names"]
    z = np.array(orbit["fixed_point"])
    rng = np.array(orbit["range"])
    idx = [names.index(a) for a in axes]
    done = np.asarray(ds["done"].values) == 1
    cls = np.asarray(ds["outcome"].values)
    n_done = int(done.sum())
    frac = {c: (float(np.sum(done & (cls == k)) / n_done) if n_done else None)
            for k, c in enumerate(CLASSES)}  # fmt: skip
    # offsets in orbit ranges along each axis, and their distance from the fixed point
    us = [(np.asarray(ds[a].values) - z[i]) / rng[i] for a, i in zip(axes, idx, strict=True)]
    R = np.sqrt(sum(u**2 for u in np.meshgrid(*us, indexing="ij")))
    bad = done & (cls != C_CONVERGED)
    if not n_done:
        radius, bounded = None, False
    elif bad.any():
        radius, bounded = float(R[bad].min()), False
    else:  # every cell converged: the disc is limited by the grid
        edge = min(min(-u.min(), u.max()) for u in us)
        radius, bounded = float(max(0.0, edge)), True
    fell = done & (cls == C_FELL)
    fail = np.asarray(ds["failure"].values)
    kinds = ("ok", "fell", "nonphysical", "zeno", "solver_failure")
    failures = {kinds[k]: int(np.sum(fell & (fail == k))) for k in range(1, 5)}
    other = done & (cls == C_OTHER)
    sp = np.asarray(ds["speed"].values)[other]
    other_speeds = None
    if sp.size:
        vals, counts = np.unique(np.round(sp, 2), return_counts=True)
        order = np.argsort(-counts)[:5]
        other_speeds = {
            "min": float(sp.min()),
            "median": float(np.median(sp)),
            "max": float(sp.max()),
            "most_common_0.01": {f"{vals[k]:.2f}": int(counts[k]) for k in order},
        }
    return {
        "cells": int(cls.size),
        "done_cells": n_done,
        "complete": n_done == cls.size,
        "axes": axes,
        "grid": [int(n) for n in cls.shape],
        "strides": int(spec["strides"]),
        "fp": "on" if spec["fp"] else "off",
        "engine": spec["engine"],
        "orbit_speed_mps": orbit.get("speed_mps"),
        "frozen_dx_m": orbit.get("frozen_dx_m"),
        "fraction_converged": frac["converged"],
        "fractions": frac,
        "radius": radius,
        "radius_is_lower_bound": bounded,
        "radius_scale": {a: float(rng[i]) for a, i in zip(axes, idx, strict=True)},
        "failures": failures,
        "other_gait_speeds_mps": other_speeds,
    }
