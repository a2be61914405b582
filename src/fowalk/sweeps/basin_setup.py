"""The set-up of a basin sweep: the orbit's data, the grid, and the basin dataset's layout.

Everything a sweep needs is reduced to plain data (:class:`BasinSetup`): the model, the
requested and effective parameters (the model's feedback frozen at the orbit's values
when the feedback is off), the section (name and factory options), the fixed point, the
orbit's ranges (the radius scale), its states at the model's stride event or its own
crossing of the section (the convergence reference) and the axis values of the grid. It
is built from an orbit (:func:`prepare`) or read back from a basin file
(:func:`from_file`), and it writes the self-describing dataset (:meth:`BasinSetup.dataset`,
format of :mod:`fowalk.sweeps.storage`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from fowalk.model.params import ParameterError
from fowalk.sweeps.basin_cells import CLASSES, BasinCells, StrideChart
from fowalk.sweeps.grid import Grid

if TYPE_CHECKING:
    from fowalk.sweeps.basins import BasinSpec

__all__ = ["CELL_VARS", "DEFAULT_SPAN", "BasinSetup", "from_file", "model_ref", "prepare"]

#: Default half-width of the grid, in orbit ranges (case2 with feedback: the basin's
#: radius is about 0.17 range, so the default grid shows its edge).
DEFAULT_SPAN = 0.25


def model_ref(model) -> str:
    """How a worker process finds ``model`` again: its registry name, else its file."""
    from fowalk.model.registry import available, get_model

    if model.name in available():
        try:
            if get_model(model.name) is model:
                return model.name
        except ValueError:
            pass
    path = getattr(model.module, "__file__", None)
    if path is None:
        raise ParameterError(f"model {model.name!r} is neither registered nor in a file: a "
                             "basin sweep cannot send it to worker processes")  # fmt: skip
    return str(path)


def _orbit_ranges(orbit, rtol: float = 1e-10) -> np.ndarray:
    """max - min of every section coordinate over one period of the orbit (1.0 if zero);
    the coordinates of the samples of the period as the section's chart reads them."""
    from fowalk.maps.returnmap import _run, section_start

    sec, p = orbit.section, orbit.params
    t0, y0 = section_start(orbit.z, p, sec)
    T = orbit.period_s
    r = _run(p, y0, sec.mode, t0, T, "reference", rtol, None, T / 400)
    z = np.array([sec.from_state(y, t) for t, y in zip(r.t, r.y, strict=True)])
    rng = np.ptp(z, axis=0)
    return np.where(rng > 1e-12, rng, 1.0)


def _reference_crossing(params, z: np.ndarray, section) -> dict:
    """The orbit's own crossing: one return of the map from ``z`` (reference engine,
    rtol 1e-11), its time, coordinates and mode parts."""
    from fowalk.maps.returnmap import crossing_index, final_mode, stride_map

    m = stride_map(z, params, section, engine="reference", rtol=1e-11, keep=True)
    if not m.ok:
        raise RuntimeError(f"the orbit does not return to its section: {m.message}")
    if section.stroboscopic:
        t1 = section.time(crossing_index(params) + 1)
        mode = final_mode(section.model, m.result)
    else:
        t1, mode = m.result.t1, m.result.mode1
    return {
        "kind": "section",
        "t": [float(t1)],
        "y": [[float(v) for v in m.z]],
        "contacts": [[int(c) for c in section.model.decode(mode)]],
    }


def _reference_stride_events(params, z: np.ndarray, section, period: float) -> dict | None:
    """The orbit's stride events (``model.stride_event`` of ``model.stride_leg``) during its
    second period from the section (reference engine, rtol 1e-11): their times, full states
    just after them, modes and mode parts; None if the orbit has none.

    Usually one; a gait whose stride leg bounces has more, and a section that returns at
    the second firing has two. The second period is used so that every entry of the state
    has been set by the dynamics (not by the section's lift); the window starts
    ``1e-6 T`` early so that an event section's own return, at ``t0 + T`` to the orbit's
    accuracy, is in it.
    """
    from fowalk.maps.returnmap import _run, mode_after, section_start

    model = section.model
    t0, y0 = section_start(z, params, section)
    r = _run(params, y0, section.mode, t0, 2.0 * period, "reference", 1e-11, None, period)
    lo, hi = t0 + period * (1.0 - 1e-6), t0 + period * (2.0 - 1e-6)
    evs = [e for e in r.events_of(model.stride_event, leg=model.stride_leg) if lo <= e.t < hi]
    if not r.ok or not evs:
        return None
    modes = [mode_after(model, e) for e in evs]
    return {
        "kind": "stride_event",
        "t": [float(e.t) for e in evs],
        "y": [[float(v) for v in e.y_after] for e in evs],
        "modes": [int(m) for m in modes],
        "contacts": [[int(c) for c in model.decode(m)] for m in modes],
    }


#: The per-cell variables of a basin file: ``name: (dtype, fill, attrs)``.
CELL_VARS = {
    # name: (dtype, fill, attrs)
    "done": (np.int8, 0, {"long_name": "cell finished (1) or not yet computed (0)"}),
    "outcome": (
        np.int8,
        -1,
        {
            "long_name": "cell class",
            "flag_values": np.arange(-1, 4, dtype=np.int8),
            "flag_meanings": "not_computed " + " ".join(CLASSES),
        },
    ),
    "failure": (
        np.int8,
        -1,
        {
            "long_name": "engine outcome of the walk",
            "flag_values": np.arange(-1, 5, dtype=np.int8),
            "flag_meanings": "not_computed ok fell nonphysical zeno solver_failure",
        },
    ),
    "speed": (
        np.float64,
        np.nan,
        {
            "long_name": "mean forward speed over the last period (sum dx / sum dt)",
            "units": "m/s",
        },
    ),
    "distance": (
        np.float64,
        np.nan,
        {
            "long_name": "max-norm distance of the last stride-event state (or section "
            "crossing) from the orbit's",
            "units": "section units (mixed; see section_units and tol)",
        },
    ),  # fmt: skip
    "period": (np.int8, 0, {"long_name": "period (returns) of another gait; 0 otherwise"}),
    "strides_done": (np.int16, 0, {"long_name": "stride events (or section crossings) reached"}),
}


@dataclass
class BasinSetup:
    """Everything a sweep needs, in plain data (what the file header holds)."""

    spec: BasinSpec
    params: Any  # as requested (feedback as in the preset)
    eff_params: Any  # as simulated (feedback frozen if fp is off)
    names: tuple[str, ...]
    units: tuple[str, ...]
    phase: float
    t0: float
    z_star: np.ndarray
    ranges: np.ndarray
    ref: dict
    orbit_info: dict
    axis_values: tuple[np.ndarray, ...]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    model: str = "walker"  # registry name or model file (model_ref)
    section: str = "strobe"
    section_options: dict = field(default_factory=dict)

    @property
    def ax_idx(self) -> tuple[int, ...]:
        """Indices of the swept coordinates in the section state."""
        return tuple(self.names.index(a) for a in self.spec.axes)

    def evaluator(self, threads: int = 1) -> BasinCells:
        """The picklable ``evaluate`` of :func:`fowalk.sweeps.grid.run_grid` for this sweep;
        ``threads``: threads walking the cells of each block."""
        spec = self.spec
        task = {
            "model": self.model,
            "params": self.eff_params.to_dict(),
            "section": self.section,
            "section_options": dict(self.section_options),
            "t0": self.t0,
            "strides": int(spec.strides),
            "engine": spec.engine,
            "rtol": spec.rtol,
            "max_step": spec.max_step,
            "tol": spec.tol,
            "ref": self.ref,
            "threads": int(threads),
        }
        grid = Grid(tuple(spec.axes), tuple(self.axis_values))
        return BasinCells(task, grid, np.array(self.z_star), self.ax_idx)

    def orbit_json(self) -> dict:
        """The orbit's data as stored in the file (``orbit_json`` attribute)."""
        return {
            "names": list(self.names),
            "units": list(self.units),
            "fixed_point": [float(v) for v in self.z_star],
            "range": [float(v) for v in self.ranges],
            "section_phase": self.phase if math.isfinite(self.phase) else None,
            "t0": self.t0,
            "model": self.model,
            "section": self.section,
            "section_options": self.section_options,
            "crossing_reference": self.ref,
            **self.orbit_info,
        }

    def dataset(self):
        """The basin dataset (``xarray.Dataset``) of the set-up and the cell arrays."""
        import xarray as xr

        from fowalk.sweeps.storage import FORMAT, versions

        axes = tuple(self.spec.axes)
        coords = {"section_coord": ("section_coord", np.array(self.names, dtype=object))}
        for a, i, v in zip(axes, self.ax_idx, self.axis_values, strict=True):
            coords[a] = (a, v, {"units": self.units[i], "long_name": f"{a}"})
            offset = {"units": self.units[i], "long_name": f"{a} - fixed point"}
            coords[f"{a}_offset"] = (a, v - self.z_star[i], offset)
        data = {name: (axes, self.arrays[name], dict(a)) for name, (_, _, a) in CELL_VARS.items()}
        data["orbit_z"] = (
            ("section_coord",),
            self.z_star,
            {"long_name": "fixed point on the section (units: section_units)"},
        )
        data["orbit_range"] = (
            ("section_coord",),
            self.ranges,
            {"long_name": "max - min over one period of the orbit (radius scale)"},
        )
        attrs = {
            "format": FORMAT,
            "title": "fowalk basin of attraction",
            "software_versions_json": json.dumps(versions()),
            "params_json": json.dumps(self.params.to_dict()),
            "effective_params_json": json.dumps(self.eff_params.to_dict()),
            "spec_json": json.dumps(self.spec.to_dict()),
            "orbit_json": json.dumps(self.orbit_json()),
            "section_units": " ".join(self.units),
            "fp_feedback": int(self.spec.fp),
            "strides": int(self.spec.strides),
            "engine": self.spec.engine,
            "classes": " ".join(CLASSES),
        }
        return xr.Dataset(data, coords=coords, attrs=attrs)


def _grid_axes(spec: BasinSpec, z_star, ranges, names) -> tuple[np.ndarray, ...]:
    """The values of every axis: ``spec.limits``, or the fixed point +- the span."""
    out = []
    for k, a in enumerate(spec.axes):
        i = names.index(a)
        n = spec.grid[k]
        if spec.limits is not None:
            lo, hi = spec.limits[k]
        else:
            h = DEFAULT_SPAN * float(ranges[i]) if spec.span is None else spec.span[k]
            lo, hi = z_star[i] - h, z_star[i] + h
        out.append(np.linspace(lo, hi, n))
    return tuple(out)


def prepare(spec: BasinSpec, params, orbit) -> BasinSetup:
    """The set-up of a new sweep around ``orbit`` (feedback frozen if ``spec.fp`` is off).

    Raises
    ------
    RuntimeError
        If the orbit did not converge (no gait to sweep around) or does not return.
    ParameterError
        ``fp`` off for a model without feedback, or axes that are not coordinates of the
        orbit's section.
    """
    from fowalk.maps.returnmap import crossing_index
    from fowalk.stability.orbits import NoFeedback, frozen_placement

    if not orbit.converged:
        raise RuntimeError(f"no periodic gait to sweep around: {orbit.message}")
    sec = orbit.section
    spec.validate(sec.names)
    info = {"speed_mps": float(orbit.speed_mps), "residual": float(orbit.residual)}
    if spec.fp:
        eff = orbit.params
    else:
        try:
            eff, finfo = frozen_placement(orbit)
        except NoFeedback as exc:
            raise ParameterError(f"fp = off is not valid: {exc}") from None
        for k_in, k_out in (
            ("frozen_dx_m", "frozen_dx_m"),
            ("asymmetry_m", "placement_asymmetry_m"),
        ):
            if k_in in finfo:
                info[k_out] = finfo[k_in]
    t0 = sec.time(crossing_index(eff), orbit.z)
    ranges = _orbit_ranges(orbit)
    # the cells are compared at the model's stride event where it has a section there
    # (basin_cells.StrideChart), else at the sweep section's crossings
    ref = None
    if StrideChart(sec.model, eff, sec).available:
        ref = _reference_stride_events(eff, orbit.z, sec, float(orbit.period_s))
    if ref is None:
        ref = _reference_crossing(eff, orbit.z, sec)
    ax = _grid_axes(spec, orbit.z, ranges, sec.names)
    options = {k: (int(v) if isinstance(v, int | np.integer) else v)
               for k, v in getattr(sec, "options", {}).items()}  # fmt: skip
    return BasinSetup(spec, params, eff, sec.names, sec.units, sec.phase, t0,
                      np.array(orbit.z), ranges, ref, info, ax, model=model_ref(sec.model),
                      section=sec.name, section_options=options)  # fmt: skip


def from_file(ds, spec: BasinSpec, params) -> BasinSetup:
    """The set-up (and the cell arrays so far) stored in basin dataset ``ds``.

    Raises
    ------
    BasinFileError
        If a cell variable does not have the grid's shape.
    """
    o = json.loads(ds.attrs["orbit_json"])
    eff = type(params)(**json.loads(ds.attrs["effective_params_json"]))
    keys = ("speed_mps", "residual", "frozen_dx_m", "placement_asymmetry_m")
    phase = o["section_phase"]
    sw = BasinSetup(
        spec, params, eff, tuple(o["names"]), tuple(o["units"]),
        math.nan if phase is None else float(phase), float(o["t0"]),
        np.array(o["fixed_point"]), np.array(o["range"]), o["crossing_reference"],
        {k: o[k] for k in keys if k in o},
        tuple(np.asarray(ds[a].values) for a in spec.axes),
        model=o["model"], section=o["section"], section_options=o.get("section_options", {}),
    )  # fmt: skip
    shape = tuple(spec.grid)
    for name in CELL_VARS:
        arr = np.asarray(ds[name].values)
        if arr.shape != shape:
            from fowalk.sweeps.storage import BasinFileError

            raise BasinFileError(f"variable {name!r} has shape {arr.shape}; expected {shape}")
        sw.arrays[name] = arr.astype(CELL_VARS[name][0]).copy()
    return sw
