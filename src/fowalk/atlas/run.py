"""The claim atlas driver: every stage of the atlas in one run, and its summary.

:func:`run_atlas` composes the atlas's parts and computes nothing of its own:

1. the one-parameter branches (:func:`fowalk.atlas.branches.reading_branches`): one per
   reading blend and per open parameter, from the preset's gait;
2. the two-parameter maps (:func:`fowalk.atlas.maps.run_map`);
3. the global search over the open parameters, per combination of readings
   (:func:`fowalk.atlas.search.search_all`, on request);
4. the switch-off check (:func:`fowalk.atlas.switchoff.switch_off_check`, paper Fig. 11)
   at the frozen-stable points found, admissible ones first, in parallel;
5. the sensitivities of the frozen map's dominant multiplier
   (:func:`fowalk.atlas.sensitivity.sensitivities`) at the preset's gait and at the best
   admissible gait found.

Each stage that fails is an outcome in the summary (its status and message), never an
exception: the other stages still run. The figures are drawn by the layers above
(:func:`fowalk.report.atlas_figures`): the atlas sits below the drawing layer.

A *point* of the atlas is one gait (one orbit, from a branch, a map cell or the search)
together with one frozen-placement reading (``fp_frozen_reading``): the readings of how
the placement is frozen share the orbit and differ only in the frozen map, so every
gait gives one point per reading.
"""

from __future__ import annotations

import dataclasses
import math
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fowalk.atlas.admissible import CRITERIA
from fowalk.atlas.maps import MAPS, STATUSES, MapFileError, run_map
from fowalk.atlas.point import FROZEN_READINGS
from fowalk.atlas.search import FULL_BUDGET, QUICK_BUDGET
from fowalk.model.params import ParameterError
from fowalk.util import atomic_write_bytes, dumps, get_logger, progress

__all__ = [
    "FROZEN_READINGS",
    "QUANTILES",
    "AtlasRecord",
    "AtlasSettings",
    "run_atlas",
    "summarize",
]

_LOG = get_logger(__name__)

#: Quantiles of the frozen max|λ| reported in the summary's ``distribution``.
QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)
#: Stage names, in the order they run.
STAGES = ("branches", "maps", "search", "switch_off", "sensitivities")


@dataclass(frozen=True)
class AtlasSettings:
    """What an atlas run computes: presets, branches, maps, search budget, horizons.

    Use :meth:`quick` (the CI / notebook setting) or :meth:`full`, and
    :func:`dataclasses.replace` for anything else.

    Attributes
    ----------
    name : str
        A label (``"quick"``, ``"full"``, ``"report"``, ...).
    presets : tuple of str
        The presets whose gait the branches and the sensitivities start from.
    map_presets : tuple of str
        The presets whose gait the maps and the search start from (a subset of
        ``presets``: each map and search costs many times a branch).
    branch_readings : tuple of str or None
        Readings (``Reading.name``) whose blend gets a branch; ``None``: every reading with
        a blend.
    branch_parameters : tuple of str or None
        Open parameters (``OpenParameter.field``) that get a branch (both directions to
        their bounds); ``None``: all of them, ``()``: none.
    branch_max_points : int
        Largest number of points of each branch.
    branch_frozen_readings : tuple of str
        The frozen-placement readings whose frozen map every branch point also evaluates
        (its own, the preset's, always); ``()``: the own one only.
    maps : tuple of str
        Names in :data:`fowalk.atlas.maps.MAPS`.
    map_n : tuple of int
        Cells per map axis ``(nx, ny)``.
    search_popsize, search_maxiter : int
        Population size factor and generations of the differential evolution.
    search_max_evaluations : int or None
        Budget of the differential evolution per combination of readings
        (:data:`fowalk.atlas.search.FULL_BUDGET`; quick:
        :data:`~fowalk.atlas.search.QUICK_BUDGET`).
    sensitivity_fields : tuple of str or None
        Fields of the sensitivities; ``None``: every open parameter, ``()``: none.
    switch_before_s, switch_after_s : float
        Seconds walked with feedback before the switch, and after it (s).
    max_switch_checks : int
        Most switch-off checks in one run (admissible points first). Points left
        unchecked are counted in the summary; the verdict says when they could change it.
    speed_mps : float
        The mean speed held (m/s).
    free : str
        The field moved to hold it.
    engine : str
        Simulation engine.
    """

    name: str = "full"
    presets: tuple[str, ...] = ("case1", "case2", "case3")
    map_presets: tuple[str, ...] = ("case2",)
    branch_readings: tuple[str, ...] | None = None
    branch_parameters: tuple[str, ...] | None = None
    branch_max_points: int = 60
    branch_frozen_readings: tuple[str, ...] = FROZEN_READINGS
    maps: tuple[str, ...] = ("pushoff", "foot", "ankle_blend", "timing")
    map_n: tuple[int, int] = (64, 64)
    search_popsize: int = FULL_BUDGET["popsize"]
    search_maxiter: int = FULL_BUDGET["maxiter"]
    search_max_evaluations: int | None = FULL_BUDGET["max_evaluations"]
    sensitivity_fields: tuple[str, ...] | None = None
    switch_before_s: float = 30.0
    switch_after_s: float = 60.0
    max_switch_checks: int = 64
    speed_mps: float = 1.2
    free: str = "fp_offset_m"
    engine: str = "fast"

    @classmethod
    def full(cls) -> AtlasSettings:
        """The complete atlas: every branch, four 64 x 64 maps, the paper's horizons."""
        return cls()

    @classmethod
    def quick(cls) -> AtlasSettings:
        """A coarse atlas for CI and the notebook: the blends' branches only, one 4 x 4
        map, short switch-off horizons, four checks and a small search budget."""
        return cls(
            name="quick",
            presets=("case2",),
            branch_parameters=(),
            branch_max_points=40,
            maps=("pushoff",),
            map_n=(4, 4),
            search_popsize=QUICK_BUDGET["popsize"],
            search_maxiter=QUICK_BUDGET["maxiter"],
            search_max_evaluations=QUICK_BUDGET["max_evaluations"],
            sensitivity_fields=("foot_length_m", "pushoff_angle_deg", "ka_ss_Nmprad"),
            switch_before_s=8.0,
            switch_after_s=12.0,
            max_switch_checks=4,
        )

    def to_dict(self) -> dict:
        """The settings as plain JSON values."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class AtlasRecord:
    """One point of the atlas: a gait and a frozen-placement reading.

    Attributes
    ----------
    source : str
        Where it was found: ``"branch:FIELD"``, ``"map:NAME"`` or ``"search:COMBINATION"``.
    preset : str
    settings : tuple of (str, object)
        Fields that differ from the preset (the free field's value included), sorted.
    reading : str
        The frozen-placement reading (``fp_frozen_reading``) of ``frozen_max_modulus``.
    frozen_max_modulus : float
        Largest multiplier modulus of the map with foot placement frozen.
    admissible : bool or None
        Whether the gait passes every admissibility criterion (None: not known).
    max_modulus : float
        Largest multiplier modulus with feedback (NaN: not known).
    point : AtlasPoint, optional
        The evaluated gait, when the stage keeps it (branches, search): it seeds the
        switch-off check's gait; a map cell's gait is reached again from the preset.
    failed : tuple of str
        The admissibility criteria the gait fails.
    """

    source: str
    preset: str
    settings: tuple[tuple[str, object], ...]
    reading: str
    frozen_max_modulus: float
    admissible: bool | None
    max_modulus: float = math.nan
    point: Any = field(default=None, compare=False, repr=False)
    failed: tuple[str, ...] = ()

    @property
    def frozen_stable(self) -> bool:
        """max|λ| < 1 with the placement frozen."""
        return bool(self.frozen_max_modulus < 1.0)

    def set_pairs(self) -> list[str]:
        """The point as ``--set FIELD=VALUE`` pairs (the reading's field included)."""
        pairs = dict(self.settings)
        pairs["fp_frozen_reading"] = self.reading
        return [f"{k}={_value_text(v)}" for k, v in sorted(pairs.items())]

    def params(self) -> Any:
        """The full parameter set of the point."""
        from fowalk.model.params import with_overrides
        from fowalk.model.registry import preset

        values = {**dict(self.settings), "fp_frozen_reading": self.reading}
        if self.reading != "com" and "fp_frozen_blend" in values:
            # the blend moves the com target only (as evaluate_point evaluates the others)
            values["fp_frozen_blend"] = 0.0
        return with_overrides(preset(self.preset), values)

    def to_dict(self) -> dict:
        """The record as JSON values."""
        return {
            "source": self.source,
            "preset": self.preset,
            "set": self.set_pairs(),
            "reading": self.reading,
            "frozen_max_modulus": _finite(self.frozen_max_modulus),
            "max_modulus": _finite(self.max_modulus),
            "admissible": self.admissible,
            "failed": list(self.failed),
            "frozen_stable": self.frozen_stable,
        }


def _value_text(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _finite(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


# --- stage outcomes ---------------------------------------------------------------------
def _stage(name: str, fn: Callable[[], dict], log: bool, refuse: tuple = ()) -> dict:
    """Run one stage; its failure is an outcome (status ``failed``, the message), the
    traceback goes to the debug log. Exceptions of the types ``refuse`` (bad input found
    only now, e.g. a map file of other settings) propagate."""
    t = time.perf_counter()
    _say(f"{name}", log)
    try:
        res = fn()
    except refuse:
        raise
    except Exception as exc:  # a stage's failure is an outcome of the atlas, not a crash
        _LOG.debug("atlas stage %s failed:\n%s", name, traceback.format_exc())
        res = {"status": "failed", "message": f"{type(exc).__name__}: {exc}"}
    res.setdefault("status", "ok")
    res.setdefault("message", "")
    res["elapsed_s"] = time.perf_counter() - t
    return res


def _say(msg: str, enabled: bool) -> None:
    import logging

    _LOG.log(logging.INFO if enabled else logging.DEBUG, "atlas: %s", msg)


def _skipped(why: str) -> dict:
    return {"status": "skipped", "message": why}


# --- the records of each stage ----------------------------------------------------------
def _point_records(point: Any, source: str, readings: Sequence[str]) -> list[AtlasRecord]:
    """The records of one AtlasPoint (one per frozen reading it was evaluated under)."""
    if not point.ok:
        return []
    settings = tuple(sorted((k, v) for k, v in point.settings if k != "fp_frozen_reading"))
    if point.free and not any(k == point.free for k, _ in settings):
        settings = tuple(sorted((*settings, (point.free, float(point.free_value)))))
    adm = None if point.admissibility is None else point.admissible
    out = []
    for r in readings:
        m = point.frozen_multipliers.get(r)
        if m is None or len(m) == 0:
            continue
        out.append(AtlasRecord(source, point.preset, settings, r, float(np.max(np.abs(m))),
                               None if adm is None else bool(adm),
                               float(point.max_modulus), point,
                               () if point.admissibility is None
                               else tuple(point.admissibility.failed)))  # fmt: skip
    return out


def _map_records(ds: Any, name: str, preset_name: str, free: str) -> list[AtlasRecord]:
    """The records of a map's cells that hold a gait (one per cell and frozen reading)."""
    fx, fy = ds.attrs["x_field"], ds.attrs["y_field"]
    ok = ds["status"].transpose(fy, fx).values == STATUSES.index("ok")
    fm = ds["frozen_max_modulus"].transpose(fy, fx, "frozen_reading").values
    adm = ds["admissible"].transpose(fy, fx).values
    mm = ds["max_modulus"].transpose(fy, fx).values
    fv = ds["free_value"].transpose(fy, fx).values
    xs, ys = ds[fx].values, ds[fy].values
    readings = [str(r) for r in ds["frozen_reading"].values]
    crit = {c: ds[f"ok_{c}"].transpose(fy, fx).values for c in CRITERIA if f"ok_{c}" in ds}
    out = []
    for j, i in zip(*np.nonzero(ok), strict=True):
        settings = tuple(sorted(((fx, float(xs[i])), (fy, float(ys[j])), (free, float(fv[j, i])))))
        a = None if adm[j, i] < 0 else bool(adm[j, i])
        failed = tuple(c for c, v in crit.items() if v[j, i] == 0)
        for k, r in enumerate(readings):
            if math.isfinite(fm[j, i, k]):
                out.append(AtlasRecord(f"map:{name}", preset_name, settings, r,
                                       float(fm[j, i, k]), a, float(mm[j, i]), None,
                                       failed))  # fmt: skip
    return out


# --- the summary ------------------------------------------------------------------------
def _quantiles(values: Iterable[float]) -> dict | None:
    v = np.array([x for x in values if math.isfinite(x)], float)
    if v.size == 0:
        return None
    q = np.quantile(v, QUANTILES)
    return {"count": int(v.size), **{f"q{round(100 * p):02d}": float(x) for p, x in
                                     zip(QUANTILES, q, strict=True)}}  # fmt: skip


def _distribution(records: Sequence[AtlasRecord]) -> dict:
    """Quantiles of the frozen max|λ| over all points and over the admissible ones,
    overall and per frozen reading."""
    out: dict[str, Any] = {}
    for reading in (None, *sorted({r.reading for r in records})):
        sel = [r for r in records if reading is None or r.reading == reading]
        out[reading or "all_readings"] = {
            "all": _quantiles(r.frozen_max_modulus for r in sel),
            "admissible": _quantiles(r.frozen_max_modulus for r in sel if r.admissible),
        }
    return out


def _region(records: Sequence[AtlasRecord]) -> list[dict]:
    """Where the admissible frozen-stable points are: per source and reading, their count
    and the range of every field they set."""
    groups: dict[tuple[str, str], list[AtlasRecord]] = {}
    for r in records:
        if r.admissible and r.frozen_stable:
            groups.setdefault((r.source, r.reading), []).append(r)
    out = []
    for (source, reading), rs in sorted(groups.items()):
        ranges: dict[str, list] = {}
        for r in rs:
            for k, v in r.settings:
                if isinstance(v, int | float) and not isinstance(v, bool):
                    lo, hi = ranges.get(k, (v, v))
                    ranges[k] = [min(lo, v), max(hi, v)]
        out.append({"source": source, "reading": reading, "points": len(rs),
                    "ranges": ranges,
                    "min_frozen_max_modulus": min(r.frozen_max_modulus for r in rs)})  # fmt: skip
    return out


def summarize(
    records: Sequence[AtlasRecord], checks: Mapping[int, Mapping[str, Any]] | None = None
) -> dict:
    """The verdict over ``records``: counts, the best admissible point, the distribution.

    Parameters
    ----------
    records : sequence of AtlasRecord
        Every point of the atlas.
    checks : mapping, optional
        Index into ``records`` -> the switch-off check's dict (``passed``: bool or None,
        ``status``, ``message``) for the points that were checked.

    Returns
    -------
    dict
        ``points``, ``gaits`` (distinct orbits), ``admissible_points``,
        ``frozen_stable_points``, ``admissible_frozen_stable_points``,
        ``switch_off_checked_points``, ``switch_off_passed_points``,
        ``unchecked_admissible_frozen_stable_points``, ``claim_holds``
        (True iff some admissible frozen-stable point passes the switch-off check; None
        when none passed but some admissible frozen-stable points were not checked),
        ``claim_message``, ``min_frozen_max_modulus`` (over admissible points, None if
        there are none), ``argmin`` (its ``--set`` pairs), ``argmin_point``,
        ``failed_criteria`` (criterion -> number of gaits failing it), ``region``,
        ``distribution``.
    """
    checks = dict(checks or {})
    adm = [i for i, r in enumerate(records) if r.admissible]
    stable = [i for i, r in enumerate(records) if r.frozen_stable]
    both = [i for i in adm if records[i].frozen_stable]
    passed = [i for i, c in checks.items() if c.get("passed")]
    passed_adm = [i for i in passed if records[i].admissible]
    unchecked = [i for i in both if i not in checks]
    if passed_adm:
        holds, why = True, (f"{len(passed_adm)} admissible frozen-stable point(s) pass the "
                            "switch-off check")  # fmt: skip
    elif unchecked:
        holds, why = None, (f"undecided: none of the checked points passes the switch-off "
                            f"check, {len(unchecked)} admissible frozen-stable point(s) were "
                            "not checked (max_switch_checks)")  # fmt: skip
    elif both:
        holds, why = False, (f"{len(both)} admissible frozen-stable point(s), none passes the "
                             "switch-off check")  # fmt: skip
    else:
        holds, why = False, (f"no admissible point is frozen-stable ({len(adm)} admissible, "
                             f"{len(stable)} frozen-stable of {len(records)} points)")  # fmt: skip
    best = min(adm, key=lambda i: records[i].frozen_max_modulus, default=None)
    gaits = {(r.source, r.preset, r.settings): r for r in records}
    failing = {c: sum(c in r.failed for r in gaits.values()) for c in CRITERIA}
    return {
        "points": len(records),
        "gaits": len(gaits),
        "admissible_points": len(adm),
        "frozen_stable_points": len(stable),
        "admissible_frozen_stable_points": len(both),
        "switch_off_checked_points": len(checks),
        "switch_off_passed_points": len(passed),
        "unchecked_admissible_frozen_stable_points": len(unchecked),
        "claim_holds": holds,
        "claim_message": why,
        "min_frozen_max_modulus": None if best is None else records[best].frozen_max_modulus,
        "argmin": None if best is None else records[best].set_pairs(),
        "argmin_point": None if best is None else records[best].to_dict(),
        "failed_criteria": {c: n for c, n in failing.items() if n},
        "region": _region(records),
        "distribution": _distribution(records),
    }


def switch_off_candidates(records: Sequence[AtlasRecord], limit: int) -> tuple[list[int], int]:
    """Indices of the frozen-stable points to check, at most ``limit``; returns
    ``(indices, left_out)``.

    Admissible points first. Within each of the two, the points are grouped by where they
    were found and their frozen reading (neighbouring points of one branch are nearly the
    same gait), each group in increasing frozen max|λ|, and the groups are taken in turn:
    the first point of every group, then the second, ... so that a small ``limit`` checks
    every region found rather than one region many times.
    """
    order: list[int] = []
    for adm in (True, False):
        groups: dict[tuple[str, str], list[int]] = {}
        for i, r in enumerate(records):
            if r.frozen_stable and bool(r.admissible) is adm:
                groups.setdefault((r.source, r.reading), []).append(i)
        lists = sorted((sorted(g, key=lambda i: records[i].frozen_max_modulus)
                        for g in groups.values()),
                       key=lambda g: records[g[0]].frozen_max_modulus)  # fmt: skip
        for k in range(max(map(len, lists), default=0)):
            order += [g[k] for g in lists if k < len(g)]
    return order[:limit], max(0, len(order) - limit)


# --- the stages -------------------------------------------------------------------------
@dataclass
class _Run:
    """The state of one run: its settings, the records found so far and the options."""

    settings: AtlasSettings
    out: Path
    backend: str
    scheduler: str | None
    readings: tuple[str, ...] | None
    maps: tuple[str, ...]
    log: bool
    records: list[AtlasRecord] = field(default_factory=list)


def _reading_blends(preset_name: str, names: Sequence[str] | None) -> list[str]:
    """The blend fields of the preset's readings (all, or of the readings ``names``)."""
    return [
        r.blend for r in _readings(preset_name) if r.blend and (names is None or r.name in names)
    ]


def _readings(preset_name: str) -> tuple:
    from fowalk.model.registry import model_of, preset

    return tuple(getattr(model_of(preset(preset_name)).module, "READINGS", ()))


def _open_parameters(preset_name: str) -> tuple:
    from fowalk.model.registry import model_of, preset

    return tuple(getattr(model_of(preset(preset_name)).module, "OPEN_PARAMETERS", ()))


def _branches(run: _Run, preset_name: str) -> dict:
    from fowalk.continuation.storage import write_branch
    from fowalk.model.registry import preset

    s = run.settings
    names = run.readings if run.readings is not None else s.branch_readings
    targets = _reading_blends(preset_name, names)
    opens = [o.field for o in _open_parameters(preset_name)]
    targets += opens if s.branch_parameters is None else [f for f in s.branch_parameters
                                                          if f in opens]  # fmt: skip
    if not targets:
        return _skipped(f"preset {preset_name!r} has no readings or open parameters to branch in")
    from fowalk.atlas.branches import reading_branches

    found = reading_branches(preset_name, targets=targets, speed=s.speed_mps, free=s.free,
                             max_points=s.branch_max_points, engine=s.engine,
                             frozen_readings=s.branch_frozen_readings)  # fmt: skip
    out = []
    for k, ab in enumerate(found):
        d = ab.to_dict()
        label = f"{ab.field}->{ab.p_to:g}"
        d["label"] = label
        path = run.out / f"branch_{preset_name}_{k:02d}_{_slug(label)}.nc"
        if ab.branch.points:
            try:
                write_branch(path, ab.branch, preset(preset_name), settings={"target": label})
                d["file"] = path.name
            except Exception as exc:  # a branch that cannot be stored is still reported
                d["file_message"] = f"{type(exc).__name__}: {exc}"
        out.append(d)
        for q in ab.points:
            run.records += _point_records(q, f"branch:{label}", FROZEN_READINGS)
    return {"targets": targets, "branches": out}


def _slug(v: object) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in str(v))


def _maps(run: _Run, preset_name: str) -> dict:
    if not run.maps:
        return _skipped("no maps requested")
    res = {}
    for name in run.maps:
        if name not in MAPS:
            res[name] = {
                "status": "failed",
                "message": f"unknown map {name!r}; valid: {', '.join(MAPS)}",
            }
            continue
        path = run.out / f"map_{preset_name}_{name}.nc"

        def one(name=name, path=path) -> dict:
            ds = run_map(preset_name, name, n=run.settings.map_n, out=path, backend=run.backend,
                         scheduler=run.scheduler, speed=run.settings.speed_mps,
                         free=run.settings.free, engine=run.settings.engine,
                         progress_bar=None if run.log else False)  # fmt: skip
            recs = _map_records(ds, name, preset_name, run.settings.free)
            run.records.extend(recs)
            return {"file": path.name, "cells": int(np.prod(run.settings.map_n)),
                    "gait_cells": len({r.settings for r in recs}),
                    "summary": summarize(recs)}  # fmt: skip

        res[name] = _stage(f"map {name} ({preset_name})", one, run.log, (MapFileError,))
    return {"maps": res}


def _search(run: _Run, preset_name: str) -> dict:
    from fowalk.atlas.search import search_all

    s = run.settings
    kw: dict[str, Any] = {}
    if run.readings is not None:
        from fowalk.model.walker_readings import combinations

        chosen = tuple(r for r in _readings(preset_name) if r.name in run.readings)
        kw["combinations"] = combinations(chosen, orbit_changing_only=True)
    results = search_all(preset_name, popsize=s.search_popsize, maxiter=s.search_maxiter,
                         max_evaluations=s.search_max_evaluations, speed=s.speed_mps,
                         free=s.free, engine=s.engine, backend=run.backend,
                         scheduler=run.scheduler, **kw)  # fmt: skip
    if isinstance(results, Mapping):
        results = list(results.values())
    out = []
    for res in results:
        d = res.to_dict()
        out.append(d)
        label = ",".join(f"{k}={v}" for k, v in sorted(dict(res.combination).items())) or "default"
        for q in _search_points(res):
            run.records += _point_records(q, f"search:{label}", FROZEN_READINGS)
    return {"results": out}


def _search_points(res: Any) -> list:
    """The AtlasPoints a search result keeps (every evaluated point if it keeps them,
    else its best)."""
    pts = list(getattr(res, "points", None) or ())
    if not pts and getattr(res, "best", None) is not None:
        pts = [res.best]
    return pts


class _SwitchOff:
    """The switch-off check of a block of points (picklable: runs in a worker).

    Each point's gait is reached again under its own frozen reading
    (:func:`~fowalk.atlas.point.evaluate_point`, seeded by the stage's gait where there is
    one, else by the homotopy from the preset): the check runs from that orbit, so a gait
    unstable with feedback is checked too.
    """

    def __init__(self, records: Sequence[AtlasRecord], settings: AtlasSettings):
        self.records, self.settings = list(records), settings

    def __call__(self, cells: np.ndarray) -> dict[str, np.ndarray]:
        from fowalk.atlas.point import evaluate_point
        from fowalk.atlas.switchoff import switch_off_check

        s = self.settings
        out = np.empty(len(cells), dtype=object)
        for k, i in enumerate(cells):
            rec = self.records[int(i)]
            try:
                pt = evaluate_point(rec.params(), preset=rec.preset, seed=rec.point,
                                    free=s.free, speed=s.speed_mps, engine=s.engine)  # fmt: skip
                chk = switch_off_check(pt, after_s=s.switch_after_s, before_s=s.switch_before_s,
                                       engine=s.engine)  # fmt: skip
                out[k] = chk.to_dict()
            except Exception as exc:  # one point's failure is its outcome
                out[k] = {"passed": None, "status": "failed",
                          "message": f"{type(exc).__name__}: {exc}"}  # fmt: skip
        return {"check": out}


def _switch_off(run: _Run, checks: dict[int, dict]) -> dict:
    from fowalk.sweeps.grid import execute

    s = run.settings
    idx, left = switch_off_candidates(run.records, s.max_switch_checks)
    if not idx:
        return _skipped("no frozen-stable point to check")
    evaluate = _SwitchOff([run.records[i] for i in idx], s)
    cells = np.arange(len(idx))
    with progress(total=len(idx), desc="switch-off", unit="pt",
                  enabled=None if run.log else False) as bar:  # fmt: skip
        for block, values in execute(evaluate, [cells[k : k + 1] for k in cells],
                                     backend=run.backend, scheduler=run.scheduler):  # fmt: skip
            for k, c in zip(block, values["check"], strict=True):
                checks[idx[int(k)]] = dict(c)
            bar.update(len(block))
    rows = [{**run.records[i].to_dict(), "check": checks[i]} for i in idx]
    return {"checked": len(idx), "left_out": left, "points": rows}


def _sensitivities(run: _Run, preset_name: str, best: AtlasRecord | None) -> dict:
    from fowalk.atlas.sensitivity import sensitivities
    from fowalk.model.registry import preset

    s = run.settings
    base = preset(preset_name)
    fields = s.sensitivity_fields
    if fields is None:
        fields = tuple(o.field for o in _open_parameters(preset_name))
    fields = tuple(f for f in fields if hasattr(base, f))
    if not fields:
        return _skipped(f"preset {preset_name!r} has none of the fields to differentiate in")
    at: dict[str, Callable[[], Any]] = {"preset": lambda: base}
    if best is not None:  # its gait under its own frozen reading, seeded as the check's

        def best_point():
            from fowalk.atlas.point import evaluate_point

            pt = evaluate_point(best.params(), preset=best.preset, seed=best.point,
                                free=s.free, speed=s.speed_mps, engine=s.engine)  # fmt: skip
            if not pt.ok:
                raise RuntimeError(f"the best admissible gait was not reached again: {pt.message}")
            return pt

        at["best_admissible"] = best_point
    res = {}
    for label, get in at.items():

        def one(get=get) -> dict:
            sens = sensitivities(get(), fields=tuple(fields), speed=s.speed_mps, free=s.free,
                                 engine=s.engine)  # fmt: skip
            return {"sensitivities": [x.to_dict() for x in sens]}

        res[label] = _stage(f"sensitivities at {label}", one, run.log)
    return {"at": res}


def run_atlas(
    settings: AtlasSettings,
    *,
    readings: Sequence[str] | None = None,
    maps: Sequence[str] | None = None,
    search: bool = False,
    out: str | Path = "atlas/",
    backend: str = "loky",
    scheduler: str | None = None,
    progress: bool = False,
) -> dict:
    """Run the atlas into ``out``; returns the summary (also ``out/summary.json``).

    Parameters
    ----------
    settings : AtlasSettings
        What to compute (:meth:`AtlasSettings.quick`, :meth:`AtlasSettings.full`).
    readings : sequence of str, optional
        Restrict the readings' branches and the search's combinations to these readings
        (``Reading.name``); default: ``settings.branch_readings`` for the branches, every
        reading for the search.
    maps : sequence of str, optional
        Map names (default ``settings.maps``; ``()``: no maps).
    search : bool
        Also run the global search (its budget from ``settings``).
    out : path
        Output folder (created): the branch and map files (NetCDF) and ``summary.json``.
    backend : {"loky", "dask", "serial"}
        Executor of the maps, the search and the switch-off checks.
    scheduler : str, optional
        Address of a dask scheduler (``backend="dask"``).
    progress : bool
        Stage messages on the ``fowalk`` logger at INFO (else DEBUG) and progress bars on
        a terminal.

    Returns
    -------
    dict
        :func:`summarize`'s keys, plus ``branches``, ``maps``, ``search``,
        ``switch_off``, ``sensitivities`` (each stage's outcome: ``status`` ``ok`` |
        ``failed`` | ``skipped``, ``message``, ``elapsed_s`` and its results),
        ``settings``, ``records`` (every point), ``elapsed_s``.

    Raises
    ------
    ParameterError
        An unknown preset, reading or map, or a bad backend (checked before anything is
        computed).
    """
    from fowalk.sweeps.grid import BACKENDS

    tic = time.perf_counter()
    check_request(settings, readings=readings, maps=maps)
    if backend not in BACKENDS:
        raise ParameterError(f"backend = {backend!r} is not valid; valid: {', '.join(BACKENDS)}")
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    run = _Run(settings, outp, backend, scheduler, None if readings is None else tuple(readings),
               tuple(settings.maps if maps is None else maps), progress)  # fmt: skip
    stages: dict[str, Any] = {k: {} for k in STAGES}
    for name in settings.presets:
        # the maps first: a map file of other settings is refused before the long stages
        mapped = name in settings.map_presets
        stages["maps"][name] = (
            _stage(f"maps of {name}", lambda n=name: _maps(run, n), progress, (MapFileError,))
            if mapped else _skipped("maps only from map_presets")
        )  # fmt: skip
        stages["branches"][name] = _stage(
            f"branches of {name}", lambda n=name: _branches(run, n), progress
        )
        stages["search"][name] = (
            _stage(f"search from {name}", lambda n=name: _search(run, n), progress)
            if search and mapped else _skipped("not requested (--search)" if not search
                                               else "search only from map_presets")
        )  # fmt: skip
    checks: dict[int, dict] = {}
    stages["switch_off"] = _stage("switch-off checks", lambda: _switch_off(run, checks), progress)
    verdict = summarize(run.records, checks)
    best = None
    if verdict["argmin_point"] is not None:
        best = min((r for r in run.records if r.admissible), key=lambda r: r.frozen_max_modulus)
    for name in settings.presets:
        b = best if best is not None and best.preset == name else None
        stages["sensitivities"][name] = _stage(
            f"sensitivities ({name})", lambda n=name, b=b: _sensitivities(run, n, b), progress
        )
    summary = {
        **verdict,
        **stages,
        "settings": {
            **settings.to_dict(),
            "readings": run.readings,
            "maps": list(run.maps),
            "search": search,
            "backend": backend,
        },  # fmt: skip
        "records": [r.to_dict() for r in run.records],
        "out": str(outp),
        "elapsed_s": time.perf_counter() - tic,
    }
    atomic_write_bytes(outp / "summary.json", dumps(summary, indent=1).encode())
    return summary


def check_request(
    settings: AtlasSettings,
    *,
    readings: Sequence[str] | None = None,
    maps: Sequence[str] | None = None,
) -> None:
    """Refuse an unknown preset, reading or map, or bad map sizes and budgets
    (:class:`~fowalk.model.params.ParameterError` naming the field, the value and the
    valid values), before anything is computed."""
    from fowalk.model.registry import preset

    for p in settings.presets:
        preset(p)  # an unknown preset: ParameterError naming the valid ones
    for p in settings.map_presets:
        if p not in settings.presets:
            raise ParameterError(f"map_presets: preset {p!r} is not valid; valid: one of "
                                 f"presets ({', '.join(settings.presets)})")  # fmt: skip
    valid = sorted({r.name for p in settings.presets for r in _readings(p)})
    for name, given in (("readings", readings), ("branch_readings", settings.branch_readings)):
        for r in given or ():
            if r not in valid:
                known = ", ".join(valid) or "none (this model has no readings)"
                raise ParameterError(f"{name}: reading {r!r} is not valid; valid: {known}")
    names = settings.maps if maps is None else maps
    if names:
        for m in names:
            if m not in MAPS:
                raise ParameterError(f"maps: map {m!r} is not valid; valid: {', '.join(MAPS)}")
    if len(settings.map_n) != 2:
        raise ParameterError(f"map_n = {settings.map_n!r} is not valid; valid: (nx, ny)")
    counts = {
        "map_n": (min(settings.map_n), 2),
        "max_switch_checks": (settings.max_switch_checks, 0),
    }
    for name in ("branch_max_points", "search_popsize"):
        counts[name] = (getattr(settings, name), 1)
    counts["search_maxiter"] = (settings.search_maxiter, 0)  # 0: the initial population only
    for name, (v, lo) in counts.items():
        if not (isinstance(v, int | np.integer) and v >= lo):
            raise ParameterError(f"{name} = {v!r} is not valid; valid: an integer >= {lo}")
    for name, v in (("switch_before_s", settings.switch_before_s),
                    ("switch_after_s", settings.switch_after_s)):  # fmt: skip
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(f"{name} = {v!r} is not valid; valid range (0, inf) s")
