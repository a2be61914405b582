"""Agreement between the multiplier methods at one orbit.

The three methods of :data:`fowalk.stability.METHODS` are independent computations of
the same Jacobian ``DP``, for any model of :mod:`fowalk.model.interface`: finite
differences of the stride map (with a step study), the explicit product of flow Jacobians
and saltation matrices, and CasADi sensitivities of the multiple-shooting map (implicit
differentiation of the event conditions). Their multiplier sets are compared by optimal
pairing (:func:`fowalk.stability.results.pairing_distance`) over the methods that
succeeded (a method that cannot run for a model, e.g. a hook without a CasADi form, is a
failed result with its reason, and the others are still compared). Two checks of the
orbit itself come with it: the multiple-shooting fixed point against Newton's (wherever
shooting runs), and on the walker's touchdown section the nonzero multipliers of the same
gait on the strobe section.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from fowalk.stability.methods import METHODS, multipliers
from fowalk.stability.orbits import Orbit
from fowalk.stability.results import ZERO_TOL, MultiplierResult, pairing_distance

__all__ = ["MethodAgreement", "method_agreement"]

#: Descriptions of the methods, for reports.
DESCRIPTIONS = {
    "fd": "finite differences",
    "saltation": "saltation product",
    "shooting": "multiple shooting (CasADi)",
}


@dataclass(frozen=True)
class MethodAgreement:
    """All methods' multipliers at one orbit and how far they agree.

    Attributes
    ----------
    feedback : bool
    results : dict of str to MultiplierResult
        One per key of :data:`fowalk.stability.METHODS`, failures included.
    pairs : dict of str to float
        ``"a_vs_b"`` -> :func:`~fowalk.stability.results.pairing_distance` of the
        multipliers of methods ``a`` and ``b``, for every pair of methods that succeeded.
    checks : dict
        ``fd_step_spread``; ``shooting_vs_newton_fixed_point`` (max abs difference of the
        section coordinates) and ``shooting_residuals`` on a strobe section;
        ``event_vs_strobe_nonzero`` and ``nonzero_count`` on a touchdown section.
    """

    feedback: bool
    results: dict = field(default_factory=dict)
    pairs: dict = field(default_factory=dict)
    checks: dict = field(default_factory=dict)

    @property
    def succeeded(self) -> tuple[str, ...]:
        """Names of the methods that succeeded."""
        return tuple(k for k, r in self.results.items() if r.ok)

    @property
    def max_difference(self) -> float | None:
        """Largest pairing distance between two methods (None with fewer than two)."""
        return max(self.pairs.values()) if self.pairs else None

    def to_dict(self) -> dict:
        """``methods`` (per method: status, message, multipliers, verdict),
        ``method_agreement`` (:attr:`max_difference`), ``agreement_detail``."""
        detail = {**{k: v for k, v in self.checks.items() if k != "shooting_residuals"},
                  **self.pairs}  # fmt: skip
        for name, r in self.results.items():
            if not r.ok:
                detail[name] = f"{r.status.value}: {r.message}"
        out = {
            "methods": {
                k: {"description": DESCRIPTIONS.get(k, k), **r.summary()}
                for k, r in self.results.items()
            },
            "methods_succeeded": list(self.succeeded),
            "method_agreement": self.max_difference,
            "agreement_detail": detail,
        }
        if "shooting_residuals" in self.checks:
            out["shooting_residuals"] = self.checks["shooting_residuals"]
        return out


def method_agreement(
    orbit: Orbit,
    *,
    feedback: bool = True,
    engine: str = "fast",
    fixed_point: bool = True,
    results: dict[str, MultiplierResult] | None = None,
) -> MethodAgreement:
    """Run every method of :data:`fowalk.stability.METHODS` at ``orbit`` and compare them.

    Parameters
    ----------
    orbit : Orbit
        A converged periodic gait.
    feedback : bool
        The model's feedback on, or frozen at its values along the orbit (the walker: foot
        placement at the orbit's touchdown value).
    engine : str
        Engine of the finite-difference strides (:data:`fowalk.sim.api.ENGINES`).
    fixed_point : bool
        Also solve the multiple-shooting orbit problem and compare its fixed point with
        ``orbit.z`` (strobe sections), or the touchdown-section multipliers with those of
        the same gait on the strobe section.
    results : dict of str to MultiplierResult, optional
        Results already computed (by method name); the others are computed.

    Returns
    -------
    MethodAgreement
    """
    res = dict(results or {})
    for name in METHODS:
        if name not in res:
            opts = {"engine": engine} if name == "fd" else {}
            res[name] = multipliers(orbit, method=name, feedback=feedback, **opts)
    res = {k: res[k] for k in METHODS}
    ok = [k for k in METHODS if res[k].ok]
    pairs = {f"{a}_vs_{b}": pairing_distance(res[a].multipliers, res[b].multipliers)
             for a, b in itertools.combinations(ok, 2)}  # fmt: skip
    fd = res.get("fd")
    checks: dict = {"fd_step_spread": fd.spread if fd is not None and fd.ok else None}
    if fixed_point:
        checks.update(_orbit_checks(orbit, feedback, res))
    return MethodAgreement(feedback, res, pairs, checks)


def _orbit_checks(orbit: Orbit, feedback: bool, res: dict) -> dict:
    """The orbit checks of :func:`method_agreement` (module doc)."""
    from fowalk.stability import shooting
    from fowalk.stability.orbits import on_section

    out: dict = {}
    if res["shooting"].ok:
        # the multiple-shooting fixed point (strobe, or an event section of a model that
        # does not read the clock) against the orbit's
        sol = shooting.solve(shooting.ShootingProblem(orbit))
        out["shooting_vs_newton_fixed_point"] = float(np.max(np.abs(sol.z - orbit.z)))
        out["shooting_residuals"] = sol.residuals
        if not sol.converged:
            out["shooting_solve"] = sol.message
    if getattr(orbit.section, "kind", None) == "touchdown" and res["saltation"].ok:
        from fowalk.maps.section import strobe_section

        # the same gait on the strobe: its nonzero multipliers must be the same
        try:
            other = on_section(orbit, strobe_section(orbit.params))
        except (RuntimeError, ValueError) as exc:  # the gait does not reach the strobe
            out["event_vs_strobe_nonzero"] = f"no strobe crossing: {exc}"
            return out
        h = multipliers(other, method="saltation", feedback=feedback)
        if h.ok:
            a, b = (m[np.abs(m) > ZERO_TOL] for m in (res["saltation"].multipliers, h.multipliers))
            out["event_vs_strobe_nonzero"] = pairing_distance(a, b)
            out["nonzero_count"] = {"touchdown": int(a.size), "strobe": int(b.size)}
        else:
            out["event_vs_strobe_nonzero"] = f"{h.status.value}: {h.message}"
    return out
