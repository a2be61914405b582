"""Poincaré sections with named coordinates.

The default section of the clock-driven models is *stroboscopic*: the state at a fixed
clock phase of the left leg in single support. No event sits on it, so its dimension is
fixed and the return time is exactly one clock period.

Section coordinates are complete and minimal: the cyclic forward position is removed
(anchors are stored relative to the mass), and every quantity the future depends on is
kept: the stance foot's position, the swing leg's time since lift-off and lift-off angle
(the swing trajectory and the touchdown arming read them), and, under the
touchdown-neutral ankle reading, the stance leg's touchdown angle. Slots the future does
not read (the stance leg's timer in foot-flat, the swing leg's old anchor) are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .equations import FLAT, N_STATE, STANCE, SWING, Contact, S
from .params import WalkerParams

__all__ = ["Section", "strobe_section"]


@dataclass(frozen=True)
class Section:
    """A section: which contacts hold on it, its time, and its named coordinates.

    Attributes
    ----------
    names : tuple of str
        Coordinate names, e.g. ``("y", "vx", "vy", "heel_l_rel", "tau_r", "angle0_r")``.
    units : tuple of str
    index : tuple of int
        Index in the state vector :class:`fowalk.equations.S` of each coordinate.
    relative : tuple of bool
        Whether the coordinate is stored relative to the mass position ``x``.
    contacts : (Contact, Contact)
        Contact states on the section.
    phase : float
        Left-leg clock phase of the section.
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    index: tuple[int, ...]
    relative: tuple[bool, ...]
    contacts: tuple[Contact, Contact]
    phase: float
    period: float
    phase0: float

    @property
    def dim(self) -> int:
        return len(self.names)

    def time(self, n: int = 0) -> float:
        """Time (s) of the ``n``-th crossing of the section."""
        return ((self.phase - self.phase0) % 1.0 + n) * self.period

    def from_state(self, y: np.ndarray) -> np.ndarray:
        """Section coordinates of state ``y`` (shape ``(N_STATE,)`` -> ``(dim,)``)."""
        y = np.asarray(y, dtype=float)
        z = y[list(self.index)].copy()
        z[list(self.relative)] -= y[S.X]
        return z

    def to_state(self, z: np.ndarray, x: float = 0.0) -> np.ndarray:
        """A full state with section coordinates ``z`` and mass position ``x``.

        Slots the section leaves out are set to zero; the future does not read them.
        """
        z = np.asarray(z, dtype=float)
        if z.shape != (self.dim,):
            raise ValueError(f"z has shape {z.shape}; expected ({self.dim},) for {self.names}")
        y = np.zeros(N_STATE)
        y[S.X] = x
        for k, (i, rel) in enumerate(zip(self.index, self.relative, strict=True)):
            y[i] = z[k] + (x if rel else 0.0)
        return y

    def describe(self, z: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, z, strict=True)}


def strobe_section(params: WalkerParams, *, phase: float = 0.3) -> Section:
    """Stroboscopic section at left-leg clock ``phase`` (left stance, right swing)."""
    if params.model == "bslip":
        raise ValueError(
            "model = 'bslip' has no clock; a stroboscopic section needs a clock-driven model "
            "(ankle, point-foot)"
        )
    if not 0.0 < phase < 1.0:
        raise ValueError(f"phase = {phase} is out of range (0, 1)")
    stance = FLAT if params.model == "ankle" else STANCE
    names = ["y", "vx", "vy", "heel_l_rel" if stance == FLAT else "foot_l_rel", "tau_r", "angle0_r"]
    units = ["m", "m/s", "m/s", "m", "s", "rad"]
    index = [S.Y, S.VX, S.VY, S.L_ANCHOR, S.R_TAU, S.R_ANGLE0]
    rel = [False, False, False, True, False, False]
    if params.model == "ankle" and params.ankle_reading == "touchdown-neutral":
        names.append("angle0_l")
        units.append("rad")
        index.append(S.L_ANGLE0)
        rel.append(False)
    return Section(
        tuple(names),
        tuple(units),
        tuple(int(i) for i in index),
        tuple(rel),
        (stance, SWING),
        phase,
        params.stride_time_s,
        params.clock_phase0,
    )
