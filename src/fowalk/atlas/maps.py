"""Two-parameter maps of the atlas: frozen-map stability and admissibility over a plane.

A map sweeps two continuous fields of a preset (``MAPS``: e.g. the push-off angle against
its duration) over a rectangular grid and evaluates the 1.2 m/s gait of every cell
(:func:`fowalk.atlas.point.evaluate_point`, ``fp_offset_m`` freed to hold the speed): its
multipliers with foot placement on, the frozen map's for every frozen-placement reading
(the same orbit), the admissibility criteria and the human-gait measures.

Order of the cells (what makes the map deterministic). A gait is found by Newton from a
neighbour, so the result of a cell can depend on where its seed came from; the order is
therefore fixed, not left to the workers:

1. the *seed column* ``x = x[0]``, ``y`` swept upward, in this process: its first cell from
   the preset's gait by :func:`~fowalk.atlas.point.evaluate_point`'s homotopy, each next
   cell seeded by the last cell that found a gait;
2. every *row* (``y`` fixed, ``x`` swept from the seed column's cell) as one block of
   :func:`fowalk.sweeps.grid.run_grid`, each cell seeded by the last good cell to its left
   (the row's seed-column cell first; with no good cell yet, the homotopy).

A row whose own seed-column cell has no gait starts from the last seed-column cell below
it that has one. A row depends only on the seed column, so serial, loky and dask give
identical arrays (``tests/test_atlas_maps.py``), and the rows can run in any order. A cell
whose gait is not found is a status (``no_gait``, ``fell``, ``failed``), never an
exception.

What a cell costs. Newton from a neighbour and the evaluation (the map Jacobian with
feedback, the frozen Jacobian under each of the three frozen readings, the monitors) run
about 90 strides of the compiled engine. The homotopies cost tens to hundreds more, so a
map uses them sparingly (``evaluate_point(fallback=...)``): the homotopy from the preset
only while no gait has been found at all; after a failed Newton from the cell just before,
the homotopy from that cell's parameters (``fallback="seed"``: one cell's step, short on a
fine map; on a coarse one it spans a long path, so a coarse map is not proportionally
cheaper); from a seed further back (the cells in between failed), Newton alone
(``fallback="newton"``). A no-gait cell therefore means: not reached from the last gait
found in the map's order, the neighbour's homotopy included where there was one.

The file. A map file is a grid file (:mod:`fowalk.sweeps.gridfile`: NetCDF-4 rewritten only
whole and atomically, every finished row journaled at once, so a killed run loses no row
and a rerun resumes). Its attributes describe it completely: the format, the preset, the
base parameters, the map's settings (fields, ranges, cells, speed, free field, engine,
frozen readings) and the software versions. A rerun with other settings is refused
(:class:`MapFileError`, naming the settings that differ); ``resume=False`` starts over.
The seed column is recomputed on a resume (it is deterministic, and a few per cent of a
map); the rows already in the file are not.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fowalk.atlas.admissible import CRITERIA
from fowalk.atlas.point import FROZEN_READINGS, evaluate_point
from fowalk.model.params import ParameterError, Range
from fowalk.sweeps.grid import BACKENDS, run_grid
from fowalk.sweeps.gridfile import (
    DONE,
    BlockJournal,
    GridFileError,
    clear_journal,
    merge_journal,
    open_dataset,
    remove_stale_temporaries,
    settings_diff,
    settings_key,
    write_dataset,
)
from fowalk.util import get_logger, progress

__all__ = [
    "CELLS",
    "CRITERIA",
    "FORMAT",
    "FROZEN_READINGS",
    "MAPS",
    "STATUSES",
    "MapAxes",
    "MapFileError",
    "map_axes",
    "read_map",
    "run_map",
]

FORMAT = "fowalk-atlas-map/1"
#: Cells per axis of a map.
CELLS = Range(2, 512, integer=True)
#: Status codes of the ``status`` variable (index = code; -1: not computed).
STATUSES = ("ok", "no_gait", "fell", "failed")
#: The attributes whose hash ties a journal block to its file.
_KEY_ATTRS = ("format", "preset", "params_json", "spec_json")
_log = get_logger(__name__)


class MapFileError(GridFileError, ParameterError):
    """A map file is missing, corrupt, of another format, or made with other settings
    (a :class:`~fowalk.model.params.ParameterError` too: the command line exits 2)."""


# =======================================================================================
# The maps
# =======================================================================================
def _open_bounds(field: str) -> tuple[float, float] | None:
    """The a-priori atlas range of ``field``: [0, 1] for a blend, else its
    ``OPEN_PARAMETERS`` entry of the walker's readings registry (None if it has none)."""
    if field.endswith("_blend"):
        return (0.0, 1.0)
    from fowalk.model import walker

    for op in getattr(walker, "OPEN_PARAMETERS", ()):
        if op.field == field:
            return (float(op.lo), float(op.hi))
    return None


@dataclass(frozen=True)
class MapAxes:
    """The two swept fields of a map and their ranges.

    Attributes
    ----------
    x, y : str
        Continuous float fields of the parameters (``x`` along a row, ``y`` along the
        seed column).
    x_range, y_range : (float, float) or None
        Closed ranges (field units); ``None``: the field's a-priori atlas range
        (``OPEN_PARAMETERS``; [0, 1] for a blend), resolved by :func:`map_axes`.
    why : str
        What the map asks.
    """

    x: str
    y: str
    x_range: tuple[float, float] | None = None
    y_range: tuple[float, float] | None = None
    why: str = ""

    def resolved(self) -> MapAxes:
        """These axes with every ``None`` range replaced by its a-priori range.

        Raises
        ------
        ParameterError
            A field without an a-priori range and without a given one.
        """
        rng = {}
        for k in ("x", "y"):
            r = getattr(self, f"{k}_range")
            if r is None:
                r = _open_bounds(getattr(self, k))
            if r is None:
                raise ParameterError(
                    f"map axis {k} = {getattr(self, k)!r} has no a-priori range "
                    "(OPEN_PARAMETERS); give it as (field, lo, hi)"
                )
            rng[f"{k}_range"] = (float(r[0]), float(r[1]))
        return dataclasses.replace(self, **rng)


_NAMED: dict[str, MapAxes] = {
    "pushoff": MapAxes("pushoff_angle_deg", "pushoff_duration_frac",
                       why="how far and how fast the foot is driven at push-off"),
    "foot": MapAxes("foot_length_m", "ka_ss_Nmprad",
                    why="foot length against the stance ankle stiffness"),
    "ankle_blend": MapAxes("ankle_neutral_blend", "foot_length_m",
                           why="the ankle's neutral angle reading (0 vertical, 1 touchdown) "
                           "against foot length"),
    "timing": MapAxes("stiffness_timing_blend", "pushoff_angle_deg",
                      why="clock-timed or contact-timed stiffness against the push-off angle"),
}  # fmt: skip


def _resolved(axes: MapAxes) -> MapAxes:
    try:
        return axes.resolved()
    except ParameterError:  # a field without an a-priori range: map_axes says so
        return axes


#: The named maps: fields and default ranges (``OPEN_PARAMETERS``, [0, 1] for the blends).
MAPS: dict[str, MapAxes] = {k: _resolved(v) for k, v in _NAMED.items()}


def map_axes(name_or_axes: str | MapAxes | Sequence, params=None) -> MapAxes:
    """The resolved axes of a named map, a :class:`MapAxes`, or ``((x, lo, hi), (y, lo,
    hi))`` (a field name alone takes its a-priori range).

    ``params`` (optional) checks that both are continuous fields and the ranges valid.

    Raises
    ------
    ParameterError
        An unknown map name, a malformed axis, equal fields, an empty or invalid range.
    """
    if isinstance(name_or_axes, str):
        if name_or_axes not in MAPS:
            raise ParameterError(f"map = {name_or_axes!r} is not valid; valid: {', '.join(MAPS)}")
        axes = MAPS[name_or_axes]
    elif isinstance(name_or_axes, MapAxes):
        axes = name_or_axes
    else:
        try:
            ax = [(a, None) if isinstance(a, str) else (a[0], (a[1], a[2])) for a in name_or_axes]
            (fx, rx), (fy, ry) = ax
        except (TypeError, ValueError, IndexError):
            raise ParameterError(f"map axes = {name_or_axes!r} is not valid; give a map name "
                                 "or ((x, lo, hi), (y, lo, hi))") from None  # fmt: skip
        axes = MapAxes(str(fx), str(fy), rx, ry)
    axes = axes.resolved()
    if axes.x == axes.y:
        raise ParameterError(f"map axes x = y = {axes.x!r}: the two fields must differ")
    for k in ("x", "y"):
        lo, hi = getattr(axes, f"{k}_range")
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise ParameterError(f"map axis {k} range {lo!r}:{hi!r} is not valid; need finite "
                                 "lo < hi")  # fmt: skip
    if params is not None:
        from fowalk.continuation.gaits import _field

        for k in ("x", "y"):
            f, (lo, hi) = getattr(axes, k), getattr(axes, f"{k}_range")
            _field(params, f, f"map axis {k}")
            for v in (lo, hi):
                dataclasses.replace(params, **{f: v})  # validates: ParameterError
    return axes


# =======================================================================================
# The cells
# =======================================================================================
#: Per-cell variables: ``name: (dtype, fill, attrs)`` (``frozen_max_modulus`` has the
#: extra ``frozen_reading`` dimension).
CELL_VARS: dict[str, tuple[Any, Any, dict]] = {
    DONE: (np.int8, 0, {"long_name": "cell finished (1) or not yet computed (0)"}),
    "status": (np.int8, -1, {"long_name": "outcome of the cell's gait",
                             "flag_values": np.arange(-1, len(STATUSES), dtype=np.int8),
                             "flag_meanings": "not_computed " + " ".join(STATUSES)}),
    "max_modulus": (np.float64, np.nan, {"long_name": "max |multiplier|, foot placement on"}),
    "frozen_max_modulus": (np.float64, np.nan, {
        "long_name": "max |multiplier| of the map with foot placement frozen (per reading)"}),
    "admissible": (np.int8, -1, {"long_name": "all applicable admissibility criteria hold",
                                 "flag_values": np.array([-1, 0, 1], dtype=np.int8),
                                 "flag_meanings": "no_gait no yes"}),
    "speed": (np.float64, np.nan, {"long_name": "mean forward speed", "units": "m/s"}),
    "free_value": (np.float64, np.nan, {"long_name": "value of the free field holding the "
                                        "speed"}),
    "heel_off_pct": (np.float64, np.nan, {"long_name": "heel-off", "units": "% of the stride"}),
    "toe_off_pct": (np.float64, np.nan, {"long_name": "toe-off", "units": "% of the stride"}),
    **{f"ok_{c}": (np.int8, -1, {"long_name": f"criterion {c} holds",
                                 "flag_values": np.array([-1, 0, 1], dtype=np.int8),
                                 "flag_meanings": "not_applicable_or_no_gait no yes"})
       for c in CRITERIA},
}  # fmt: skip


def _cell_values(pt, readings: tuple[str, ...]) -> dict[str, Any]:
    """The per-cell values of an :class:`~fowalk.atlas.point.AtlasPoint`."""
    status = pt.status.value
    ok = status == "ok"
    fz = []
    for r in readings:
        lam = np.asarray(pt.frozen_multipliers.get(r, ()) if ok else ())
        fz.append(float(np.max(np.abs(lam))) if lam.size else math.nan)
    out = {
        "status": STATUSES.index(status) if status in STATUSES else STATUSES.index("failed"),
        "max_modulus": float(pt.max_modulus) if ok else math.nan,
        "frozen_max_modulus": np.array(fz),
        "admissible": -1,
        "speed": float(pt.speed_mps) if ok else math.nan,
        "free_value": float(pt.free_value) if ok else math.nan,
        "heel_off_pct": float(pt.human.get("heel_off_pct", math.nan)) if ok else math.nan,
        "toe_off_pct": float(pt.human.get("toe_off_pct", math.nan)) if ok else math.nan,
    }
    for c in CRITERIA:
        out[f"ok_{c}"] = -1
    adm = pt.admissibility if ok else None
    if adm is not None:
        out["admissible"] = int(bool(adm.ok))
        for cr in adm.criteria:
            if cr.name in CRITERIA and cr.ok is not None:
                out[f"ok_{cr.name}"] = int(bool(cr.ok))
    return out


@dataclass(frozen=True)
class _Task:
    """What every cell of a map needs, in plain data (picklable)."""

    preset: str
    base: dict
    x_field: str
    y_field: str
    x_values: np.ndarray
    y_values: np.ndarray
    speed: float
    free: str
    engine: str
    readings: tuple[str, ...]

    def params(self, ix: int, iy: int):
        from fowalk.model.registry import preset

        vals = {**self.base, self.x_field: float(self.x_values[ix]),
                self.y_field: float(self.y_values[iy])}  # fmt: skip
        return dataclasses.replace(preset(self.preset), **vals)

    def point(self, ix: int, iy: int, seed, *, adjacent: bool = True):
        """The cell's :class:`~fowalk.atlas.point.AtlasPoint` (a failure is a status).

        Without a seed: :func:`~fowalk.atlas.point.evaluate_point`'s homotopy from the
        preset. With a seed: Newton from it and, if ``adjacent`` (the seed is the cell
        just before in the map's order), the homotopy from the seed's parameters; never
        the homotopy from the preset (module docstring: what a cell costs).
        """
        return evaluate_point(self.params(ix, iy), preset=self.preset, seed=seed,
                              free=self.free, speed=self.speed, engine=self.engine,
                              frozen_readings=self.readings,
                              fallback="seed" if adjacent else "newton")  # fmt: skip


FROZEN = "frozen_max_modulus"


def _fz(reading: str) -> str:
    """The per-cell name of one reading's slice of ``frozen_max_modulus`` (the rows run and
    are journaled as per-cell arrays; the dataset stacks them on ``frozen_reading``)."""
    return f"{FROZEN}:{reading}"


def _cell_names(readings: Sequence[str]) -> list[str]:
    return [k for k in CELL_VARS if k != FROZEN] + [_fz(r) for r in readings]


def _line(
    task: _Task, cells: Sequence[tuple[int, int]], seed, *, adjacent: bool = True, bar=None
) -> tuple[dict, list]:
    """Evaluate ``cells`` ``(ix, iy)`` in order, each seeded by the last good one (first
    ``seed``; ``adjacent``: it is the cell just before the first); the per-cell arrays
    (shape (n,) each, without ``done``) and the points."""
    n = len(cells)
    arrays = {k: np.full(n, CELL_VARS[k.partition(":")[0]][1],
                         dtype=CELL_VARS[k.partition(":")[0]][0])
              for k in _cell_names(task.readings) if k != DONE}  # fmt: skip
    points = []
    for k, (ix, iy) in enumerate(cells):
        pt = task.point(ix, iy, seed, adjacent=adjacent)
        points.append(pt)
        adjacent = pt.ok
        vals = _cell_values(pt, task.readings)
        for name, v in vals.items():
            if name == FROZEN:
                for r, vr in zip(task.readings, v, strict=True):
                    arrays[_fz(r)][k] = vr
            else:
                arrays[name][k] = v
        if pt.ok:
            seed = pt
        if bar is not None:
            bar.update(1)
    return arrays, points


class RowCells:
    """The picklable ``evaluate`` of :func:`fowalk.sweeps.grid.run_grid` for a map: one
    block is one row (``y`` fixed), evaluated from its seed-column cell to the right."""

    def __init__(self, task: _Task, seeds: Sequence) -> None:
        self.task, self.seeds = task, list(seeds)

    def __call__(self, cells: np.ndarray) -> dict[str, np.ndarray]:
        t = self.task
        nx = len(t.x_values)
        cells = np.asarray(cells)
        iy = int(cells[0]) // nx
        if not np.array_equal(cells, iy * nx + np.arange(nx)):
            raise ValueError(f"a map block must be one whole row of {nx} cells")
        seed, own = self.seeds[iy]
        arrays, _ = _line(t, [(ix, iy) for ix in range(nx)], seed, adjacent=own)
        return arrays


def _seed_column(task: _Task, *, progress_bar: bool | None) -> list:
    """The seed of every row: the seed column's point (``x = x[0]``, evaluated serially
    upward, each cell seeded by the last that found a gait), or, where that cell has no
    gait, the last seed-column point below it that has one (None if there is none);
    with whether it is the row's own cell."""
    ny = len(task.y_values)
    with progress(total=ny, desc="map seed column", unit="cell", enabled=progress_bar) as bar:
        _, points = _line(task, [(0, iy) for iy in range(ny)], None, bar=bar)
    seeds, last = [], None
    for pt in points:
        last = pt if pt.ok else last
        seeds.append((last, pt.ok))
    return seeds


# =======================================================================================
# The file
# =======================================================================================
def _versions() -> dict[str, str]:
    from fowalk.sweeps.storage import versions

    return versions()


def _dataset(task: _Task, params, spec: dict, arrays: Mapping[str, np.ndarray]):
    """The self-describing map dataset of the per-cell ``arrays`` (shape (ny, nx) each)."""
    import xarray as xr

    dims = (task.y_field, task.x_field)
    units = {f.name: f.metadata.get("units", "") for f in dataclasses.fields(type(params))}
    coords = {
        task.x_field: (task.x_field, task.x_values, {"units": units.get(task.x_field, "")}),
        task.y_field: (task.y_field, task.y_values, {"units": units.get(task.y_field, "")}),
        "frozen_reading": ("frozen_reading", np.array(task.readings, dtype=object)),
    }
    data = {}
    for name, (_, _, attrs) in CELL_VARS.items():
        if name == FROZEN:
            stack = np.stack([arrays[_fz(r)] for r in task.readings], axis=-1)
            data[name] = ((*dims, "frozen_reading"), stack, dict(attrs))
        else:
            data[name] = (dims, arrays[name], dict(attrs))
    attrs = {
        "format": FORMAT,
        "title": "fowalk atlas map",
        "preset": task.preset,
        "x_field": task.x_field,
        "y_field": task.y_field,
        "params_json": json.dumps(params.to_dict()),
        "spec_json": json.dumps(spec),
        "software_versions_json": json.dumps(_versions()),
        "statuses": " ".join(STATUSES),
        "criteria": " ".join(CRITERIA),
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _cell_arrays(ds) -> dict[str, np.ndarray]:
    """The per-cell arrays (shape (ny, nx) each, own copies) of map dataset ``ds``."""
    out = {k: np.array(ds[k].values, dtype=CELL_VARS[k][0]) for k in CELL_VARS if k != FROZEN}
    fz = np.asarray(ds[FROZEN].values, dtype=np.float64)
    for i, r in enumerate(ds["frozen_reading"].values):
        out[_fz(str(r))] = np.ascontiguousarray(fz[..., i])
    return out


def read_map(path: str | Path):
    """Load a map file fully into memory (an ``xarray.Dataset``; the file is closed), with
    the finished rows of its journal merged in.

    Raises
    ------
    MapFileError
        The file does not exist, is not NetCDF-4, is corrupt, is not a map file of this
        format, or its journal holds a corrupt or foreign block.
    """
    try:
        ds = open_dataset(path, what="atlas map file", format=FORMAT,
                          json_attrs=("params_json", "spec_json"))  # fmt: skip
        for var in (*CELL_VARS, "frozen_reading"):
            if var not in ds:
                raise MapFileError(f"{str(path)!r} is a corrupt atlas map file: no {var!r}")
        # the journal holds one per-cell array per reading: merge them as 2-D variables
        readings = [str(r) for r in ds["frozen_reading"].values]
        flat = ds.drop_vars(FROZEN)
        dims = ds[DONE].dims
        for k, v in _cell_arrays(ds).items():
            if ":" in k:
                flat[k] = (dims, v)
        flat = merge_journal(flat, path, settings_key(ds, _KEY_ATTRS))
    except MapFileError:
        raise
    except GridFileError as exc:
        raise MapFileError(str(exc)) from None
    stack = np.stack([flat[_fz(r)].values for r in readings], axis=-1)
    out = flat.drop_vars([_fz(r) for r in readings])
    out[FROZEN] = ((*dims, "frozen_reading"), stack, ds[FROZEN].attrs)
    return out[list(ds.data_vars)]


def _require_compatible(ds, path, preset: str, params: dict, spec: dict) -> None:
    """Raise :class:`MapFileError` naming the settings that differ from the file's."""
    want = {"preset": preset, "params": json.loads(json.dumps(params)),
            "map": json.loads(json.dumps(spec))}  # fmt: skip
    got = {"preset": ds.attrs.get("preset"), "params": json.loads(ds.attrs["params_json"]),
           "map": json.loads(ds.attrs["spec_json"])}  # fmt: skip
    diffs = settings_diff(got, want)
    if diffs:
        more = f" (and {len(diffs) - 3} more)" if len(diffs) > 3 else ""
        raise MapFileError(
            f"atlas map file {str(path)!r} was made with different settings: "
            + "; ".join(diffs[:3]) + more + ". Resuming would mix two maps: write to "
            "another file, or start over (resume=False)"
        )  # fmt: skip


def _empty_arrays(shape: tuple[int, int], readings: Sequence[str]) -> dict[str, np.ndarray]:
    out = {}
    for name in _cell_names(readings):
        dt, fill, _ = CELL_VARS[name.partition(":")[0]]
        out[name] = np.full(shape, fill, dtype=dt)
    return out


# =======================================================================================
# Running a map
# =======================================================================================
def run_map(
    preset: str,
    name_or_axes: str | MapAxes | Sequence,
    *,
    n: int | tuple[int, int] = (64, 64),
    out: str | Path | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    n_jobs: int | None = None,
    speed: float = 1.2,
    resume: bool = True,
    settings: Mapping[str, object] | None = None,
    free: str = "fp_offset_m",
    engine: str = "fast",
    frozen_readings: tuple[str, ...] = FROZEN_READINGS,
    max_rows: int | None = None,
    progress_bar: bool | None = False,
):
    """Compute (or resume) a two-parameter map of a preset's gait (module docstring).

    Parameters
    ----------
    preset : str
        The base preset (e.g. ``"case2"``).
    name_or_axes : str or MapAxes or ((str, float, float), (str, float, float))
        A name of :data:`MAPS`, or the two fields with their ranges (:func:`map_axes`).
    n : int or (int, int)
        Cells ``(nx, ny)`` along x and y (one integer: both), each in [2, 512].
    out : path, optional
        The map file (NetCDF-4). If it exists and ``resume`` is on, the map resumes (the
        rows it holds are kept); made with other settings, it is refused.
    backend : {"loky", "serial", "dask"}
        Where the rows run (:func:`fowalk.sweeps.grid.execute`); every backend gives the
        same arrays.
    scheduler : str, optional
        Dask scheduler address (``backend="dask"``); ``None`` starts a local cluster.
    n_jobs : int, optional
        Local worker processes (default all cores).
    speed : float
        Mean speed (m/s) every gait is held at by ``free``.
    resume : bool
        Resume ``out`` if it exists (False: start over, overwriting it).
    settings : mapping, optional
        Fields set on the preset before the map (e.g. a combination of readings).
    free : str
        The field freed to hold the speed.
    engine : {"fast", "reference"}
    frozen_readings : tuple of str
        The frozen-placement readings whose frozen map every cell evaluates (the
        ``frozen_reading`` dimension).
    max_rows : int, optional
        Stop after this many rows (the file stays resumable; for chunked runs and tests).
    progress_bar : bool or None
        Progress bars on stderr (``None``: on a terminal).

    Returns
    -------
    xarray.Dataset
        Dimensions ``(y_field, x_field)`` (and ``frozen_reading``); variables ``status``
        (code into :data:`STATUSES`, -1 not computed), ``max_modulus``,
        ``frozen_max_modulus``, ``admissible`` and ``ok_<criterion>`` (1 / 0 / -1 not
        applicable or no gait), ``speed`` (m/s), ``free_value``, ``heel_off_pct``,
        ``toe_off_pct`` (% of the stride), ``done``; ``attrs["elapsed_s"]``,
        ``attrs["computed_rows"]`` and ``attrs["seed_column_s"]`` (the serial seed
        column's wall time) for this call (not stored in the file).

    Raises
    ------
    ParameterError
        A bad preset, map, range, cell count, backend, speed or setting.
    MapFileError
        ``out`` is corrupt or was made with other settings.
    """
    from fowalk.model.registry import preset as get_preset

    t0 = time.perf_counter()
    if backend not in BACKENDS:
        raise ParameterError(f"backend = {backend!r} is not valid; choose one of: {BACKENDS}")
    nx, ny = (n, n) if np.isscalar(n) else tuple(n)
    CELLS.check("n", nx)
    CELLS.check("n", ny)
    nx, ny = int(nx), int(ny)
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise ParameterError(f"speed = {speed!r} is not valid; a speed > 0 m/s")
    bad = [r for r in frozen_readings if r not in FROZEN_READINGS]
    if bad or not frozen_readings:
        raise ParameterError(f"frozen_readings = {frozen_readings!r} is not valid; choose "
                             f"from {FROZEN_READINGS}")  # fmt: skip
    try:
        base_params = get_preset(preset)
    except (KeyError, ValueError) as exc:
        raise ParameterError(f"preset = {preset!r} is not valid: {exc}") from None
    base = dict(settings or {})
    params = dataclasses.replace(base_params, **base)  # validates the settings
    axes = map_axes(name_or_axes, params)
    task = _Task(preset, base, axes.x, axes.y, np.linspace(*axes.x_range, nx),
                 np.linspace(*axes.y_range, ny), float(speed), free, engine,
                 tuple(frozen_readings))  # fmt: skip
    spec = {
        "name": name_or_axes if isinstance(name_or_axes, str) else None,
        "x": {"field": axes.x, "lo": axes.x_range[0], "hi": axes.x_range[1], "n": nx},
        "y": {"field": axes.y, "lo": axes.y_range[0], "hi": axes.y_range[1], "n": ny},
        "speed": float(speed), "free": free, "engine": engine,
        "frozen_readings": list(frozen_readings), "settings": base,
        "order": "seed column x[0] upward, then rows left to right",
    }  # fmt: skip
    arrays, journal = None, None
    if out is not None:
        remove_stale_temporaries(out)
        if Path(out).exists() and resume:
            ds = read_map(out)
            _require_compatible(ds, out, preset, params.to_dict(), spec)
            arrays = _cell_arrays(ds)
            journal = BlockJournal(out, settings_key(ds, _KEY_ATTRS))
            _log.info("resuming atlas map %s", out)
    if arrays is None:
        arrays = _empty_arrays((ny, nx), task.readings)
        if out is not None:
            clear_journal(out)  # of an overwritten file
            ds = _dataset(task, params, spec, arrays)
            write_dataset(out, ds)
            journal = BlockJournal(out, settings_key(ds, _KEY_ATTRS))
    pending_rows = np.flatnonzero(~(arrays[DONE] == 1).all(axis=1))
    computed, t_seed = 0, 0.0
    if pending_rows.size:
        t = time.perf_counter()
        seeds = _seed_column(task, progress_bar=progress_bar)
        t_seed = time.perf_counter() - t
        cells = (pending_rows[:, None] * nx + np.arange(nx)[None, :]).reshape(-1)
        try:
            computed = run_grid(cells, RowCells(task, seeds), arrays, backend=backend,
                                scheduler=scheduler, n_jobs=n_jobs, block_size=nx,
                                max_blocks=max_rows, journal=journal,
                                progress_bar=progress_bar, desc="atlas map")  # fmt: skip
        finally:
            if journal is not None:  # the journal (this run's rows) into the file
                write_dataset(out, _dataset(task, params, spec, arrays))
                journal.clear()
    ds = _dataset(task, params, spec, arrays)
    ds.attrs["elapsed_s"] = time.perf_counter() - t0
    ds.attrs["computed_rows"] = computed // nx
    ds.attrs["seed_column_s"] = t_seed
    return ds
