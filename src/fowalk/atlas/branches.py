"""One-parameter branches of the atlas: the 1.2 m/s gait followed along each reading's
blend and each open parameter.

:func:`reading_branches` continues the preset's gait at an imposed mean speed (the field
``free`` holds it) in one parameter at a time, with both multiplier sets at every point
(``fp="both"``, :func:`fowalk.continuation.gaits.prepare_gait` and
:func:`~fowalk.continuation.arclength.continue_branch`, the two halves of
:func:`~fowalk.continuation.gaits.continue_gait`): every blend of
:data:`~fowalk.model.walker_readings.READINGS` from its value (0 by default) towards 1,
every :data:`~fowalk.model.walker_readings.OPEN_PARAMETERS` field from its value to each
of its bounds. Every branch point becomes an :class:`~fowalk.atlas.point.AtlasPoint`
(admissibility from the point's own monitors, :func:`~fowalk.atlas.admissible.admissibility`;
the frozen multipliers of the gait's own ``fp_frozen_reading``; the section the point's
unknowns live on, which changes where the continuation moves its section away from an
event), so a branch point can seed :func:`~fowalk.atlas.point.evaluate_point` or start
:func:`~fowalk.atlas.switchoff.switch_off_check`. The ``frozen_boundary`` special points
are where the frozen map's largest multiplier crosses the unit circle.

The verdict along a branch counts points: the fraction that is frozen-stable, admissible,
and both, and the parameter intervals (between consecutive points of the branch) where
both hold. The points are where the step control put them (denser where the branch
bends), so the fractions describe the computed path, not a measure of the interval.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from fowalk.atlas.admissible import admissibility, human_measures
from fowalk.atlas.point import AtlasPoint, PointStatus, frozen_under
from fowalk.continuation.arclength import continue_branch
from fowalk.continuation.branch import Branch, BranchEnd, SpecialPoint
from fowalk.continuation.gaits import GaitProblem, prepare_gait
from fowalk.model import registry
from fowalk.model.params import ParameterError
from fowalk.model.registry import model_of
from fowalk.stability.orbits import guess_section

__all__ = ["AtlasBranch", "BranchStatus", "branch_targets", "reading_branch", "reading_branches"]

#: Default number of points per branch.
MAX_POINTS = 80
#: A step of a branch covers at most this fraction of its interval, or the engine's own
#: ``ds_max`` if that is larger (:func:`reading_branch`).
STEPS_PER_INTERVAL = 50

_ERRORS = (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError, NotImplementedError)


class BranchStatus(enum.Enum):
    """Whether a branch could start; ``value`` is the code written to JSON (how a started
    branch ended is its :class:`~fowalk.continuation.branch.BranchEnd`)."""

    OK = "ok"
    NO_START = "no_start"
    FAILED = "failed"

    @property
    def message(self) -> str:
        """General description (the branch's ``message`` gives the particular reason)."""
        return _MESSAGES[self]


_MESSAGES = {
    BranchStatus.OK: "the branch was continued (its end says how far)",
    BranchStatus.NO_START: "no gait at the start of the branch",
    BranchStatus.FAILED: "the branch could not be set up or continued",
}


@dataclass(frozen=True)
class AtlasBranch:
    """One branch of the atlas (:func:`reading_branches`).

    Attributes
    ----------
    field : str
        The continuation parameter.
    p_from, p_to : float
        The interval requested (``p_from`` is the preset's value).
    kind : str
        ``"blend"`` or ``"open_parameter"``.
    preset : str
    free : str
    speed_mps : float
        The imposed mean speed.
    status : BranchStatus
    message : str
    points : tuple of AtlasPoint
        One per branch point, in the branch's order.
    branch : Branch
        The underlying branch (for :func:`fowalk.viz.branches.draw_branch` and
        :mod:`fowalk.continuation.storage`); empty, ended ``corrector_failed``, without a
        start.
    """

    field: str
    p_from: float
    p_to: float
    kind: str
    preset: str
    free: str
    speed_mps: float
    status: BranchStatus
    message: str
    points: tuple[AtlasPoint, ...] = ()
    branch: Branch = field(
        default_factory=lambda: Branch("", (), (), BranchEnd.CORRECTOR_FAILED, "")
    )

    @property
    def p(self) -> np.ndarray:
        """The parameter at each point, shape (n_points,)."""
        return self.branch.p

    @property
    def frozen_boundaries(self) -> tuple[SpecialPoint, ...]:
        """The ``frozen_boundary`` special points (frozen max|lambda| = 1)."""
        return self.branch.of_type("frozen_boundary")

    @property
    def end(self) -> BranchEnd:
        """How the branch ended."""
        return self.branch.end

    @property
    def end_message(self) -> str:
        """The particular reason it ended."""
        return self.branch.end_message

    @property
    def reached(self) -> float:
        """The parameter at the last point (nan without points)."""
        return float(self.branch.points[-1].p) if self.branch.points else math.nan

    def _flags(self, what: str) -> np.ndarray:
        if what == "frozen_stable":
            return np.array([q.frozen_stable for q in self.points], dtype=bool)
        if what == "admissible":
            return np.array([q.admissible for q in self.points], dtype=bool)
        return self._flags("frozen_stable") & self._flags("admissible")

    def fraction(self, what: str) -> float:
        """Fraction of the points that are ``"frozen_stable"``, ``"admissible"`` or
        ``"both"`` (nan without points)."""
        if what not in ("frozen_stable", "admissible", "both"):
            raise ValueError(
                f"what = {what!r} is not valid; valid: frozen_stable, admissible, both"
            )
        f = self._flags(what)
        return float(f.mean()) if f.size else math.nan

    def intervals(self, what: str = "both") -> list[tuple[float, float]]:
        """Runs of consecutive points where ``what`` holds, as ``(p_first, p_last)``."""
        f = self._flags(what)
        p = self.p
        out, start = [], None
        for i, ok in enumerate(f):
            if ok and start is None:
                start = i
            if start is not None and (not ok or i == f.size - 1):
                last = i if ok else i - 1
                out.append((float(p[start]), float(p[last])))
                start = None
        return out

    @property
    def verdict(self) -> dict:
        """``n_points``, the fractions, the intervals where both hold, and the frozen
        boundaries' parameter values."""
        return {
            "n_points": len(self.points),
            "frozen_stable_fraction": self.fraction("frozen_stable"),
            "admissible_fraction": self.fraction("admissible"),
            "both_fraction": self.fraction("both"),
            "both_intervals": self.intervals("both"),
            "frozen_boundaries": [s.p for s in self.frozen_boundaries],
        }

    def to_dict(self, *, points: bool = False) -> dict:
        """Plain data (JSON-able with :func:`fowalk.util.jsonable`); the points' records
        with ``points=True``."""
        out = {
            "field": self.field, "p_from": self.p_from, "p_to": self.p_to, "kind": self.kind,
            "preset": self.preset, "free": self.free, "speed_mps": self.speed_mps,
            "status": self.status.value, "message": self.message, "reached": self.reached,
            "branch_end": {"status": self.end.value, "message": self.end_message},
            **self.verdict,
            "special_points": [{"type": s.type, "p": s.p, "message": s.message}
                               for s in self.branch.special],
        }  # fmt: skip
        if points:
            out["points"] = [q.to_dict() for q in self.points]
        return out


class _Charted(GaitProblem):
    """A :class:`GaitProblem` that notes the section of every point it evaluates with
    stability (the continuation's accepted points): a point's unknowns mean something only
    on their section, and the continuation may move it (``rechart``, another chart past a
    grazing). The notes are shared by the problem's copies (a shallow copy)."""

    _charts: dict

    def evaluate(self, x, p, *, jacobian: bool = True, stability: bool = True):
        ev = super().evaluate(x, p, jacobian=jacobian, stability=stability)
        if stability and ev.ok:
            self._charts[(float(p), np.asarray(x, dtype=float).tobytes())] = self
            self._charts.setdefault(float(p), self)
        return ev

    def chart(self, x, p) -> _Charted:
        """The problem (chart) the point ``(x, p)`` was evaluated on."""
        key = (float(p), np.asarray(x, dtype=float).tobytes())
        return self._charts.get(key) or self._charts.get(float(p)) or self


def branch_targets(params) -> list[tuple[str, float, str]]:
    """The branches of :func:`reading_branches` for ``params``: ``(field, p_to, kind)``,
    every blend towards 1 (from a value below 1), then every open parameter towards its
    lower and its upper bound (from a value strictly inside)."""
    mod = model_of(params).module
    out = []
    for r in getattr(mod, "READINGS", ()):
        if r.blend is not None and float(getattr(params, r.blend)) < 1.0:
            out.append((r.blend, 1.0, "blend"))
    for op in getattr(mod, "OPEN_PARAMETERS", ()):
        v = float(getattr(params, op.field))
        for b in (op.lo, op.hi):
            if (b < v) if b == op.lo else (b > v):
                out.append((op.field, float(b), "open_parameter"))
    return out


def _point(base, preset: str, free: str, prob: _Charted, bp, reading: str,
           readings: tuple[str, ...]) -> AtlasPoint:  # fmt: skip
    prm = prob.params_at(bp.p, bp.x)
    q = prob.chart(bp.x, bp.p)
    frozen = {reading: bp.frozen_multipliers} if bp.frozen_multipliers.size else {}
    for r in readings if frozen else ():
        lam = None if r == reading else frozen_under(q, bp.x, bp.p, r)
        if lam is not None:
            frozen[r] = lam
    changed = {f.name: getattr(prm, f.name) for f in dataclasses.fields(prm)
               if f.name != free and getattr(prm, f.name) != getattr(base, f.name)}  # fmt: skip
    period = float(bp.outputs.get("period_s", math.nan))
    speed = float(bp.outputs.get("speed_mps", math.nan))
    return AtlasPoint(
        settings=tuple(sorted(changed.items())), preset=preset, status=PointStatus.OK,
        message=f"branch point at {prob.param} = {bp.p:.10g}", free=free,
        free_value=float(bp.x[-1]), speed_mps=speed, period_s=period,
        x=np.array(bp.x, dtype=float), names=tuple(bp.names), multipliers=bp.multipliers,
        frozen_multipliers=frozen,
        admissibility=admissibility(prm, bp.monitors, period),
        human=human_measures(prm, bp.monitors, period, speed), monitors=dict(bp.monitors),
        frozen_reading=reading,
        section={"name": q.section.name, "options": dict(q.section.options)},
    )  # fmt: skip


def reading_branch(
    preset: str,
    field_name: str,
    p_to: float,
    *,
    kind: str = "",
    speed: float = 1.2,
    free: str = "fp_offset_m",
    max_points: int = MAX_POINTS,
    engine: str = "fast",
    frozen_readings: tuple[str, ...] = (),
    start: tuple | None = None,
    params=None,
) -> AtlasBranch:
    """One branch of :func:`reading_branches`: ``field_name`` from its value to ``p_to``.

    Parameters
    ----------
    preset : str
        The base preset.
    field_name : str
        A continuous field.
    p_to : float
        The other end of the interval.
    kind : str
        Recorded (``"blend"``, ``"open_parameter"``).
    speed, free, max_points, engine, frozen_readings
        As for :func:`reading_branches`.
    start : (Section, ndarray), optional
        The preset gait's section and state there (a guess: the start is solved again at
        the speed); default from :func:`~fowalk.stability.orbits.guess_section`.
    params : WalkerParams, optional
        The base parameters (default: the preset's).

    Returns
    -------
    AtlasBranch
        A start or setup that fails is a status with a message, never an exception.
    """
    base = registry.preset(preset) if params is None else params
    p_from = float(getattr(base, field_name, math.nan))
    head = dict(field=field_name, p_from=p_from, p_to=float(p_to), kind=kind, preset=preset,
                free=free, speed_mps=float(speed))  # fmt: skip
    reading = str(getattr(base, "fp_frozen_reading", "frozen"))  # as AtlasPoint names it
    try:
        section, z = start if start is not None else guess_section(base, None, engine=engine)
        probe = GaitProblem(base, field_name, section=section, free=free, speed=speed,
                            engine=engine, monitors=False)  # fmt: skip
        src = dict(zip(section.names, np.asarray(z, dtype=float), strict=False))
        z0 = np.array([src.get(n, 0.0) for n in probe.section.names])
        prob, x0, p0, _ = prepare_gait(base, field_name, float(p_to), fp="both", free=free,
                                       speed=speed, section=section, z0=z0,
                                       engine=engine)  # fmt: skip
    except ParameterError as exc:
        return AtlasBranch(status=BranchStatus.FAILED, message=str(exc), **head)
    except RuntimeError as exc:
        return AtlasBranch(status=BranchStatus.NO_START, message=str(exc), **head)
    except _ERRORS as exc:
        return AtlasBranch(status=BranchStatus.FAILED, message=f"{type(exc).__name__}: {exc}",
                           **head)  # fmt: skip
    prob.__class__ = _Charted  # the same object, which now also notes its sections
    prob._charts = {}
    # The arclength is in p / param_scale, and param_scale is 1 % of the range for a
    # parameter at 0 (a blend): at the engine's ds_max = 0.2 such a branch moves 0.002 per
    # step, 500 points to its end. Where the gait barely changes, let a step cover up to
    # 1/50 of the interval instead (the corrector still shortens it where the gait bends).
    ds_max = max(0.2, abs(p_to - p0) / (STEPS_PER_INTERVAL * prob.param_scale))
    try:
        br = continue_branch(prob, x0, p0, p_range=(min(p0, p_to), max(p0, p_to)),
                             direction=1 if p_to > p0 else -1, ds=0.1 * ds_max,
                             ds_max=ds_max, max_points=int(max_points))  # fmt: skip
    except _ERRORS as exc:
        return AtlasBranch(status=BranchStatus.FAILED, message=f"{type(exc).__name__}: {exc}",
                           **head)  # fmt: skip
    try:
        pts = tuple(_point(base, preset, free, prob, q, reading, tuple(frozen_readings))
                    for q in br.points)  # fmt: skip
    except _ERRORS as exc:  # a frozen map of another reading that cannot be computed
        return AtlasBranch(status=BranchStatus.FAILED, message=f"{type(exc).__name__}: {exc}",
                           branch=br, **head)  # fmt: skip
    msg = f"{br.end.value}: {br.end_message}"
    return AtlasBranch(status=BranchStatus.OK, message=msg, points=pts, branch=br, **head)


def reading_branches(
    preset: str,
    *,
    targets: Iterable[str | tuple[str, float]] | None = None,
    speed: float = 1.2,
    free: str = "fp_offset_m",
    max_points: int = MAX_POINTS,
    engine: str = "fast",
    frozen_readings: tuple[str, ...] = (),
) -> list[AtlasBranch]:
    """The atlas's one-parameter branches from the gait of ``preset`` (module doc).

    Parameters
    ----------
    preset : str
        The base preset (its gait at ``speed`` starts every branch).
    targets : iterable of str or (str, float), optional
        Which branches: a field name (its branches of :func:`branch_targets`) or a
        ``(field, p_to)`` pair. Default: all of :func:`branch_targets`.
    speed : float
        Imposed mean speed (m/s), held by ``free`` along every branch.
    free : str
        The field freed to hold the speed.
    max_points : int
        Points per branch.
    engine : {"fast", "reference"}
    frozen_readings : tuple of str
        Other ``fp_frozen_reading`` values whose frozen multipliers are also computed at
        every point (the same orbit, only the frozen map changes; about two frozen
        Jacobians more per point each). By default only the gait's own reading.

    Returns
    -------
    list of AtlasBranch
        In the order of the targets.

    Raises
    ------
    ParameterError
        An unknown preset, or a target that is not a field of the model.
    """
    base = registry.preset(preset)
    model = model_of(base)
    all_targets = branch_targets(base)
    fields = {f.name for f in dataclasses.fields(base)}
    chosen: list[tuple[str, float, str]] = []
    for t in all_targets if targets is None else targets:
        if isinstance(t, tuple) and len(t) == 3:
            chosen.append(t)
            continue
        if isinstance(t, str):
            if t not in fields:
                raise ParameterError(f"targets: {t!r} is not a parameter of {model.name!r}")
            mine = [q for q in all_targets if q[0] == t]
            if not mine:
                raise ParameterError(f"targets: {t!r} is neither a blend nor an open parameter "
                                     f"of {model.name!r}; give (field, p_to)")  # fmt: skip
            chosen.extend(mine)
            continue
        name, to = t
        if name not in fields:
            raise ParameterError(f"targets: {name!r} is not a parameter of {model.name!r}")
        kinds = {q[0]: q[2] for q in all_targets}
        chosen.append((name, float(to), kinds.get(name, "")))
    try:
        start = guess_section(base, None, engine=engine)
    except RuntimeError as exc:
        return [AtlasBranch(f, float(getattr(base, f)), to, k, preset, free, float(speed),
                            BranchStatus.NO_START, f"no gait of preset {preset!r}: {exc}")
                for f, to, k in chosen]  # fmt: skip
    return [reading_branch(preset, f, to, kind=k, speed=speed, free=free,
                           max_points=max_points, engine=engine,
                           frozen_readings=frozen_readings, start=start, params=base)
            for f, to, k in chosen]  # fmt: skip
