"""Mean first-passage time from a Markov chain on a meshed section (Byl & Tedrake 2009).

When one number ``x`` (a 1-D section coordinate, e.g. the rimless wheel's post-impact
rate) and the step's random input ``h ~ N(0, sigma^2)`` (drawn afresh each step) fix the
next section state, ``x' = f(x, h)`` (NaN: the step falls), the walk is a Markov chain.
Meshing ``x`` at points ``x_1 < ... < x_n`` and adding an absorbing *fallen* state gives
the transition matrix: row ``i`` sends the probability of each input cell (around nodes
``h_q`` evenly over ``+-6 sigma``, the cuts between cells moved to where the step starts
to fall, :func:`transition_matrix`) either to the fallen state (``f(x_i, h_q)`` NaN) or to
the two mesh points around ``f(x_i, h_q)`` in proportion to its distance (linear
interpolation, which keeps the chain's mean step; a landing beyond the mesh is moved to its
end point and counted in :attr:`MarkovMFPT.outside`). ``Q`` (n, n) is its transient block.

Two MFPTs follow (steps attempted up to and including the one that falls, the count that
:func:`fowalk.robustness.mfpt.estimate_survival` estimates):

* the exact one from the start state, ``m = (I - Q)^-1 1`` (the fundamental matrix):
  ``m_i = 1 + sum_j Q_ij m_j``;
* ``1 / (1 - lambda_2)``, ``lambda_2`` the largest eigenvalue of ``Q`` (the second of the
  full matrix, whose first is the absorbing state's 1): after a few steps the chain
  forgets where it started and is in its quasi-stationary distribution, from which the
  fall time is exactly geometric with per-step survival ``lambda_2``. It equals the first
  when ``|lambda_3| << lambda_2`` (the transient dies out in a few steps, against the
  hundreds of steps of the MFPT).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from fowalk.model.params import ParameterError

__all__ = ["MarkovMFPT", "markov_mfpt", "transition_matrix"]

#: The input nodes span +-HALF_WIDTH standard deviations (beyond: the outer cells).
HALF_WIDTH = 6.0
#: Largest chain whose spectrum is computed densely (above: sparse Arnoldi).
DENSE_MAX = 300


@dataclass(frozen=True)
class MarkovMFPT:
    """The Markov-chain MFPT (:func:`markov_mfpt`).

    Attributes
    ----------
    mfpt_lambda2 : float
        ``1 / (1 - lambda2)`` (steps).
    mfpt_fundamental : float
        ``(I - Q)^-1 1`` at ``start`` (steps; interpolated between mesh points).
    lambda2 : float
        Largest eigenvalue of ``Q`` (per-step survival of the metastable state).
    lambda3 : float
        Modulus of the next eigenvalue of ``Q``.
    mesh : ndarray, shape (n,)
        The mesh (section units).
    per_state : ndarray, shape (n,)
        ``(I - Q)^-1 1`` at every mesh point (steps).
    fall_probability : ndarray, shape (n,)
        Probability that one step from each mesh point falls.
    quasi_stationary : ndarray, shape (n,)
        The metastable distribution over the mesh (left eigenvector of ``lambda2``,
        summing to 1).
    outside : float
        Largest probability of a step from a mesh point that landed beyond the mesh (moved
        to its end point): a mesh that covers the reachable states has ~0.
    start : float
        The start state (section units).
    sigma : float
        Standard deviation of the input (its units).
    n_quad : int
        Input nodes.
    """

    mfpt_lambda2: float
    mfpt_fundamental: float
    lambda2: float
    lambda3: float
    mesh: np.ndarray
    per_state: np.ndarray
    fall_probability: np.ndarray
    quasi_stationary: np.ndarray
    outside: float
    start: float
    sigma: float
    n_quad: int

    def to_dict(self) -> dict:
        """Plain JSON-able data (arrays as lists)."""
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in vars(self).items()}


def _tent(x: np.ndarray, mesh: np.ndarray) -> tuple[np.ndarray, ...]:
    """Linear-interpolation weights of points ``x`` (any shape) on ``mesh``: the lower
    neighbour's index and weight, the upper's, and where ``x`` lay beyond the mesh."""
    out = (x < mesh[0]) | (x > mesh[-1])
    xc = np.clip(x, mesh[0], mesh[-1])
    hi = np.clip(np.searchsorted(mesh, xc, side="right"), 1, mesh.size - 1)
    lo = hi - 1
    w_hi = (xc - mesh[lo]) / (mesh[hi] - mesh[lo])
    return lo, 1.0 - w_hi, hi, w_hi, out


def _nodes(sigma: float, n_quad: int) -> tuple[np.ndarray, np.ndarray]:
    """``n_quad`` nodes evenly over ``+-6 sigma`` and the edges of their cells (midways;
    the outer ones at +-inf), shape (n_quad,) and (n_quad + 1,)."""
    nodes = sigma * np.linspace(-HALF_WIDTH, HALF_WIDTH, n_quad)
    mid = 0.5 * (nodes[1:] + nodes[:-1])
    return nodes, np.concatenate([[-np.inf], mid, [np.inf]])


def _fall_boundaries(step_map, x, lo, hi, n_bisect: int) -> np.ndarray:
    """Where between inputs ``lo`` and ``hi`` (m,) the step from ``x`` (m,) changes from
    falling to not (or back): bisection on whether ``step_map`` is finite."""
    f_lo = np.isfinite(np.asarray(step_map(x, lo), dtype=float))
    for _ in range(n_bisect):
        mid = 0.5 * (lo + hi)
        f_mid = np.isfinite(np.asarray(step_map(x, mid), dtype=float))
        same = f_mid == f_lo
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    return 0.5 * (lo + hi)


def transition_matrix(
    step_map: Callable[[np.ndarray, np.ndarray], np.ndarray],
    mesh: np.ndarray,
    sigma: float,
    *,
    n_quad: int = 80,
    n_bisect: int = 40,
) -> tuple[Any, np.ndarray, np.ndarray]:
    """The transient block ``Q`` (n, n; sparse CSR), the fall probabilities (n,) and the
    probability landing beyond the mesh (n,) of the chain of :func:`markov_mfpt`.

    The input ``h ~ N(0, sigma^2)`` is cut into ``n_quad`` cells around nodes evenly
    spaced over ``+-6 sigma`` (the outer cells reach to infinity); each node carries its
    cell's exact normal probability. Where the step falls at one node and not at the next,
    the cut between them is moved to where the fall begins (bisection, ``n_bisect``
    halvings): the fall probability is an integral of a discontinuous function of ``h``,
    which a quadrature rule of fixed nodes (Gauss-Hermite) resolves only to its node
    weights (the per-step fall probability of a robust gait, about 1/MFPT, is of the order
    of one tail node's weight).
    """
    from scipy import sparse
    from scipy.special import ndtr

    n, q = mesh.size, int(n_quad)
    nodes, edges = _nodes(sigma, q)
    X = np.repeat(mesh, q)
    nxt = np.asarray(step_map(X, np.tile(nodes, n)), dtype=float).reshape(-1)
    if nxt.shape != X.shape:
        raise ParameterError(f"step_map returned shape {nxt.shape}; expected {X.shape}")
    falls = ~np.isfinite(nxt).reshape(n, q)
    lower = np.tile(edges[:-1], (n, 1))
    upper = np.tile(edges[1:], (n, 1))
    i, j = np.nonzero(falls[:, :-1] != falls[:, 1:])  # a fall boundary between j and j + 1
    if i.size and n_bisect > 0:
        cut = _fall_boundaries(step_map, mesh[i], nodes[j], nodes[j + 1], int(n_bisect))
        upper[i, j] = cut
        lower[i, j + 1] = cut
    W = (ndtr(upper / sigma) - ndtr(lower / sigma)).reshape(-1)
    falls = falls.reshape(-1)
    row = np.repeat(np.arange(n), q)
    lo, w_lo, hi, w_hi, out = _tent(np.where(falls, mesh[0], nxt), mesh)
    keep = ~falls
    Q = sparse.coo_matrix(
        (np.concatenate([(W * w_lo)[keep], (W * w_hi)[keep]]),
         (np.concatenate([row[keep], row[keep]]), np.concatenate([lo[keep], hi[keep]]))),
        shape=(n, n),
    ).tocsr()  # fmt: skip
    p_fall = np.bincount(row, weights=W * falls, minlength=n)
    p_out = np.bincount(row, weights=W * (out & keep), minlength=n)
    return Q, p_fall, p_out


def _spectrum(Q) -> tuple[float, float, np.ndarray]:
    """``lambda2`` (the Perron root: real, the largest real part; a periodic chain has
    others of the same modulus, e.g. ``-lambda2``), the largest modulus of the others, and
    the quasi-stationary distribution (left Perron vector, summing to 1)."""
    n = Q.shape[0]
    if n <= DENSE_MAX:
        vals, vecs = np.linalg.eig(Q.T.toarray())
    else:
        from scipy.sparse.linalg import eigs

        vals, vecs = eigs(Q.T.tocsc(), k=min(6, n - 2), which="LM", tol=1e-12)
    i2 = int(np.argmax(np.real(vals)))
    others = np.abs(np.delete(vals, i2))
    phi = np.abs(np.real(vecs[:, i2]))
    return float(np.real(vals[i2])), float(others.max()) if others.size else 0.0, phi / phi.sum()


def markov_mfpt(
    step_map: Callable[[np.ndarray, np.ndarray], np.ndarray],
    mesh,
    sigma: float,
    *,
    n_quad: int = 80,
    start: float | None = None,
    n_bisect: int = 40,
) -> MarkovMFPT:
    """The MFPT of a walk whose 1-D section state steps by ``x' = step_map(x, h)``.

    Parameters
    ----------
    step_map : callable
        ``step_map(x, h) -> x'``: arrays ``x`` (section units) and ``h`` (the input) of one
        shape (m,) to the next section states (m,), NaN where the step falls. Called once,
        on every mesh point and quadrature node.
    mesh : array_like, shape (n,)
        Strictly increasing mesh of the section (n >= 2), covering the states the walk
        reaches.
    sigma : float
        Standard deviation of the input ``h ~ N(0, sigma^2)`` (> 0), drawn afresh per step.
    n_quad : int
        Nodes of the expectation over ``h`` (>= 2; :func:`transition_matrix`).
    start : float, optional
        Start state (section units); default: the mesh point of largest quasi-stationary
        probability.
    n_bisect : int
        Halvings that locate each fall boundary in ``h`` between two nodes (0: none).

    Returns
    -------
    MarkovMFPT

    Raises
    ------
    ParameterError
        A mesh that is not strictly increasing or has fewer than 2 points, ``sigma <= 0``,
        ``n_quad < 2``, ``start`` outside the mesh, or a ``step_map`` of the wrong shape.
    """
    mesh = np.asarray(mesh, dtype=float)
    if mesh.ndim != 1 or mesh.size < 2 or not np.all(np.diff(mesh) > 0):
        raise ParameterError(f"mesh of shape {mesh.shape} is not valid; expected a strictly "
                             "increasing 1-D array of >= 2 points")  # fmt: skip
    if not (math.isfinite(sigma) and sigma > 0):
        raise ParameterError(f"sigma = {sigma!r} is out of range; valid range (0, inf)")
    if int(n_quad) < 2:
        raise ParameterError(f"n_quad = {n_quad!r} is out of range; valid range [2, inf)")
    from scipy.sparse import identity
    from scipy.sparse.linalg import spsolve

    Q, p_fall, p_out = transition_matrix(step_map, mesh, float(sigma), n_quad=int(n_quad),
                                         n_bisect=int(n_bisect))  # fmt: skip
    n = mesh.size
    per_state = np.asarray(spsolve((identity(n, format="csc") - Q).tocsc(), np.ones(n)))
    lam2, lam3, phi = _spectrum(Q)
    if start is None:
        start = float(mesh[int(np.argmax(phi))])
    if not mesh[0] <= start <= mesh[-1]:
        raise ParameterError(f"start = {start!r} is out of range; valid range "
                             f"[{mesh[0]:g}, {mesh[-1]:g}] (the mesh)")  # fmt: skip
    lo, w_lo, hi, w_hi, _ = _tent(np.array([start]), mesh)
    m0 = float(w_lo[0] * per_state[lo[0]] + w_hi[0] * per_state[hi[0]])
    mfpt2 = 1.0 / (1.0 - lam2) if lam2 < 1.0 else math.inf
    return MarkovMFPT(mfpt2, m0, lam2, lam3, mesh, per_state, p_fall, phi, float(p_out.max()),
                      float(start), float(sigma), int(n_quad))  # fmt: skip
