"""Breakpoints of the walker family: times known in advance at which its vector field is
not smooth.

The logic is the walker's engine hook (:func:`fowalk.model.walker.next_break`, one source
for both engines); this module keeps the walker-specific call signatures that the
saltation and shooting code use (contact pairs, the phase-knot list).
"""

from __future__ import annotations

import numpy as np

from fowalk.model import walker
from fowalk.model.backend import build

__all__ = ["next_breakpoint", "phase_breaks"]

phase_breaks = walker.phase_breaks


def next_breakpoint(
    t: float, y: np.ndarray, contacts: tuple[int, int], p: np.ndarray, phase_breaks: list[float]
) -> float:
    """The next time after ``t`` at which the walker's field is not smooth (see
    :func:`fowalk.model.walker.next_break`), for the contact pair ``contacts``."""
    ns = build("python", walker)
    return ns.next_break(t, y, p, walker.encode(contacts), phase_breaks)
