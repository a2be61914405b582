"""Uneven ground: a sequence of flat, horizontal footholds, or a terrain function.

Foothold 0 is the start ground (height 0; every foot in contact at the start stands on
it). The k-th foot landing after the start (k = 1, 2, ...) lands on foothold k, of height
``z_k`` (m, absolute, positive up); beyond the end of a finite profile the ground stays at
its last height. Flat ground is ``z_k = 0`` for all k, and the engines treat it as no
ground at all (the parameter vector is not touched, every number is bit-identical).

A terrain ``z = f(x)`` is also accepted: the height of foothold k is f at the x where that
foot lands (:attr:`fowalk.model.interface.Model.foothold_x`), found by iteration at each
landing (docs/model.md "Uneven ground"). The compiled engine takes a terrain only as a
piecewise-linear table (:meth:`Ground.from_profile`, evaluated with ``np.interp``); a plain
Python callable runs in the reference engine.

Why footholds rather than a height field: the models' feet are points or rigid flat feet
whose contact is a guard on one height; a foothold per landing keeps each stance phase on
level ground (the equations are unchanged) while the step-to-step height changes are the
disturbance that the gait sensitivity norm and the first-passage times measure (Hobbelen &
Wisse 2007; Byl & Tedrake 2009).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from fowalk.model.interface import Model, ModelError

__all__ = ["Ground", "GroundError", "as_ground", "gaussian_heights"]


class GroundError(ValueError):
    """A ground profile is not valid; the message names the field, the value and the valid
    range."""


def _heights(h: Any, field: str = "ground") -> np.ndarray:
    try:
        a = np.array(h, dtype=float)
    except (TypeError, ValueError):
        raise GroundError(
            f"{field} = {h!r} is not valid; expected a 1-D array of finite foothold heights (m)"
        ) from None
    if a.ndim != 1:
        raise GroundError(f"{field} has shape {a.shape}; expected (M,) foothold heights (m)")
    if not np.all(np.isfinite(a)):
        bad = float(a[~np.isfinite(a)][0])
        raise GroundError(f"{field} holds {bad!r}; foothold heights must be finite (m)")
    a.setflags(write=False)
    return a


def _sigma(sigma: Any) -> float:
    try:
        s = float(sigma)
    except (TypeError, ValueError):
        s = math.nan
    if not (math.isfinite(s) and s >= 0.0):
        raise GroundError(f"sigma = {sigma!r} is not valid; expected a finite value >= 0 (m)")
    return s


def _count(n: Any, field: str) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or int(n) < 0:
        raise GroundError(f"{field} = {n!r} is not valid; expected an integer >= 0")
    return int(n)


@dataclass(frozen=True, eq=False)
class Ground:
    """A ground profile: foothold heights, or a terrain function.

    Attributes
    ----------
    heights : ndarray, shape (M,), or None
        Foothold heights ``z_1 .. z_M`` (m, absolute, positive up; foothold 0, the start
        ground, is at 0; beyond ``z_M`` the ground stays at ``z_M``). None for a terrain.
    terrain : callable or None
        ``f(x) -> z`` (m): the height of the foothold a foot lands on at ``x``.
    table : tuple of two ndarray, or None
        ``(xs, zs)``, shape (L,) each, ``xs`` increasing: the piecewise-linear terrain of
        :meth:`from_profile` (``terrain`` is then ``np.interp(x, xs, zs)``; constant beyond
        the ends); the compiled engine needs it.

    Compared by identity (it holds arrays).
    """

    heights: np.ndarray | None
    terrain: Callable[[float], float] | None = None
    table: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def flat(cls) -> Ground:
        """Flat ground (no foothold above or below 0)."""
        return cls(_heights(np.zeros(0)))

    @classmethod
    def steps(cls, heights: Any) -> Ground:
        """Footholds of heights ``z_1 .. z_M`` (m; array-like, finite, 1-D)."""
        return cls(_heights(heights))

    @classmethod
    def gaussian(cls, sigma: float, n: int, *, seed: int, walker: int = 0) -> Ground:
        """``n`` footholds of iid heights ``N(0, sigma^2)`` (m).

        Drawn from ``np.random.default_rng(np.random.SeedSequence(seed,
        spawn_key=(walker,)))``: walker ``i``'s heights depend only on ``seed`` and ``i``,
        not on how many walkers run or in which order.
        """
        s = _sigma(sigma)
        n = _count(n, "n")
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(walker),)))
        return cls(_heights(s * rng.standard_normal(n)))

    @classmethod
    def from_function(cls, f: Callable[[float], float]) -> Ground:
        """A terrain ``z = f(x)`` (m of m). Runs in the reference engine; the compiled one
        needs :meth:`from_profile`."""
        if not callable(f):
            raise GroundError(f"ground = {f!r} is not valid; expected a function z = f(x)")
        return cls(None, f)

    @classmethod
    def from_profile(cls, xs: Any, zs: Any) -> Ground:
        """A piecewise-linear terrain through the points ``(xs, zs)`` (m; ``xs`` strictly
        increasing, both finite, 1-D, of one length >= 1), constant beyond its ends. Both
        engines run it (the compiled one evaluates ``np.interp`` on the table)."""
        x = _heights(xs, "ground.xs")
        z = _heights(zs, "ground.zs")
        if x.shape != z.shape or x.size == 0:
            raise GroundError(
                f"ground.xs has shape {x.shape} and ground.zs {z.shape}; expected one shape "
                "(L,) with L >= 1"
            )
        if np.any(np.diff(x) <= 0.0):
            raise GroundError("ground.xs is not valid; expected strictly increasing x (m)")
        return cls(None, lambda v: float(np.interp(v, x, z)), (x, z))

    @property
    def is_flat(self) -> bool:
        """Whether every foothold is at height 0 (a terrain counts as not flat)."""
        return self.heights is not None and not np.any(self.heights)

    @property
    def is_terrain(self) -> bool:
        """Whether the footholds follow a terrain function."""
        return self.heights is None

    def height(self, k: int) -> float:
        """``z_k`` (m) of a foothold profile: 0 for ``k = 0``, the last height beyond the
        end."""
        if self.heights is None:
            raise GroundError("ground is a terrain function; its footholds have no index")
        if k <= 0 or self.heights.size == 0:
            return 0.0
        return float(self.heights[min(k, self.heights.size) - 1])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (heights, or the profile table, or ``"function"``)."""
        if self.heights is not None:
            return {"heights": self.heights.tolist()}
        if self.table is not None:
            return {"xs": self.table[0].tolist(), "zs": self.table[1].tolist()}
        return {"terrain": "function"}


def as_ground(g: Any) -> Ground | None:
    """``None``, a :class:`Ground`, array-like foothold heights or a terrain callable, as a
    :class:`Ground` (``None`` stays ``None``)."""
    if g is None or isinstance(g, Ground):
        return g
    if callable(g):
        return Ground.from_function(g)
    return Ground.steps(g)


def gaussian_heights(sigma: float, n_walkers: int, n_footholds: int, *, seed: int,
                     first_walker: int = 0) -> np.ndarray:  # fmt: skip
    """Foothold heights of ``n_walkers`` independent walkers, shape ``(N, M)`` (m).

    Row ``i`` equals ``Ground.gaussian(sigma, n_footholds, seed=seed,
    walker=first_walker + i).heights``, so blocks of walkers can be drawn separately.
    """
    n = _count(n_walkers, "n_walkers")
    m = _count(n_footholds, "n_footholds")
    out = np.empty((n, m))
    for i in range(n):
        out[i] = Ground.gaussian(sigma, m, seed=seed, walker=first_walker + i).heights
    return out


#: ``|h' - h|`` (m) under which a terrain landing's height is accepted (the iteration of
#: docs/model.md "Uneven ground"), and the most iterations per landing.
TERRAIN_TOL = 1e-12
TERRAIN_MAX_ITER = 50


def start_slot_values(model: Model, ground: Ground) -> np.ndarray:
    """The ground slots at the start of a run, in ``GROUND`` order: 0 for an absolute
    slot (foothold 0), ``z_1 - z_0`` for a relative one (0 for a terrain: its first
    landing finds it)."""
    z1 = 0.0 if ground.is_terrain else ground.height(1)
    return np.array([z1 if s.relative else 0.0 for s in model.ground_slots], dtype=float)


def _require_ground(model: Model) -> None:
    if not model.has_ground:
        raise ModelError(
            f"model {model.name!r} declares no GROUND: it runs on flat ground only (see "
            "docs/models.md, 'Uneven ground')"
        )


def ground_for(model: Model, ground: Any) -> Ground | None:
    """The ground a run of ``model`` uses: ``None`` for no ground or flat ground (the
    engines then run exactly as without ground), else the :class:`Ground`.

    Raises
    ------
    GroundError
        ``ground`` is not a valid profile.
    ModelError
        ``ground`` is not flat and the model declares no ``GROUND``.
    """
    g = as_ground(ground)
    if g is None or g.is_flat:
        return None
    _require_ground(model)
    if g.is_terrain and model.foothold_x is None:
        raise ModelError(
            f"model {model.name!r} declares no foothold_x: it takes foothold heights, not a "
            "terrain function"
        )
    return g


def batch_heights(ground: Any, n_runs: int, model: Model) -> np.ndarray | None:
    """The per-run foothold heights of a batch, shape ``(N, M)``, or ``None`` for flat
    ground (``ground`` None, flat, shape ``(M,)`` shared, ``(N, M)`` per run, or a
    :class:`Ground` with heights).

    Raises
    ------
    GroundError
        Wrong shape, not finite, or a terrain (the batch takes foothold heights).
    ModelError
        Not flat and the model declares no ``GROUND``.
    """
    if ground is None:
        return None
    if isinstance(ground, Ground):
        if ground.heights is None:
            raise GroundError("ground is a terrain; simulate_batch takes foothold heights "
                              f"of shape (M,) or ({n_runs}, M)")  # fmt: skip
        ground = ground.heights
    try:
        a = np.array(ground, dtype=float)
    except (TypeError, ValueError):
        raise GroundError(
            f"ground = {ground!r} is not valid; expected foothold heights of shape (M,) or "
            f"({n_runs}, M)"
        ) from None
    if a.ndim == 1:
        a = np.broadcast_to(a, (n_runs, a.shape[0]))
    if a.ndim != 2 or a.shape[0] != n_runs:
        raise GroundError(
            f"ground has shape {np.shape(ground)}; expected (M,) or ({n_runs}, M) (N = "
            f"{n_runs} runs)"
        )
    if not np.all(np.isfinite(a)):
        raise GroundError(f"ground holds {float(a[~np.isfinite(a)][0])!r}; foothold heights "
                          "must be finite (m)")  # fmt: skip
    if not np.any(a):
        return None
    _require_ground(model)
    return np.ascontiguousarray(a)
