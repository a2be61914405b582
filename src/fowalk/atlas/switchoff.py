"""Does a gait survive switching foot placement off (paper Fig. 11)?

:func:`switch_off_check` runs :func:`fowalk.sweeps.switchoff.run_switch_off` from the
gait itself: ``before_s`` with feedback from the periodic orbit, then ``after_s`` with the
placement frozen at the orbit's own value and at that value -+ ``delta_m``, and a control
branch that keeps the feedback. The check passes when all three frozen branches are
still walking at the end and have settled on a steady speed (the experiment's own
criterion, :func:`fowalk.sweeps.switchoff.steady_speed`: stride speeds that repeat with a
period of 1 to 4 strides within 2e-3 m/s) at a speed within :data:`SPEED_TOL_FRAC` (10 %)
of the gait's own: the paper's walker "settles on new gaits with slightly different
speeds", and one that settles on stepping in place has not kept walking.

What "frozen at the orbit's value" holds fixed is the gait's ``fp_frozen_reading``: the
target ahead of the CoM (``fp_frozen_dx_m``), the step from the stance foot
(``fp_frozen_step_m``) or the inter-leg angle (``fp_frozen_interleg_rad``). The orbit's
values of all three (:func:`fowalk.stability.orbits.frozen_placement`) are set by
``run_switch_off`` (:func:`fowalk.sweeps.switchoff.held_placement`), so the frozen branch at
offset 0 lands the feet where the feedback did whatever the reading, and the -+ branches
move the value the reading holds (the angle by ``delta_m / leg_length_m``, ``delta_m`` at
the foot of a near-vertical leg).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field

import numpy as np

from fowalk.model.params import ParameterError
from fowalk.model.registry import model_of
from fowalk.stability.orbits import NoFeedback, Orbit, StrideFailed, find_orbit
from fowalk.sweeps.switchoff import AFTER_S, BEFORE_S, DELTA_M, DELTA_RANGE, run_switch_off

__all__ = [
    "SPEED_TOL_FRAC",
    "SwitchOffBranch",
    "SwitchOffCheck",
    "SwitchOffStatus",
    "switch_off_check",
]

#: The paper's Fig. 11: after the switch the walker "settles on new gaits with slightly
#: different speeds". A frozen branch passes when it walks on, has settled, and its steady
#: speed is within this fraction of the gait's own speed (10 %: "slightly"; a walker that
#: settles on stepping in place at about 0 m/s has not kept walking).
SPEED_TOL_FRAC = 0.1

_ERRORS = (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError, NotImplementedError)


class SwitchOffStatus(enum.Enum):
    """Outcome of the check; ``value`` is the code written to JSON."""

    PASSED = "passed"
    NOT_PASSED = "not_passed"
    NO_GAIT = "no_gait"
    FELL_BEFORE_SWITCH = "fell_before_switch"
    FAILED = "failed"

    @property
    def message(self) -> str:
        """General description (the check's ``message`` gives the particular reason)."""
        return _MESSAGES[self]


_MESSAGES = {
    SwitchOffStatus.PASSED: "all three frozen branches walk on at a steady speed near the gait's",
    SwitchOffStatus.NOT_PASSED: "a frozen branch fell, did not settle, or settled far from the "
    "gait's speed",
    SwitchOffStatus.NO_GAIT: "no periodic gait to start from",
    SwitchOffStatus.FELL_BEFORE_SWITCH: "the walk with feedback fell before the switch",
    SwitchOffStatus.FAILED: "the experiment could not be run",
}


@dataclass(frozen=True)
class SwitchOffBranch:
    """One branch after the switch.

    Attributes
    ----------
    name : str
        ``"control"``, ``"frozen"``, ``"frozen-"`` or ``"frozen+"``.
    offset_m : float
        Offset of the held placement from the orbit's value (m; nan for the control).
    walking : bool
        The run reached the end without a fall.
    settled : bool
        The stride speeds settled (:func:`~fowalk.sweeps.switchoff.steady_speed`).
    speed_mps : float
        The steady speed (settled), else the mean of the last strides (nan after a fall).
    spread_mps : float
        Spread of the last strides when not settled (0 when settled, nan after a fall).
    fell_after_s : float
        Seconds from the switch to the fall (nan if walking).
    message : str
        The run's own message.
    """

    name: str
    offset_m: float
    walking: bool
    settled: bool
    speed_mps: float
    spread_mps: float
    fell_after_s: float
    message: str

    def to_dict(self) -> dict:
        """Plain data."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class SwitchOffCheck:
    """Result of :func:`switch_off_check`.

    Attributes
    ----------
    status : SwitchOffStatus
    message : str
    frozen_reading : str
        What the frozen placement holds (module doc).
    frozen_values : dict of str to float
        The orbit's values of ``fp_frozen_dx_m``, ``fp_frozen_step_m``,
        ``fp_frozen_interleg_rad``.
    branches : tuple of SwitchOffBranch
        Control, then the frozen branches at 0, -delta, +delta (empty without a switch).
    speed_before_mps : float
        Speed of the last strides before the switch.
    speed_differences_mps : dict of str to float
        ``frozen - control``, ``frozen- - frozen`` and ``frozen+ - frozen`` (nan where a
        branch has no speed).
    before_s, after_s, delta_m : float
    report : dict
        :func:`~fowalk.sweeps.switchoff.run_switch_off`'s report (of the run at offset 0).
    """

    status: SwitchOffStatus
    message: str
    frozen_reading: str = ""
    frozen_values: dict = field(default_factory=dict)
    branches: tuple[SwitchOffBranch, ...] = ()
    speed_before_mps: float = math.nan
    speed_differences_mps: dict = field(default_factory=dict)
    before_s: float = math.nan
    after_s: float = math.nan
    delta_m: float = math.nan
    report: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """The three frozen branches walk on at a steady speed."""
        return self.status is SwitchOffStatus.PASSED

    def to_dict(self) -> dict:
        """Plain data (JSON-able with :func:`fowalk.util.jsonable`)."""
        return {"status": self.status.value, "passed": self.passed, "message": self.message,
                "frozen_reading": self.frozen_reading, "frozen_values": dict(self.frozen_values),
                "branches": [b.to_dict() for b in self.branches],
                "speed_before_mps": self.speed_before_mps,
                "speed_differences_mps": dict(self.speed_differences_mps),
                "before_s": self.before_s, "after_s": self.after_s, "delta_m": self.delta_m,
                "report": self.report}  # fmt: skip


def _orbit_of_point(pt) -> tuple[object, Orbit]:
    """The parameters and the :class:`Orbit` of an :class:`~fowalk.atlas.point.AtlasPoint`."""
    from fowalk.maps.section import Section

    prm = dataclasses.replace(pt.params(), **{pt.free: pt.free_value})
    sec_info = pt.section or {}
    if not sec_info.get("name"):
        raise RuntimeError("the point has no section")
    sec = Section.from_model(model_of(prm), sec_info["name"], prm, **sec_info.get("options", {}))
    src = dict(zip(pt.names, np.asarray(pt.x, dtype=float), strict=False))
    missing = [n for n in sec.names if n not in src and n not in sec.conserved]
    if missing:
        raise RuntimeError(f"the point's unknowns lack section coordinates {missing}")
    guess = sec.guess() if sec.conserved else None
    z = np.array([src[n] if n in src else float(guess[k]) for k, n in enumerate(sec.names)])
    # the point is a converged gait (Newton to 1e-10): its own orbit, no walk needed
    orbit = Orbit(z, sec, prm, True, 0.0, 0, float(pt.speed_mps), "atlas point",
                  return_time=float(pt.period_s))  # fmt: skip
    return prm, orbit


def _branch(b: dict, name: str, offset: float) -> SwitchOffBranch:
    st = b.get("steady") or {}
    walking = b.get("status") == "ok"
    settled = bool(st.get("settled")) if walking else False
    sp = st.get("speed_mps")
    spread = 0.0 if settled else st.get("spread_mps")
    fell = b.get("fell_after_switch_s")
    return SwitchOffBranch(
        name=name, offset_m=offset, walking=walking, settled=settled,
        speed_mps=math.nan if sp is None else float(sp),
        spread_mps=math.nan if spread is None else float(spread),
        fell_after_s=math.nan if fell is None else float(fell),
        message=str(b.get("message", "")),
    )  # fmt: skip


def _check_args(before_s, after_s, delta_m, engine) -> None:
    for name, v, valid in (("before_s", before_s, BEFORE_S), ("after_s", after_s, AFTER_S),
                           ("delta_m", delta_m, DELTA_RANGE)):  # fmt: skip
        if not (isinstance(v, int | float) and math.isfinite(v) and valid.contains(v)):
            raise ParameterError(f"{name} = {v!r} is out of range; valid range {valid}")
    if engine not in ("fast", "reference"):
        raise ParameterError(f"engine = {engine!r} is not valid; valid: fast, reference")


def switch_off_check(
    point_or_params,
    *,
    after_s: float = 60.0,
    before_s: float = 30.0,
    delta_m: float = DELTA_M,
    engine: str = "fast",
) -> SwitchOffCheck:
    """The switch-off experiment from a gait, and whether it passes (module doc).

    Parameters
    ----------
    point_or_params : AtlasPoint or WalkerParams
        The gait: an :class:`~fowalk.atlas.point.AtlasPoint` (its own orbit, at its
        ``free_value``), or parameters whose gait is found by walking into it
        (:func:`~fowalk.stability.orbits.find_orbit`; a gait that is unstable with feedback
        is not found that way: then the status is ``no_gait``).
    after_s, before_s : float
        Seconds after and before the switch.
    delta_m : float
        Offset (m) of the two nearby frozen placements.
    engine : {"fast", "reference"}

    Returns
    -------
    SwitchOffCheck
        Never raises for a failure of the experiment: see ``status``.

    Raises
    ------
    ParameterError
        A duration, offset or engine out of range, or parameters without feedback.
    """
    _check_args(before_s, after_s, delta_m, engine)
    common = dict(before_s=float(before_s), after_s=float(after_s), delta_m=float(delta_m))
    is_point = hasattr(point_or_params, "status") and hasattr(point_or_params, "names")
    if not is_point and not getattr(point_or_params, "fp_feedback", False):
        raise ParameterError("fp_feedback = false: the experiment starts with feedback on")
    try:
        if is_point:
            if not point_or_params.ok:
                return SwitchOffCheck(SwitchOffStatus.NO_GAIT,
                                      f"the point has no gait: {point_or_params.message}",
                                      **common)  # fmt: skip
            prm, orbit = _orbit_of_point(point_or_params)
        else:
            prm = point_or_params
            orbit = find_orbit(prm, engine=engine)
            if not orbit.converged:
                return SwitchOffCheck(SwitchOffStatus.NO_GAIT, f"no gait found by walking: "
                                      f"{orbit.message}", **common)  # fmt: skip
        return _run(prm, orbit, engine=engine, **common)
    except (StrideFailed, NoFeedback) as exc:
        return SwitchOffCheck(SwitchOffStatus.NO_GAIT, str(exc), **common)
    except _ERRORS as exc:
        return SwitchOffCheck(SwitchOffStatus.FAILED, f"{type(exc).__name__}: {exc}", **common)


def _run(prm, orbit: Orbit, *, before_s, after_s, delta_m, engine) -> SwitchOffCheck:
    common = dict(before_s=before_s, after_s=after_s, delta_m=delta_m)
    rep, _ = run_switch_off(prm, start="orbit", orbit=orbit, engine=engine, before_s=before_s,
                            after_s=after_s, delta_m=delta_m)  # fmt: skip
    reading = str(getattr(prm, "fp_frozen_reading", "com"))
    values = (rep.get("orbit") or {}).get("frozen_values") or {}
    base = dict(frozen_reading=reading, frozen_values=values, report=rep, **common)
    if rep.get("status") == "no_orbit":
        return SwitchOffCheck(SwitchOffStatus.NO_GAIT, "no orbit", **base)
    before = (rep.get("before") or {}).get("speed_last_strides_mps") or {}
    base["speed_before_mps"] = float(before.get("speed_mps") or math.nan)
    if rep.get("status") == "fell_before_switch":
        msg = (f"fell {rep.get('fell_at_s', math.nan):.3g} s into the walk before the switch: "
               f"{rep['before']['message']}")  # fmt: skip
        return SwitchOffCheck(SwitchOffStatus.FELL_BEFORE_SWITCH, msg, **base)
    rows = rep["branches"]  # control, frozen 0, -delta, +delta (run_switch_off's order)
    minus, plus = rows[2], rows[3]
    branches = (_branch(rows[0], "control", math.nan), _branch(rows[1], "frozen", 0.0),
                _branch(minus, "frozen-", -delta_m), _branch(plus, "frozen+", delta_m))  # fmt: skip
    sp = {b.name: b.speed_mps if b.walking else math.nan for b in branches}
    diffs = {"frozen - control": sp["frozen"] - sp["control"],
             "frozen- - frozen": sp["frozen-"] - sp["frozen"],
             "frozen+ - frozen": sp["frozen+"] - sp["frozen"]}  # fmt: skip
    ref = base["speed_before_mps"]

    def why_not(b: SwitchOffBranch) -> str | None:
        if not b.walking:
            return f"{b.name}: fell {b.fell_after_s:.3g} s after the switch"
        if not b.settled:
            return (f"{b.name}: not settled (last strides {b.speed_mps:.4g} m/s, "
                    f"spread {b.spread_mps:.3g})")  # fmt: skip
        if not abs(b.speed_mps - ref) <= SPEED_TOL_FRAC * ref:
            return (f"{b.name}: settled at {b.speed_mps:.4g} m/s, not within "
                    f"{100 * SPEED_TOL_FRAC:g} % of the gait's {ref:.4g} m/s (stepping in "
                    "place or another gait, not walking on)")  # fmt: skip
        return None

    bad = [w for w in map(why_not, branches[1:]) if w is not None]
    if bad:
        return SwitchOffCheck(SwitchOffStatus.NOT_PASSED, "; ".join(bad), branches=branches,
                              speed_differences_mps=diffs, **base)  # fmt: skip
    msg = ", ".join(f"{b.name} {b.speed_mps:.4f}" for b in branches) + " m/s"
    return SwitchOffCheck(SwitchOffStatus.PASSED, f"steady after the switch: {msg}",
                          branches=branches, speed_differences_mps=diffs, **base)  # fmt: skip
