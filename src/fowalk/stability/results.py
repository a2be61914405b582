"""Result types of the stability layer: one for every multiplier method, one verdict.

:class:`MultiplierResult` is what every method of :data:`fowalk.stability.METHODS` returns,
with a :class:`Status`; a method that fails returns a result with its failure status and
the reason in ``message`` (no multipliers), never an exception.

:class:`StabilityVerdict` (from :func:`verdict`) is the one answer to "is this gait
stable": which multipliers are structural and why, the largest other modulus, ``stable``
and the margin. Structural multipliers are fixed by the model's structure, not by the gait:

* the energy multiplier 1 on a section with an energy coordinate (the conservative bslip
  on its apex section): the orbits form a one-parameter family in energy, and the energy
  row of ``DP`` is the unit row, so exactly one multiplier is 1 (the one nearest 1);
* exact zeros from dimension-reducing resets: a reset that sets a coordinate to a value
  independent of the state (the stride resets both legs' clock timers) removes that
  direction from the image of ``DP``, so ``DP`` has a zero multiplier per removed
  direction. Numerically they are zero to the method's accuracy: below
  :data:`ZERO_TOL` a multiplier is counted as a structural zero.

:func:`pairing_distance` compares two multiplier sets by optimal pairing.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = [
    "ENERGY_REASON",
    "ZERO_REASON",
    "ZERO_TOL",
    "MultiplierResult",
    "StabilityVerdict",
    "Status",
    "pairing_distance",
    "verdict",
]

#: A multiplier of modulus below this is a structural zero. The finite-difference Jacobian
#: resolves the exact zeros of the presets to 1e-8 .. 2e-7 (measured: 5.7e-9 on case 1,
#: 1.7e-7 on case 3 with feedback, fast engine), the saltation product and the shooting
#: sensitivities to 1e-10; the smallest non-structural modulus of the presets is 6e-2.
ZERO_TOL = 1e-6
ENERGY_REASON = "energy multiplier 1: the orbits form a family in the free energy coordinate"
ZERO_REASON = "exact zero: a reset sets a coordinate independently of the state"


class Status(enum.Enum):
    """Outcome of a multiplier method; ``value`` is the code written to JSON.

    :attr:`message` is the general description; the result's own ``message`` gives the
    reason of the particular failure.
    """

    SUCCESS = "success"
    STRIDE_FAILED = "stride_failed"
    ROOTFINDER_FAILED = "rootfinder_failed"
    SALTATION_UNDEFINED = "saltation_undefined"
    INTEGRATION_FAILED = "integration_failed"
    NOT_AVAILABLE = "not_available"

    @property
    def message(self) -> str:
        """General description of the status."""
        return _MESSAGES[self]

    @property
    def ok(self) -> bool:
        """True for :attr:`SUCCESS`."""
        return self is Status.SUCCESS


_MESSAGES = {
    Status.SUCCESS: "the multipliers were computed",
    Status.STRIDE_FAILED: "a stride of the return map did not return to the section",
    Status.ROOTFINDER_FAILED: "a CasADi rootfinder did not converge",
    Status.SALTATION_UNDEFINED: "an event is not a transversal crossing: no saltation matrix",
    Status.INTEGRATION_FAILED: "the variational or sensitivity integration failed",
    Status.NOT_AVAILABLE: "the method is not formulated for this orbit or section",
}


def _sorted_eigs(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (sorted by decreasing modulus, stable order) and eigenvector columns."""
    w, v = np.linalg.eig(J)
    order = np.argsort(-np.abs(w), kind="stable")
    return w[order], v[:, order]


def pairing_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance between two multiplier sets under their optimal pairing.

    The pairing is the one-to-one assignment of ``a`` to ``b`` whose largest distance
    ``|a_i - b_j|`` is smallest (the bottleneck assignment); the result is that distance.
    It is found as the smallest entry ``t`` of the cost matrix for which the assignment
    problem with costs ``|a_i - b_j| > t`` (:func:`scipy.optimize.linear_sum_assignment`)
    has a zero-cost solution. Being a minimum over all pairings, it is symmetric, zero for
    two orderings of one set and independent of the order of either set, ties included.

    Parameters
    ----------
    a, b : array_like of complex, shape (n,)

    Returns
    -------
    float
        ``inf`` if the sets differ in size; 0 for two empty sets.
    """
    a = np.asarray(a, dtype=complex).ravel()
    b = np.asarray(b, dtype=complex).ravel()
    if a.size != b.size:
        return float("inf")
    if a.size == 0:
        return 0.0
    cost = np.abs(a[:, None] - b[None, :])
    levels = np.unique(cost)
    lo, hi = 0, levels.size - 1  # levels[hi] (the largest entry) is always feasible
    while lo < hi:
        mid = (lo + hi) // 2
        over = cost > levels[mid]
        i, j = linear_sum_assignment(over)
        if over[i, j].any():
            lo = mid + 1
        else:
            hi = mid
    return float(levels[lo])


@dataclass(frozen=True)
class StabilityVerdict:
    """Stability of one multiplier set on one section (module doc).

    Attributes
    ----------
    multipliers : ndarray of complex, shape (dim,)
    structural : tuple of (int, str)
        Index into ``multipliers`` and reason of each structural multiplier.
    max_modulus : float
        Largest modulus of all multipliers.
    max_nonstructural_modulus : float
        Largest modulus of the others (0 if all are structural).
    stable : bool
        ``max_nonstructural_modulus < 1``.
    margin : float
        ``1 - max_nonstructural_modulus`` (negative: unstable).
    """

    multipliers: np.ndarray
    structural: tuple[tuple[int, str], ...]
    max_modulus: float
    max_nonstructural_modulus: float
    stable: bool
    margin: float

    def to_dict(self) -> dict:
        """JSON-able form: multipliers as ``[re, im]`` pairs, structural with values."""
        pair = [[float(m.real), float(m.imag)] for m in self.multipliers]
        return {
            "max_modulus": self.max_modulus,
            "max_nonstructural_modulus": self.max_nonstructural_modulus,
            "stable": self.stable,
            "margin": self.margin,
            "structural": [
                {"index": i, "multiplier": pair[i], "reason": why} for i, why in self.structural
            ],
        }


def verdict(multipliers: np.ndarray, section, *, zero_tol: float = ZERO_TOL) -> StabilityVerdict:
    """The stability verdict of ``multipliers`` on ``section`` (module doc).

    Parameters
    ----------
    multipliers : array_like of complex, shape (dim,)
    section : Section
        Its ``conserved`` coordinates (a first integral: the bslip apex energy) give a
        structural multiplier 1.
    zero_tol : float
        Moduli below it are structural zeros (:data:`ZERO_TOL`).

    Returns
    -------
    StabilityVerdict
    """
    mults = np.asarray(multipliers, dtype=complex).ravel()
    mods = np.abs(mults)
    structural: list[tuple[int, str]] = []
    if tuple(getattr(section, "conserved", ())) and mults.size:
        structural.append((int(np.argmin(np.abs(mults - 1.0))), ENERGY_REASON))
    taken = {i for i, _ in structural}
    structural += [(int(i), ZERO_REASON) for i in np.flatnonzero(mods < zero_tol) if i not in taken]
    structural.sort()
    rest = np.delete(mods, [i for i, _ in structural])
    top = float(rest.max()) if rest.size else 0.0
    return StabilityVerdict(
        mults, tuple(structural), float(mods.max()) if mods.size else 0.0, top, top < 1.0, 1.0 - top
    )


@dataclass(frozen=True)
class MultiplierResult:
    """Floquet multipliers of one map at one orbit, from one method.

    Attributes
    ----------
    method : str
        Key of :data:`fowalk.stability.METHODS`.
    status : Status
    message : str
        ``"success"`` or the reason of the failure.
    multipliers : ndarray of complex, shape (dim,) or (0,)
        Sorted by decreasing modulus; empty when the method failed.
    eigenvectors : ndarray of complex, shape (dim, dim) or (0, 0)
        Columns; rows are section coordinates.
    jacobian : ndarray, shape (dim, dim) or (0, 0)
        ``DP``, the stride map's Jacobian on the section.
    names : tuple of str
        Section coordinate names.
    section : Section or None
        The section ``DP`` is taken on (decides the structural multipliers).
    feedback : bool
        Foot-placement feedback on, or frozen at the orbit's touchdown value.
    step, step_study, spread
        Finite differences only: the chosen step, ``step -> max modulus`` and the largest
        change between neighbouring steps (0, ``{}`` and 0 for the other methods).
    info : dict
        Method details (timing, tolerances, frozen placement, ...).
    factors : SaltationFactors or None
        Saltation method only: the factors of the monodromy product.
    """

    method: str
    status: Status
    message: str
    multipliers: np.ndarray
    eigenvectors: np.ndarray
    jacobian: np.ndarray
    names: tuple[str, ...]
    section: object
    feedback: bool
    step: float = 0.0
    step_study: dict = field(default_factory=dict)
    spread: float = 0.0
    info: dict = field(default_factory=dict)
    factors: object = field(default=None, repr=False)

    @classmethod
    def from_jacobian(cls, method: str, DP: np.ndarray, section, feedback: bool,
                      **kw) -> MultiplierResult:  # fmt: skip
        """A successful result from ``DP`` (shape ``(dim, dim)``); ``kw`` as the fields."""
        w, v = _sorted_eigs(np.asarray(DP, dtype=float))
        return cls(method, Status.SUCCESS, "success", w, v, np.asarray(DP), tuple(section.names),
                   section, feedback, **kw)  # fmt: skip

    @classmethod
    def failure(cls, method: str, status: Status, message: str, section, feedback: bool,
                **kw) -> MultiplierResult:  # fmt: skip
        """A failed result: no multipliers, ``status`` and the reason ``message``."""
        names = tuple(section.names) if section is not None else ()
        e = np.zeros((0, 0))
        return cls(method, status, message, np.zeros(0, complex), e.astype(complex), e, names,
                   section, feedback, **kw)  # fmt: skip

    @property
    def ok(self) -> bool:
        """True if the method succeeded."""
        return self.status.ok

    @property
    def max_modulus(self) -> float:
        """Largest multiplier modulus (``nan`` if the method failed)."""
        return float(np.max(np.abs(self.multipliers))) if self.ok else float("nan")

    @property
    def verdict(self) -> StabilityVerdict | None:
        """:func:`verdict` of the multipliers on the section (None if the method failed)."""
        return verdict(self.multipliers, self.section) if self.ok else None

    @property
    def stable(self) -> bool | None:
        """``verdict.stable`` (None if the method failed)."""
        v = self.verdict
        return None if v is None else v.stable

    def dominant_direction(self, k: int = 0) -> dict[str, float]:
        """The ``k``-th eigenvector, normalised, by section coordinate name."""
        v = self.eigenvectors[:, k]
        v = v / v[np.argmax(np.abs(v))]
        return {n: float(np.real(c)) for n, c in zip(self.names, v, strict=True)}

    def summary(self) -> dict:
        """Status, message, multipliers (``[re, im]`` pairs) and the verdict, for JSON."""
        pairs = [[float(m.real), float(m.imag)] for m in self.multipliers]
        out = {"method": self.method, "status": self.status.value, "message": self.message,
               "multipliers": pairs}  # fmt: skip
        if self.ok:
            out["stability"] = self.verdict.to_dict()
        return out

    def to_dict(self) -> dict:
        """Everything a report needs, JSON-able (``fd_*`` keys: finite differences)."""
        if not self.ok:
            return {"feedback": self.feedback, **self.summary(), **self.info}
        v = self.verdict
        return {
            "feedback": self.feedback,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
            "max_modulus": self.max_modulus,
            "stable": v.stable,
            "fd_step": self.step,
            "fd_spread": self.spread,
            "step_study": {f"{k:.0e}": s for k, s in self.step_study.items()},
            "dominant_eigenvector": self.dominant_direction(),
            **self.info,
            "stability": v.to_dict(),
        }
