"""Periodic gaits as fixed points of the return map: Newton on ``P(z) - z``.

The orbit problem is the residual ``r(z) = P(z) - z`` that must vanish; Newton uses a
central finite-difference Jacobian of ``P``. :func:`frozen_placement` turns an orbit's
foot placement into a constant, which gives the same orbit under a different map (foot
placement without feedback).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .backend import build
from .equations import S
from .hybrid import midstride_state
from .params import WalkerParams
from .returnmap import crossing_index, stride_map
from .section import Section, strobe_section
from .simulate import simulate

__all__ = ["Orbit", "find_orbit", "frozen_placement", "initial_guess", "map_jacobian"]

_py = build("python")


@dataclass(frozen=True)
class Orbit:
    """A periodic gait: fixed point ``z`` of the stride map on ``section``."""

    z: np.ndarray
    section: Section
    params: WalkerParams
    converged: bool
    residual: float  # max |P(z) - z|
    iterations: int
    speed_mps: float
    message: str

    @property
    def period_s(self) -> float:
        return self.section.period

    def to_dict(self) -> dict:
        return {
            "converged": self.converged,
            "residual": self.residual,
            "iterations": self.iterations,
            "mean_speed": self.speed_mps,
            "period": self.period_s,
            "section": {
                "names": list(self.section.names),
                "units": list(self.section.units),
                "phase": self.section.phase,
                "fixed_point": [float(v) for v in self.z],
            },
            "message": self.message,
        }


def initial_guess(
    params: WalkerParams,
    section: Section,
    *,
    start: str = "auto",
    duration: float = 60.0,
    rtol: float = 1e-9,
) -> np.ndarray:
    """Section state after walking ``duration`` s from standing (or from mid-stride).

    The standing start is the documented start-up of ``docs/model.md``; its end state is
    the steady gait the orbit solver refines. ``start="auto"`` tries standing, then the
    mid-stride start of :func:`fowalk.hybrid.midstride_state`.
    """
    if start == "auto":
        try:
            return initial_guess(params, section, start="standing", duration=duration, rtol=rtol)
        except RuntimeError:
            return initial_guess(params, section, start="midstride", duration=duration, rtol=rtol)
    if start == "standing":
        t0, y0, c0 = 0.0, None, None
    elif start == "midstride":
        t0, y0, c0 = midstride_state(params)
    else:
        raise ValueError(f"start = {start!r} is not valid; choose standing or midstride")
    n = max(crossing_index(params), int(np.ceil((t0 + duration) / section.period)))
    r = simulate(params, y0, c0, t0=t0, duration=section.time(n) - t0, rtol=rtol, atol=rtol)
    if not r.ok or r.contacts_final != tuple(section.contacts):
        raise RuntimeError(
            f"no initial guess: walking from the {start} start ended with {r.status.value} "
            f"({r.message}) in contacts {r.contacts_final}"
        )
    return section.from_state(r.y_final)


def map_jacobian(
    z: np.ndarray,
    params: WalkerParams,
    section: Section,
    *,
    step: float = 1e-6,
    engine: str = "reference",
    rtol: float = 1e-11,
) -> np.ndarray:
    """Central finite-difference Jacobian ``dP/dz`` (shape ``(dim, dim)``)."""
    n = section.dim
    J = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = step
        fp = stride_map(z + e, params, section, engine=engine, rtol=rtol)
        fm = stride_map(z - e, params, section, engine=engine, rtol=rtol)
        if not (fp.ok and fm.ok):
            raise RuntimeError(f"stride failed while differentiating along {section.names[j]}")
        J[:, j] = (fp.z - fm.z) / (2 * step)
    return J


def find_orbit(
    params: WalkerParams,
    section: Section | None = None,
    z0: np.ndarray | None = None,
    *,
    tol: float = 1e-10,
    max_iter: int = 15,
    step: float = 1e-6,
    engine: str = "reference",
    rtol: float = 1e-11,
) -> Orbit:
    """Newton's method on ``P(z) - z`` with a finite-difference Jacobian.

    Parameters
    ----------
    params : WalkerParams
    section : Section, optional (default: stroboscopic at phase 0.3)
    z0 : ndarray, optional (default: :func:`initial_guess`)
    tol : float
        Convergence when ``max |P(z) - z| <= tol``.
    """
    section = strobe_section(params) if section is None else section
    z = initial_guess(params, section) if z0 is None else np.array(z0, dtype=float)
    res = np.inf
    for it in range(max_iter + 1):
        m = stride_map(z, params, section, engine=engine, rtol=rtol)
        if not m.ok:
            return Orbit(
                z, section, params, False, np.inf, it, np.nan, f"stride failed: {m.message}"
            )
        r = m.z - z
        res = float(np.max(np.abs(r)))
        if res <= tol:
            return Orbit(z, section, params, True, res, it, m.speed_mps, "converged")
        if it == max_iter:
            break
        J = map_jacobian(z, params, section, step=step, engine=engine, rtol=rtol)
        dz = np.linalg.lstsq(J - np.eye(section.dim), -r, rcond=None)[0]
        # backtracking: accept the first step that reduces the residual
        lam = 1.0
        for _ in range(6):
            trial = stride_map(z + lam * dz, params, section, engine=engine, rtol=rtol)
            if trial.ok and np.max(np.abs(trial.z - (z + lam * dz))) < res:
                break
            lam *= 0.5
        z = z + lam * dz
    return Orbit(z, section, params, False, res, max_iter, np.nan, f"no convergence: {res:.2e}")


def frozen_placement(orbit: Orbit, *, rtol: float = 1e-11) -> tuple[WalkerParams, dict]:
    """Parameters with foot placement frozen at the orbit's own touchdown value.

    The placement law is evaluated at each touchdown of one stride of the orbit; the
    frozen target is their mean (the two legs' values differ only by the orbit's
    asymmetry, returned in ``info``). The orbit is unchanged: the massless swing leg
    only matters where it lands.
    """
    p = orbit.params
    m = stride_map(orbit.z, p, orbit.section, rtol=rtol, keep=True)
    pv = p.vector()
    vals = {}
    for e in m.result.events:
        if e.name == "touchdown":
            vals["lr"[e.leg]] = float(_py.placement_target(e.t, e.y_before, pv))
    dx = float(np.mean(list(vals.values())))
    info = {
        "touchdown_dx_m": vals,
        "frozen_dx_m": dx,
        "asymmetry_m": float(np.ptp(list(vals.values()))),
    }
    return dataclasses.replace(p, fp_feedback=False, fp_frozen_dx_m=dx), info


def orbit_speed(orbit: Orbit) -> float:
    """Mean forward speed (m/s) over one period."""
    y0 = orbit.section.to_state(orbit.z)
    return orbit.speed_mps if np.isfinite(orbit.speed_mps) else float(y0[S.VX])


def design_gait(
    params: WalkerParams,
    free: str,
    target_speed_mps: float,
    section: Section | None = None,
    z0: np.ndarray | None = None,
    *,
    tol: float = 1e-10,
    max_iter: int = 12,
    step: float = 1e-6,
    engine: str = "reference",
    rtol: float = 1e-11,
) -> tuple[Orbit, float]:
    """Free one parameter and add one condition: the orbit whose mean speed is the target.

    Newton on the augmented residual ``[P(z; c) - z, v(z; c) - v_target]`` in the unknowns
    ``(z, c)``, with ``c`` the float field ``free`` of :class:`WalkerParams` (for example
    ``fp_offset_m``) and a central finite-difference Jacobian.

    Returns
    -------
    orbit : Orbit
        The periodic gait at the designed parameters (``orbit.params``).
    value : float
        The designed value of ``free``.
    """
    if free not in {f.name for f in dataclasses.fields(WalkerParams)}:
        raise ValueError(f"free = {free!r} is not a parameter of WalkerParams")
    section = strobe_section(params) if section is None else section
    z = initial_guess(params, section) if z0 is None else np.array(z0, dtype=float)
    c = float(getattr(params, free))
    n = section.dim

    def residual(zc: np.ndarray) -> np.ndarray:
        p = dataclasses.replace(params, **{free: float(zc[n])})
        m = stride_map(zc[:n], p, section, engine=engine, rtol=rtol)
        if not m.ok:
            raise RuntimeError(f"stride failed during gait design: {m.message}")
        return np.append(m.z - zc[:n], m.speed_mps - target_speed_mps)

    zc = np.append(z, c)
    res = np.inf
    it = 0
    for it in range(max_iter + 1):  # noqa: B007 (it is reported)
        r = residual(zc)
        res = float(np.max(np.abs(r)))
        if res <= tol:
            break
        J = np.empty((n + 1, n + 1))
        for j in range(n + 1):
            e = np.zeros(n + 1)
            e[j] = step
            J[:, j] = (residual(zc + e) - residual(zc - e)) / (2 * step)
        zc = zc - np.linalg.solve(J, r)
    p = dataclasses.replace(params, **{free: float(zc[n])})
    m = stride_map(zc[:n], p, section, engine=engine, rtol=rtol)
    ok = res <= tol
    orbit = Orbit(
        zc[:n], section, p, ok, float(np.max(np.abs(m.z - zc[:n]))), it, m.speed_mps,
        "converged" if ok else f"no convergence: {res:.2e}",
    )  # fmt: skip
    return orbit, float(zc[n])
