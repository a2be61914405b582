"""One point of the claim atlas: the gait of one set of readings, its multipliers with and
without foot placement, its admissibility and its human-likeness.

:func:`evaluate_point` reaches the gait of ``params`` at an imposed mean speed (the field
``free``, by default the placement offset ``fp_offset_m``, is the extra unknown), by a
fixed sequence of attempts, so that the result does not depend on what ran before:

- without a seed, from the preset's own gait (``start``: the preset with the discrete
  changes, readings and flags, applied; its gait at the speed by
  :func:`~fowalk.stability.orbits.design_gait`) along the homotopy ``s`` in [0, 1] to the
  continuous changes. First at the start's ``free`` value, the path ``fowalk orbit``
  takes (``continue_gait(start, None, 1.0, toward=changed)``); the speed then drifts, and
  is restored by the branch in ``free`` at the target up to where the speed crosses the
  imposed one, then Newton with the speed condition. If that fails, the homotopy with the
  speed held along the path (``continue_gait(..., free=, speed=)``), which crosses fewer
  grazings in some directions and more in others;
- with a seed (a neighbouring :class:`AtlasPoint`), Newton (``correct``) from the seed's
  unknowns on its section at the new parameters; if that fails (``fallback``), the same
  homotopies from the seed's parameters, then from the preset.

The continuation moves a stroboscopic section away from the orbit's events as it goes
(:meth:`~fowalk.continuation.gaits.GaitProblem.rechart`); the section each point was found
on is followed (``_Charted``) and kept in ``AtlasPoint.section`` with the unknowns.

At the gait one :meth:`~fowalk.continuation.gaits.GaitProblem.evaluate` gives the residual,
the map Jacobian with feedback, the frozen-placement Jacobian of the params' own
``fp_frozen_reading`` and the monitors. The frozen map of every other reading is the same
orbit's (the reading changes only what freezing holds fixed, not the orbit): only its
frozen Jacobian is computed, with ``fp_frozen_reading`` replaced (``fp_frozen_blend`` set
to 0 for the readings other than ``"com"``, which is the only one it blends).

A failure (no gait at the start, a homotopy that ends before the parameters, a fall, a
solver that fails) is an :class:`AtlasPoint` with a :class:`PointStatus` and a message,
never an exception; only bad arguments raise
(:class:`~fowalk.model.params.ParameterError`).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field

import numpy as np

from fowalk.atlas.admissible import Admissibility, admissibility, human_measures
from fowalk.continuation.arclength import continue_branch
from fowalk.continuation.corrector import correct
from fowalk.continuation.gaits import GaitProblem, start_point
from fowalk.model.params import ParameterError
from fowalk.model.registry import model_of
from fowalk.stability.orbits import guess_section

__all__ = ["FALLBACKS", "FROZEN_READINGS", "AtlasPoint", "PointStatus", "evaluate_point"]

#: The frozen-placement readings of the walker (``fp_frozen_reading``).
FROZEN_READINGS = ("com", "stance-foot", "leg-angle")

#: Points of the homotopy from a preset (or a seed) to the parameters before it gives up.
HOMOTOPY_POINTS = 200

#: Relative speed error below which Newton restores the imposed speed directly (above it,
#: the free field is continued to the speed first).
SPEED_NEWTON = 0.01

#: Corrector tolerance at the point (scaled residual, as the continuation's default).
TOL = 1e-10


class PointStatus(enum.Enum):
    """Outcome of :func:`evaluate_point`; ``value`` is the code written to JSON."""

    OK = "ok"
    NO_GAIT = "no_gait"
    FELL = "fell"
    FAILED = "failed"

    @property
    def message(self) -> str:
        """General description (the point's ``message`` gives the particular reason)."""
        return _STATUS_MESSAGES[self]


_STATUS_MESSAGES = {
    PointStatus.OK: "the gait was found and evaluated",
    PointStatus.NO_GAIT: "no periodic gait at the imposed speed was reached",
    PointStatus.FELL: "the model falls at these parameters",
    PointStatus.FAILED: "a solver or method failed",
}


def _modulus(lam: np.ndarray) -> float:
    return float(np.abs(lam).max()) if np.size(lam) else math.nan


@dataclass(frozen=True)
class AtlasPoint:
    """A gait of the atlas (:func:`evaluate_point`).

    Attributes
    ----------
    settings : tuple of (str, object)
        The fields that differ from the preset, sorted by name.
    preset : str
        The base preset.
    status : PointStatus
    message : str
        The particular reason (or how the gait was reached).
    free : str
        The field freed to hold the speed.
    free_value : float
        Its value at the gait (nan without a gait).
    speed_mps, period_s : float
        Mean speed (m/s) and stride time (s) of the gait.
    x : ndarray, shape (n,)
        The unknowns of the gait problem (section coordinates, then ``free``), to seed a
        neighbour; empty without a gait.
    names : tuple of str
        Their names (``GaitProblem.names``).
    multipliers : ndarray of complex, shape (m,)
        The map's multipliers with feedback, by decreasing modulus.
    frozen_multipliers : dict of str to ndarray of complex
        The frozen-placement map's multipliers per ``fp_frozen_reading`` at the same orbit
        (the requested readings and the point's own; a model without readings: its one
        frozen map as ``"frozen"``; empty without feedback or without a gait).
    admissibility : Admissibility or None
        None without a gait.
    human : dict of str to float
        :func:`fowalk.atlas.admissible.human_measures`.
    monitors : dict of str to float
        The walker's orbit monitors at the gait.
    frozen_reading : str
        The point's own ``fp_frozen_reading`` (whose multipliers
        ``frozen_max_modulus`` reads).
    section : dict
        The section of ``x``: ``{"name": ..., "options": {...}}``.
    """

    settings: tuple[tuple[str, object], ...]
    preset: str
    status: PointStatus
    message: str
    free: str
    free_value: float
    speed_mps: float
    period_s: float
    x: np.ndarray
    names: tuple[str, ...]
    multipliers: np.ndarray
    frozen_multipliers: dict[str, np.ndarray]
    admissibility: Admissibility | None
    human: dict[str, float]
    monitors: dict[str, float]
    frozen_reading: str = "com"
    section: dict = field(default_factory=dict)

    def set_pairs(self) -> list[str]:
        """The settings as ``--set`` arguments: ``["field=value", ...]``."""
        return [f"{k}={_fmt(v)}" for k, v in self.settings]

    def params(self):
        """The point's parameters: the preset with ``settings`` applied (``free`` at its
        given value; the gait's is ``free_value``)."""
        from fowalk.model.registry import preset

        return dataclasses.replace(preset(self.preset), **dict(self.settings))

    @property
    def ok(self) -> bool:
        """The gait was found and evaluated."""
        return self.status is PointStatus.OK

    @property
    def max_modulus(self) -> float:
        """Largest multiplier modulus with feedback (nan without a gait)."""
        return _modulus(self.multipliers)

    @property
    def frozen_max_modulus(self) -> float:
        """Largest frozen-map multiplier modulus under the point's own reading (nan if
        not computed)."""
        lam = self.frozen_multipliers.get(self.frozen_reading)
        return math.nan if lam is None else _modulus(lam)

    @property
    def feedback_stable(self) -> bool:
        """``max_modulus < 1`` (False without a gait)."""
        return bool(self.max_modulus < 1.0)

    @property
    def frozen_stable(self) -> bool:
        """``frozen_max_modulus < 1`` (False without one)."""
        return bool(self.frozen_max_modulus < 1.0)

    @property
    def admissible(self) -> bool:
        """A gait whose every applicable criterion holds."""
        return self.admissibility is not None and self.admissibility.ok

    def to_dict(self) -> dict:
        """Plain data (JSON-able with :func:`fowalk.util.jsonable`)."""
        return {
            "settings": dict(self.settings), "set": self.set_pairs(), "preset": self.preset,
            "status": self.status.value, "message": self.message, "free": self.free,
            "free_value": self.free_value, "speed_mps": self.speed_mps,
            "period_s": self.period_s,
            "x": {k: float(v) for k, v in zip(self.names, self.x, strict=False)},
            "multipliers": self.multipliers,
            "frozen_multipliers": dict(self.frozen_multipliers),
            "frozen_reading": self.frozen_reading, "max_modulus": self.max_modulus,
            "frozen_max_modulus": self.frozen_max_modulus,
            "frozen_max_modulus_by_reading": {k: _modulus(v)
                                              for k, v in self.frozen_multipliers.items()},
            "feedback_stable": self.feedback_stable, "frozen_stable": self.frozen_stable,
            "admissible": self.admissible,
            "admissibility": None if self.admissibility is None else self.admissibility.to_dict(),
            "human": dict(self.human), "monitors": dict(self.monitors),
            "section": dict(self.section),
        }  # fmt: skip


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


# --------------------------------------------------------------------------- helpers
def _continuous(f: dataclasses.Field) -> bool:
    md, r = f.metadata, f.metadata.get("valid")
    return not ("choices" in md or md.get("bool") or r is None or r.integer)


def _diff(params, base) -> dict[str, object]:
    return {f.name: getattr(params, f.name) for f in dataclasses.fields(params)
            if getattr(params, f.name) != getattr(base, f.name)}  # fmt: skip


def _split(params, changed: dict) -> tuple[dict, dict]:
    """``changed`` as (discrete, continuous) changes."""
    kinds = {f.name: _continuous(f) for f in dataclasses.fields(params)}
    disc = {k: v for k, v in changed.items() if not kinds[k]}
    return disc, {k: float(v) for k, v in changed.items() if kinds[k]}


def _fixed_param(params, free: str) -> str:
    """A continuous field to stand as the (unused) parameter of a fixed-parameter problem.

    Its value is never changed; it only names the Jacobian's last column. The mass (or
    gravity): no reading depends on it, so the section the problem builds at the end of its
    range (to keep the slots a reading adds) has the target's own coordinates.
    """
    for f in dataclasses.fields(params):
        if f.name != free and _continuous(f) and f.name in ("mass_kg", "gravity_mps2"):
            return f.name
    return next(f.name for f in dataclasses.fields(params) if f.name != free and _continuous(f))


def _eigs(A) -> np.ndarray:
    if A is None:
        return np.zeros(0, dtype=complex)
    lam = np.linalg.eigvals(np.asarray(A, dtype=float)).astype(complex)
    return lam[np.argsort(-np.abs(lam), kind="stable")]


def _onto(names_to: tuple, names_from: tuple, x_from: np.ndarray, fill: np.ndarray) -> np.ndarray:
    """``x_from`` (named ``names_from``) on the unknowns ``names_to`` (others from ``fill``)."""
    x = np.array(fill, dtype=float)
    src = dict(zip(names_from, np.asarray(x_from, dtype=float), strict=False))
    for i, n in enumerate(names_to):
        if n in src:
            x[i] = src[n]
    return x


def _key(x, p) -> tuple:
    return float(p), np.asarray(x, dtype=float).tobytes()


class _Charted(GaitProblem):
    """A ``GaitProblem`` that remembers which chart (section) evaluated each point.

    The continuation moves a stroboscopic section away from the orbit's events
    (``GaitProblem.rechart``) and keeps the new chart to itself; the branch's points
    carry only their unknowns. Every chart is a shallow copy of this problem, so they share
    ``charts_seen``: ``(p, x) -> chart`` of the points evaluated with stability (the
    accepted ones among them), from which the homotopy's last point gets its section.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.charts_seen: dict[tuple, GaitProblem] = {}

    def evaluate(self, x, p, *, jacobian: bool = True, stability: bool = True):
        ev = super().evaluate(x, p, jacobian=jacobian, stability=stability)
        if stability and ev.ok:
            seen = self.charts_seen
            seen[_key(x, p)] = self
            while len(seen) > 64:  # the last accepted point is among the latest
                seen.pop(next(iter(seen)))
        return ev


def _follow(prob: _Charted, x0, p0, p_range, direction, *, stop=None):
    """``continue_branch`` from ``(x0, p0)``: its last point, that point's chart and the
    branch (``stop(point)`` a reason to end it there, as the engine's callback)."""
    chart = [prob]

    def accepted(point):
        chart[0] = prob.charts_seen.get(_key(point.x, point.p), chart[0])
        return None if stop is None else stop(point)

    branch = continue_branch(prob, x0, p0, p_range=tuple(p_range), direction=direction,
                             detect=(), max_points=HOMOTOPY_POINTS, callback=accepted)  # fmt: skip
    if not branch.points:
        raise _Fail(PointStatus.NO_GAIT, f"no start of the branch in {prob.param}: "
                    f"{branch.end.value} ({branch.end_message})")  # fmt: skip
    return branch.points[-1], chart[0], branch


class _Fail(Exception):
    """An outcome that ends the evaluation: ``(status, message)``."""

    def __init__(self, status: PointStatus, message: str) -> None:
        super().__init__(message)
        self.status, self.message = status, message


_KIND = {"fell": PointStatus.FELL, "undefined": PointStatus.NO_GAIT, "failed": PointStatus.FAILED}

#: Exceptions of a computation that become a FAILED status (solvers, methods, numerics).
_ERRORS = (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError, NotImplementedError)


# ------------------------------------------------------------------------------ paths
class _Context:
    """What one evaluation needs: the target, its settings and the options."""

    def __init__(self, params, preset, free, speed, engine, frozen_readings) -> None:
        self.params, self.preset, self.free, self.speed = params, preset, free, speed
        self.engine, self.frozen_readings = engine, tuple(frozen_readings)
        self.model = model_of(params)
        self.base = self.model.preset(preset)
        self.changed = _diff(params, self.base)
        self.settings = tuple(sorted(self.changed.items()))
        self.param = _fixed_param(params, free)

    def problem(self, section) -> GaitProblem:
        """The fixed-parameter gait problem at the target (section by name and options)."""
        return GaitProblem(self.params, self.param, section=section, free=self.free,
                           speed=self.speed, frozen=True, engine=self.engine,
                           rechart=False, monitors=True)  # fmt: skip

    def homotopy(self, start, toward: dict, section, z0, names0=None, *, hold_speed=True):
        """The unknowns, their names and the section at the target reached from ``start``
        along the homotopy to ``toward``; ``z0`` the start's section state named
        ``names0`` (the section's names by default).

        ``hold_speed``: the speed is held along the path by the free field; else the free
        field keeps the start's value and the speed drifts (:meth:`restore_speed`).
        """
        toward = {k: v for k, v in toward.items() if k != self.free}
        kw = dict(engine=self.engine, monitors=False, frozen=False, section=section)
        if hold_speed:
            kw.update(free=self.free, speed=self.speed)
        if toward:
            prob = _Charted(start, None, toward=toward, **kw)
        else:
            prob = _Charted(start, self.param, **kw)
        z = _start_state(prob, z0, names0)
        try:
            x0, p0, _ = start_point(prob, z)
        except RuntimeError as exc:
            raise _Fail(PointStatus.NO_GAIT, str(exc)) from None
        chart = prob
        if toward:
            last, chart, branch = _follow(prob, x0, p0, (0.0, 1.0), 1)
            if abs(last.p - 1.0) > 1e-9:
                raise _Fail(PointStatus.NO_GAIT,
                            f"the homotopy toward {sorted(toward)}"
                            f"{' at the imposed speed' if hold_speed else ''} ended at s = "
                            f"{last.p:.4g}: {branch.end.value} ({branch.end_message})")  # fmt: skip
            x0 = last.x
        x, names = np.asarray(x0, dtype=float), tuple(chart.names)
        if not hold_speed:
            x, names = np.append(x, float(getattr(start, self.free))), (*names, self.free)
        return x, names, chart.section

    def restore_speed(self, x, names, section):
        """From a gait of the target at another speed (``x`` named ``names``, the free
        field last), the branch in the free field to where the speed crosses the imposed
        one: that point's unknowns, names and section (Newton at the speed follows), and
        None; if neither direction crosses it (a fall, a grazing the branch does not pass),
        the end nearest the speed and why (Newton may still reach the speed from there:
        across a grazing the continuation did not pass)."""
        c0 = float(x[list(names).index(self.free)])
        base = dataclasses.replace(self.params, **{self.free: c0})
        prob = _Charted(base, self.free, section=section, engine=self.engine, monitors=False,
                        frozen=False)  # fmt: skip
        x0 = _onto(prob.names, names, x, np.zeros(len(prob.names)))
        ev = prob.evaluate(x0, c0, jacobian=False, stability=False)
        if not ev.ok:
            raise _Fail(
                _KIND.get(ev.failure.kind, PointStatus.FAILED),
                f"the gait before the speed is restored: {ev.failure.message}",
            )
        v0 = float(ev.outputs["speed_mps"])
        if abs(v0 - self.speed) <= SPEED_NEWTON * self.speed:
            return x, names, section, None
        side = math.copysign(1.0, v0 - self.speed)

        def crossed(point):  # stop at the first point past the imposed speed
            return "crossed" if side * (point.outputs["speed_mps"] - self.speed) <= 0 else None

        why, best = [], None
        for direction in (1, -1):
            last, chart, branch = _follow(prob, x0, c0, prob.p_range, direction, stop=crossed)
            end = (np.append(last.x, last.p), (*chart.names, self.free), chart.section)
            if branch.end_message == "crossed":
                return (*end, None)
            gap = abs(last.outputs.get("speed_mps", math.inf) - self.speed)
            if best is None or gap < best[0]:
                best = (gap, end)
            why.append(f"{self.free} {'up' if direction > 0 else 'down'} from {c0:.4g}: "
                       f"{branch.end.value} at {last.p:.4g} ({branch.end_message}), speed "
                       f"{last.outputs.get('speed_mps', math.nan):.4g} m/s")  # fmt: skip
        return (*best[1], f"the gait at {v0:.4g} m/s does not reach {self.speed:g} m/s "
                f"along {self.free}: {'; '.join(why)}")  # fmt: skip

    def reach(self, start, toward: dict, section, z0, names0, how: str) -> AtlasPoint:
        """:meth:`finish` after a homotopy from ``start``: first with the free field at
        the start's value (the path ``fowalk orbit`` takes) and the speed restored along
        the free field at the end (:meth:`restore_speed`), then, if that fails, with the
        speed held along the path."""
        note = None
        try:
            x, names, sec = self.homotopy(start, toward, section, z0, names0, hold_speed=False)
            x, names, sec, note = self.restore_speed(x, names, sec)
            return self.finish(sec, x, names, how)
        except _Fail as exc:
            first = exc.message if note is None else f"{note}; {exc.message}"
        try:
            x, names, sec = self.homotopy(start, toward, section, z0, names0, hold_speed=True)
            return self.finish(sec, x, names, how + " at the imposed speed")
        except _Fail as exc:
            raise _Fail(exc.status, f"{first}; {exc.message}") from None

    def finish(self, section, x_guess, names_guess, how: str) -> AtlasPoint:
        """Newton at the target from the guess, then the full evaluation."""
        prob = self.problem(section)
        p = float(getattr(self.params, self.param))
        fill = np.zeros(len(prob.names))
        fill[-1] = float(getattr(self.params, self.free))
        x = _onto(prob.names, names_guess, x_guess, fill)
        x = self.newton(prob, x, p, how)
        ev = prob.evaluate(x, p, jacobian=False, stability=True)
        if not ev.ok:
            raise _Fail(_KIND.get(ev.failure.kind, PointStatus.FAILED),
                        f"the gait could not be evaluated: {ev.failure.message}")  # fmt: skip
        frozen = self.frozen(prob, x, p, ev)
        period = float(ev.outputs["period_s"])
        speed = float(ev.outputs["speed_mps"])
        sec = prob.section
        return AtlasPoint(
            settings=self.settings, preset=self.preset, status=PointStatus.OK,
            message=f"reached {how}", free=self.free, free_value=float(x[-1]),
            speed_mps=speed, period_s=period, x=np.array(x, dtype=float),
            names=tuple(prob.names), multipliers=_eigs(ev.map_jacobian),
            frozen_multipliers=frozen,
            admissibility=admissibility(self.params, ev.monitors, period),
            human=human_measures(self.params, ev.monitors, period, speed),
            monitors=dict(ev.monitors), frozen_reading=self.own_reading,
            section={"name": sec.name, "options": dict(sec.options)},
        )  # fmt: skip

    @staticmethod
    def newton(prob: GaitProblem, x: np.ndarray, p: float, how: str) -> np.ndarray:
        """The gait's unknowns by Newton at fixed ``p`` from ``x`` (``x`` itself if its
        residual is already within :data:`TOL`: the end of a homotopy or a start orbit)."""
        r = prob.evaluate(x, p, jacobian=False, stability=False)
        if r.ok and float(np.max(np.abs(r.residual / prob.scales))) <= TOL:
            return x
        u0 = np.append(x / prob.scales, p / prob.param_scale)
        e_p = np.zeros(u0.size)
        e_p[-1] = 1.0
        c = correct(prob, u0, e_p, tol=TOL)
        if not c.converged:
            f = c.failure
            status = _KIND.get(f.kind, PointStatus.FAILED)
            if status is PointStatus.FAILED and c.diverged:
                status = PointStatus.NO_GAIT
            raise _Fail(status, f"Newton at the parameters ({how}): {f.message}")
        return np.asarray(c.x, dtype=float)

    @property
    def own_reading(self) -> str:
        """The params' ``fp_frozen_reading`` (``"frozen"`` for a model without readings)."""
        return str(getattr(self.params, "fp_frozen_reading", "frozen"))

    def frozen(self, prob: GaitProblem, x, p, ev) -> dict[str, np.ndarray]:
        """Frozen multipliers per reading at the orbit (the own one from ``ev``, always
        there; a model without readings has that one only)."""
        out = {}
        if ev.frozen_jacobian is None:
            return out
        own = self.own_reading
        if not hasattr(self.params, "fp_frozen_reading"):
            return {own: _eigs(ev.frozen_jacobian)}
        readings = list(self.frozen_readings) + ([own] if own not in self.frozen_readings else [])
        for r in readings:
            lam = _eigs(ev.frozen_jacobian) if r == own else frozen_under(prob, x, p, r)
            if lam is not None:
                out[r] = lam
        return out


def frozen_under(prob: GaitProblem, x, p: float, reading: str) -> np.ndarray | None:
    """The frozen map's multipliers (by decreasing modulus) at the orbit ``(x, p)`` of
    ``prob`` with the frozen-placement reading ``reading``; None if the model has no
    frozen map. Only the frozen map changes (the reading is not read with the feedback
    on), so only its Jacobian is computed; ``fp_frozen_blend`` blends from com only."""
    prm = prob.params_at(p, x)
    extra = {} if reading == "com" else {"fp_frozen_blend": 0.0}
    pr = dataclasses.replace(prm, fp_frozen_reading=reading, **extra)
    A = prob._frozen(prob.z_of(x), pr, prob._section(prm))
    return None if A is None else _eigs(A)


def _start_state(prob: GaitProblem, z0, names0):
    """The start's section state for ``prob`` from ``z0`` (a section state) or from unknowns
    ``z0`` named ``names0``; coordinates the source lacks are 0 (the start's Newton finds
    them: a slot a reading adds is set by a reset)."""
    if z0 is None:
        return None
    sec = prob.section
    if names0 is None:
        return np.asarray(z0, dtype=float) if len(z0) == sec.dim else None
    src = dict(zip(names0, np.asarray(z0, dtype=float), strict=False))
    return np.array([src.get(n, 0.0) for n in sec.names])


def _from_preset(ctx: _Context) -> AtlasPoint:
    disc, cont = _split(ctx.params, ctx.changed)
    try:
        start = dataclasses.replace(ctx.base, **disc)
    except ParameterError as exc:
        raise _Fail(PointStatus.FAILED, f"the preset with the discrete changes: {exc}") from None
    try:
        section, z0 = guess_section(start, None, engine=ctx.engine)
    except RuntimeError as exc:
        raise _Fail(PointStatus.NO_GAIT, f"no start gait of preset {ctx.preset!r}"
                    f"{' with ' + str(disc) if disc else ''}: {exc}") from None  # fmt: skip
    how = (f"by homotopy from preset {ctx.preset}" if cont
           else f"from preset {ctx.preset}'s gait")  # fmt: skip
    if disc:
        how += f" with {', '.join(f'{k}={_fmt(v)}' for k, v in sorted(disc.items()))}"
    if not cont:  # the start's own gait at the imposed speed (design_gait)
        x, names, sec = ctx.homotopy(start, {}, section, z0, section.names)
        return ctx.finish(sec, x, names, how)
    try:
        return ctx.reach(start, cont, section, z0, section.names, how)
    except _Fail as first:
        return _by_walking(ctx, first)


def _by_walking(ctx: _Context, first: _Fail) -> AtlasPoint:
    """The target's gait found by walking at the target itself (the start a discrete
    change gets), its speed then restored along the free field: the route past an
    event-sequence change that the homotopy from the preset does not cross (a grazing
    of the heel force ends the blends' homotopies from case 2). ``first``: why the
    homotopy failed, kept in the message."""
    try:
        section, z0 = guess_section(ctx.params, None, engine=ctx.engine)
    except RuntimeError as exc:
        raise _Fail(first.status, f"{first.message}; walking at the parameters: {exc}") from None
    try:
        return ctx.reach(ctx.params, {}, section, z0, section.names, "by walking at the parameters")
    except _Fail as f:
        raise _Fail(f.status, f"{first.message}; walking at the parameters: {f.message}") from None


def _from_seed(ctx: _Context, seed: AtlasPoint, *, homotopy: bool = True) -> AtlasPoint:
    """Newton from ``seed`` at the target; then (``homotopy``) the homotopy from the seed's
    parameters (raises ``_Fail`` with both reasons)."""
    from fowalk.maps.section import Section

    sname, sec = seed.section.get("name"), None
    try:
        if not sname:
            raise _Fail(PointStatus.FAILED, "the seed has no section")
        sec = Section.from_model(ctx.model, sname, ctx.params, **seed.section.get("options", {}))
        return ctx.finish(sec, seed.x, seed.names, "by Newton from the seed")
    except _Fail as f:
        first = f
    except _ERRORS as exc:
        first = _Fail(PointStatus.FAILED, f"{type(exc).__name__}: {exc}")
    if not homotopy:
        raise first
    seed_params = dataclasses.replace(seed.params(), **{ctx.free: seed.free_value})
    disc, cont = _split(ctx.params, _diff(ctx.params, seed_params))
    if disc:
        raise _Fail(first.status, f"{first.message}; a discrete change from the seed "
                    f"({', '.join(sorted(disc))}) has no homotopy")  # fmt: skip
    try:
        return ctx.reach(seed_params, cont, sec, seed.x, seed.names, "by homotopy from the seed")
    except _Fail as f:
        raise _Fail(f.status, f"{first.message}; {f.message}") from None


#: What :func:`evaluate_point` tries after Newton from a seed fails: ``"preset"`` the
#: homotopy from the seed's parameters, then from the preset; ``"seed"`` only the one from
#: the seed; ``"newton"`` nothing.
FALLBACKS = ("preset", "seed", "newton")


def _check(params, preset, free, speed, engine, frozen_readings, model) -> None:
    from fowalk.sim.api import ENGINES

    if preset not in model.presets:
        raise ParameterError(f"preset = {preset!r} is not a preset of model {model.name!r}; "
                             f"valid: {', '.join(model.presets)}")  # fmt: skip
    fields = {f.name: f for f in dataclasses.fields(params)}
    if free not in fields or not _continuous(fields[free]):
        cont = [n for n, f in fields.items() if _continuous(f)]
        raise ParameterError(f"free = {free!r} is not a continuous parameter; valid: "
                             f"{', '.join(cont)}")  # fmt: skip
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise ParameterError(f"speed = {speed!r} is not valid; a speed > 0 m/s")
    if engine not in ENGINES:
        raise ParameterError(f"engine = {engine!r} is not valid; valid: {', '.join(ENGINES)}")
    if "fp_frozen_reading" not in fields:
        return  # no readings: the model's one frozen map (if it has feedback)
    valid = fields["fp_frozen_reading"].metadata["choices"]
    bad = [r for r in frozen_readings if r not in valid]
    if bad:
        raise ParameterError(
            f"frozen_readings = {tuple(frozen_readings)!r}: {bad} not valid; "
            f"valid: {', '.join(valid) or 'none (the model has no readings)'}"
        )


def evaluate_point(
    params,
    *,
    preset: str = "case2",
    seed: AtlasPoint | None = None,
    free: str = "fp_offset_m",
    speed: float = 1.2,
    engine: str = "fast",
    frozen_readings: tuple[str, ...] = FROZEN_READINGS,
    fallback: str = "preset",
) -> AtlasPoint:
    """The gait of ``params`` at mean speed ``speed``, its multipliers and admissibility.

    Parameters
    ----------
    params : WalkerParams
        The parameters (the readings and open parameters set).
    preset : str
        The base preset: its gait starts the homotopy, and ``AtlasPoint.settings`` are
        the fields that differ from it.
    seed : AtlasPoint, optional
        A neighbouring point whose gait starts Newton (module doc).
    free : str
        The continuous field freed to hold the speed.
    speed : float
        Imposed mean speed (m/s).
    engine : {"fast", "reference"}
    frozen_readings : tuple of str
        The ``fp_frozen_reading`` values whose frozen multipliers are computed at the orbit
        (the params' own is always computed; ignored for a model without readings).
    fallback : {"preset", "seed", "newton"}
        With a seed, what follows a failed Newton (:data:`FALLBACKS`): a map seeded cell by
        cell may want the seed's homotopy only (``"seed"``) or none (``"newton"``), the
        preset's homotopy being the costly path. Without a seed the homotopy from the preset
        is the only path whatever ``fallback`` is.

    Returns
    -------
    AtlasPoint
        Never raises for a failure of the computation: see ``status`` and ``message``.

    Raises
    ------
    ParameterError
        An unknown preset, a ``free`` that is not a continuous field, a bad speed, engine,
        frozen reading or fallback.
    """
    model = model_of(params)
    _check(params, preset, free, speed, engine, frozen_readings, model)
    if fallback not in FALLBACKS:
        raise ParameterError(f"fallback = {fallback!r} is not valid; valid: {', '.join(FALLBACKS)}")
    ctx = _Context(params, preset, free, float(speed), engine, frozen_readings)
    try:
        if seed is not None and seed.ok:
            try:
                return _from_seed(ctx, seed, homotopy=fallback != "newton")
            except (_Fail, *_ERRORS):
                if fallback != "preset":
                    raise
            # from the preset, below (deterministic whatever the seed)
        return _from_preset(ctx)
    except _Fail as f:
        return _failed(ctx, f.status, f.message)
    except _ERRORS as exc:
        return _failed(ctx, PointStatus.FAILED, f"{type(exc).__name__}: {exc}")


def _failed(ctx: _Context, status: PointStatus, message: str) -> AtlasPoint:
    nan = math.nan
    return AtlasPoint(
        settings=ctx.settings, preset=ctx.preset, status=status, message=message,
        free=ctx.free, free_value=nan, speed_mps=nan, period_s=nan, x=np.zeros(0), names=(),
        multipliers=np.zeros(0, dtype=complex), frozen_multipliers={}, admissibility=None,
        human={}, monitors={}, frozen_reading=ctx.own_reading,
    )  # fmt: skip
