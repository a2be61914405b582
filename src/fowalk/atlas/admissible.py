"""Is a gait admissible? A pure function of the walker's orbit monitors, params and period.

The monitors are the walker's ``orbit_monitors`` (:mod:`fowalk.model.walker_sections`),
which continuation already evaluates at every point on a run sampled at ``T / 100``. Each
criterion is a :class:`Criterion` with its value, its limit, whether it holds (None where
it does not apply: a point foot has no heel-off) and a message. The names are fixed:

========================  ==========================================================
``no_pulling_contact``    min over legs of ``min_toe_force_*_bw`` >= ``-strict_tol_bw``
                          (the toe may not pull the ground in foot-flat)
``clearance``             min over legs of ``min_clearance_*_m`` >= 0 (a swing foot
                          below the ground is no gait)
``no_flight``             ``no_flight_s`` > 0 (walking has no flight phase)
``double_support``        ``double_support_s`` > 0
``heel_off``              ``flat_*_s / T`` in :data:`BANDS` (both legs; ankle model)
``toe_off``               ``(flat_*_s + pushoff_*_s) / T`` in :data:`BANDS` (point foot:
                          ``stance_*_s / T``)
``pushoff_angle``         the prescribed foot angle at toe-off (the model's
                          ``foot_angle``: ``theta_po * smoothstep5(pushoff_s / T_po)``
                          with the default shape) >= ``theta_po - PUSHOFF_ANGLE_TOL_DEG``
                          (ankle model)
========================  ==========================================================

Heel-off and toe-off are in % of the stride from the leg's own touchdown: a contact
phase's duration from the monitors is the time from that leg's touchdown (foot-flat
starts at touchdown), so ``flat / T`` is the heel-off instant and ``(flat + pushoff) / T``
the toe-off instant. The bands are the gait-cycle definition of the paper's walking
(push-off starts at about 50 % and swing at 60-70 % of the cycle, Sec. III-A), fixed
before any atlas was computed and not tuned to its outcome.

Every criterion also has a ``Criterion.violation``, the distance beyond its limit in
a unit fixed a priori (:data:`VIOLATION_SCALES`), 0 where it holds or does not apply: a
measure of how far an inadmissible gait is from admissible.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = [
    "BANDS",
    "CRITERIA",
    "PUSHOFF_ANGLE_TOL_DEG",
    "VIOLATION_SCALES",
    "Admissibility",
    "Criterion",
    "admissibility",
    "human_measures",
]

#: Admissible band (% of the stride, from the leg's own touchdown) of the heel-off and the
#: toe-off instants, fixed by the definition of the gait cycle (module doc).
BANDS: dict[str, tuple[float, float]] = {"heel_off_pct": (45.0, 55.0), "toe_off_pct": (60.0, 72.0)}

#: The push-off angle counts as reached when the prescribed foot angle at toe-off is within
#: this many degrees of ``pushoff_angle_deg`` (Table 1 gives whole degrees).
PUSHOFF_ANGLE_TOL_DEG = 1.0

#: The criteria, in the order :func:`admissibility` lists them.
CRITERIA = ("no_pulling_contact", "clearance", "no_flight", "double_support", "heel_off",
            "toe_off", "pushoff_angle")  # fmt: skip

#: Unit of each criterion's ``Criterion.violation``, fixed a priori: 0.1 BW of force,
#: 1 cm of clearance, 1 % of the stride for the support times, the band's width for the
#: timing bands, the tolerance for the push-off angle.
VIOLATION_SCALES: dict[str, str] = {
    "no_pulling_contact": "0.1 BW",
    "clearance": "0.01 m",
    "no_flight": "1 % of the period",
    "double_support": "1 % of the period",
    "heel_off": "the band's width",
    "toe_off": "the band's width",
    "pushoff_angle": f"{PUSHOFF_ANGLE_TOL_DEG:g} deg",
}

_LEGS = ("l", "r")


@dataclass(frozen=True)
class Criterion:
    """One admissibility criterion at one gait.

    Attributes
    ----------
    name : str
        One of :data:`CRITERIA`.
    value : float
        The measured value (unit in ``limit``; nan if its monitor is missing or it does not
        apply).
    limit : str
        The condition, readable (``">= -0 BW"``, ``"in [45, 55] %"``).
    ok : bool or None
        The condition holds; None where the criterion does not apply to the model.
    message : str
        What was measured (each leg's value where both count).
    lo, hi : float
        The admissible interval of ``value`` (``-inf`` / ``inf`` for one-sided conditions).
    scale : float
        The unit of ``violation`` (:data:`VIOLATION_SCALES`), in the unit of ``value``.
    """

    name: str
    value: float
    limit: str
    ok: bool | None
    message: str
    lo: float = -math.inf
    hi: float = math.inf
    scale: float = 1.0

    @property
    def violation(self) -> float:
        """Distance of ``value`` outside ``[lo, hi]`` over ``scale`` (0 if ok or not
        applicable; 1 per missing monitor of an applicable criterion)."""
        if self.ok is None or self.ok:
            return 0.0
        if not math.isfinite(self.value):
            return 1.0
        return max(self.lo - self.value, self.value - self.hi, 0.0) / self.scale

    def to_dict(self) -> dict:
        """Plain data (JSON-able with :func:`fowalk.util.jsonable`)."""
        return {"name": self.name, "value": self.value, "limit": self.limit, "ok": self.ok,
                "message": self.message, "violation": self.violation}  # fmt: skip


@dataclass(frozen=True)
class Admissibility:
    """The criteria of one gait (:func:`admissibility`).

    Attributes
    ----------
    criteria : tuple of Criterion
        In the order of :data:`CRITERIA`.
    """

    criteria: tuple[Criterion, ...]

    @property
    def ok(self) -> bool:
        """Every applicable criterion holds."""
        return all(c.ok for c in self.criteria if c.ok is not None)

    @property
    def failed(self) -> tuple[str, ...]:
        """Names of the applicable criteria that do not hold."""
        return tuple(c.name for c in self.criteria if c.ok is False)

    @property
    def violation(self) -> float:
        """Sum of the criteria's ``Criterion.violation`` (0 for an admissible gait)."""
        return float(sum(c.violation for c in self.criteria))

    def __getitem__(self, name: str) -> Criterion:
        for c in self.criteria:
            if c.name == name:
                return c
        raise KeyError(f"{name!r} is not a criterion; valid: {', '.join(CRITERIA)}")

    def to_dict(self) -> dict:
        """Plain data: ``ok``, ``failed``, ``violation`` and ``criteria`` by name."""
        return {"ok": self.ok, "failed": list(self.failed), "violation": self.violation,
                "criteria": {c.name: c.to_dict() for c in self.criteria}}  # fmt: skip


def _point_foot(params, monitors: Mapping[str, float]) -> bool:
    model = getattr(params, "model", None)
    if model is not None:
        return model == "point-foot"
    return not any(f"flat_{s}_s" in monitors for s in _LEGS)


def _get(monitors: Mapping[str, float], key: str) -> float:
    v = monitors.get(key)
    return math.nan if v is None else float(v)


def _min_over_legs(monitors, pattern: str) -> tuple[float, str]:
    """Min of ``pattern.format(leg)`` over the legs present, and each leg's value."""
    vals = {s: _get(monitors, pattern.format(s)) for s in _LEGS}
    have = [v for v in vals.values() if math.isfinite(v)]
    text = ", ".join(f"{s} {v:.4g}" for s, v in vals.items() if math.isfinite(v)) or "absent"
    return (min(have) if have else math.nan), text


def _at_least(name, value, lo, unit, scale, what, *, strict=False) -> Criterion:
    if math.isfinite(value):
        ok = value > lo if strict else value >= lo
        msg = what
    else:
        ok, msg = False, f"{what}: no such monitor (the phase does not occur)"
    return Criterion(name, float(value), f"{'>' if strict else '>='} {lo:g} {unit}", bool(ok),
                     msg, lo=lo, scale=scale)  # fmt: skip


def _band(name, pct_by_leg: dict[str, float], band, what) -> Criterion:
    lo, hi = band
    finite = {s: v for s, v in pct_by_leg.items() if math.isfinite(v)}
    limit = f"in [{lo:g}, {hi:g}] %"
    if len(finite) < len(pct_by_leg):
        missing = ", ".join(s for s in pct_by_leg if s not in finite)
        msg = f"{what}: no such phase for leg(s) {missing}"
        return Criterion(name, math.nan, limit, False, msg, lo, hi, hi - lo)
    # the leg farthest outside the band (or nearest its edge) stands for both
    worst = max(finite, key=lambda s: max(lo - finite[s], finite[s] - hi))
    v = finite[worst]
    ok = all(lo <= u <= hi for u in finite.values())
    text = ", ".join(f"{s} {u:.2f} %" for s, u in finite.items())
    return Criterion(name, float(v), limit, ok, f"{what}: {text}", lo, hi, hi - lo)


def _na(name: str, limit: str, why: str) -> Criterion:
    return Criterion(name, math.nan, limit, None, why)


def _pushoff_angles(params, monitors) -> dict[str, float]:
    """Prescribed foot angle (deg) at toe-off per leg, ``pushoff_s`` after heel-off.

    The model's own feedforward angle (:func:`fowalk.model.equations.foot_angle`, on the
    plain-Python backend), so that the criterion follows the push-off shape the parameters
    select: with today's shape ``theta_po * smoothstep5(pushoff_s / T_po)``.
    """
    from fowalk.model.backend import build

    angle = build("python").foot_angle
    pv = params.vector()
    out = {}
    for s in _LEGS:
        d = _get(monitors, f"pushoff_{s}_s")
        out[s] = math.degrees(float(angle(d, pv)[0])) if math.isfinite(d) else math.nan
    return out


def admissibility(params, monitors: Mapping[str, float], period_s: float) -> Admissibility:
    """The admissibility criteria of a walker gait (module doc).

    Parameters
    ----------
    params : WalkerParams
        The gait's parameters (``model``, ``strict_tol_bw``, ``pushoff_angle_deg``,
        ``pushoff_duration_frac``, ``stride_time_s`` are read).
    monitors : Mapping of str to float
        The walker's ``orbit_monitors`` values (as continuation records them: name ->
        value; durations in s, forces in body weights, heights in m).
    period_s : float
        The gait's period (s): one stride.

    Returns
    -------
    Admissibility
    """
    T = float(period_s)
    point = _point_foot(params, monitors)
    tol = float(getattr(params, "strict_tol_bw", 0.0))
    out = []
    v, text = _min_over_legs(monitors, "min_toe_force_{}_bw")
    if point:
        out.append(_na("no_pulling_contact", f">= {-tol:g} BW", "a point foot has no toe"))
    else:
        out.append(_at_least("no_pulling_contact", v, -tol, "BW", 0.1,
                             f"min toe force in foot-flat (BW): {text}"))  # fmt: skip
    v, text = _min_over_legs(monitors, "min_clearance_{}_m")
    out.append(_at_least("clearance", v, 0.0, "m", 0.01, f"min swing ankle height (m): {text}"))
    v = _get(monitors, "no_flight_s")
    out.append(_at_least("no_flight", v, 0.0, "s", 0.01 * T,
                         f"shortest double support, or minus the longest flight: {v:.4g} s",
                         strict=True))  # fmt: skip
    v = _get(monitors, "double_support_s")
    v = 0.0 if not math.isfinite(v) else v  # an absent phase has zero duration
    out.append(_at_least("double_support", v, 0.0, "s", 0.01 * T,
                         f"shortest double-support interval: {v:.4g} s", strict=True))  # fmt: skip
    pct = {s: 100.0 * _get(monitors, f"flat_{s}_s") / T for s in _LEGS}
    if point:
        out.append(_na("heel_off", "in [{:g}, {:g}] %".format(*BANDS["heel_off_pct"]),
                       "a point foot has no heel-off"))  # fmt: skip
        toe = {s: 100.0 * _get(monitors, f"stance_{s}_s") / T for s in _LEGS}
        what = "lift-off (% of the stride from touchdown)"
    else:
        out.append(_band("heel_off", pct, BANDS["heel_off_pct"],
                         "heel-off (% of the stride from touchdown)"))  # fmt: skip
        toe = {s: pct[s] + 100.0 * _get(monitors, f"pushoff_{s}_s") / T for s in _LEGS}
        what = "toe-off (% of the stride from touchdown)"
    out.append(_band("toe_off", toe, BANDS["toe_off_pct"], what))
    limit = f">= pushoff_angle_deg - {PUSHOFF_ANGLE_TOL_DEG:g} deg"
    if point:
        out.append(_na("pushoff_angle", limit, "a point foot has no push-off"))
    else:
        ang = _pushoff_angles(params, monitors)
        lo = float(params.pushoff_angle_deg) - PUSHOFF_ANGLE_TOL_DEG
        have = [a for a in ang.values() if math.isfinite(a)]
        v = min(have) if len(have) == len(ang) else math.nan
        text = ", ".join(f"{s} {a:.3f}" for s, a in ang.items() if math.isfinite(a))
        what = f"prescribed foot angle at toe-off (deg): {text or 'no push-off'}"
        c = _at_least("pushoff_angle", v, lo, "deg", PUSHOFF_ANGLE_TOL_DEG, what)
        out.append(Criterion(c.name, c.value, limit, c.ok, c.message, c.lo, c.hi, c.scale))
    return Admissibility(tuple(out))


def human_measures(
    params, monitors: Mapping[str, float], period_s: float, speed_mps: float
) -> dict[str, float]:
    """Gait-cycle measures of a gait in the units of the human comparison.

    Parameters
    ----------
    params : WalkerParams
    monitors : Mapping of str to float
        As for :func:`admissibility`.
    period_s : float
        Stride time (s).
    speed_mps : float
        Mean speed (m/s).

    Returns
    -------
    dict of str to float
        ``heel_off_pct`` and ``toe_off_pct`` (% of the stride from touchdown, mean of the
        legs; heel-off nan for a point foot), ``double_support_pct`` (both double-support
        intervals of the stride, % of it: the two stance times minus the stride, exact for
        a gait without flight), ``step_length_m`` (``speed T / 2``), ``cadence_spm`` (steps
        per minute, ``120 / T``), ``pushoff_angle_at_toeoff_deg`` (mean of the legs; nan for
        a point foot).
    """
    T = float(period_s)
    point = _point_foot(params, monitors)

    def mean(vals):
        vals = list(vals)
        return float(sum(vals) / len(vals)) if vals else math.nan

    if point:
        stance = {s: _get(monitors, f"stance_{s}_s") for s in _LEGS}
        heel = math.nan
        angle = math.nan
    else:
        flat = {s: _get(monitors, f"flat_{s}_s") for s in _LEGS}
        stance = {s: flat[s] + _get(monitors, f"pushoff_{s}_s") for s in _LEGS}
        heel = 100.0 * mean(flat.values()) / T
        angle = mean(_pushoff_angles(params, monitors).values())
    return {
        "heel_off_pct": heel,
        "toe_off_pct": 100.0 * mean(stance.values()) / T,
        "double_support_pct": 100.0 * (sum(stance.values()) - T) / T,
        "step_length_m": float(speed_mps) * T / 2.0,
        "cadence_spm": 120.0 / T,
        "pushoff_angle_at_toeoff_deg": angle,
    }
