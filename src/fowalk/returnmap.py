"""The stride-to-stride return map ``z_{n+1} = P(z_n)`` on a section.

One application simulates one clock period from the section, starting at a crossing time
after the desired-speed ramp has ended (so the map does not depend on ``n``). The outcome
of the stride is part of the result; a stride that ends in different contact states than
the section's is reported as ``on_section = False``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .hybrid import Outcome
from .params import WalkerParams
from .section import Section
from .simulate import simulate

__all__ = ["MapResult", "crossing_index", "stride_map"]


@dataclass(frozen=True)
class MapResult:
    """One application of the return map."""

    z: np.ndarray  # next section state, shape (dim,)
    status: Outcome
    on_section: bool
    message: str
    speed_mps: float  # mean forward speed over the stride
    result: object | None = None  # the SimResult, when kept

    @property
    def ok(self) -> bool:
        return self.status is Outcome.OK and self.on_section


def crossing_index(params: WalkerParams) -> int:
    """First section crossing after the start-up ramp of the desired speed has ended."""
    t_ramp = params.startup_hold_s + params.startup_ramp_s
    return int(math.ceil(t_ramp / params.stride_time_s)) + 1


def stride_map(
    z: np.ndarray,
    params: WalkerParams,
    section: Section,
    *,
    strides: int = 1,
    engine: str = "reference",
    rtol: float = 1e-11,
    keep: bool = False,
) -> MapResult:
    """Apply the stride map ``strides`` times to section state ``z``.

    Parameters
    ----------
    z : ndarray, shape (section.dim,)
    params : WalkerParams
    section : Section
    strides : int
        Number of strides (map iterations).
    engine : {"reference", "fast"}
    rtol : float
        Integrator tolerance (atol is the same number).
    keep : bool
        Keep the simulation result in ``MapResult.result``.
    """
    n0 = crossing_index(params)
    t0 = section.time(n0)
    y0 = section.to_state(z)
    kw = dict(t0=t0, duration=strides * section.period, rtol=rtol, atol=rtol)
    if engine == "fast":
        from .engine import simulate_fast

        r = simulate_fast(params, y0, section.contacts, **kw)
    elif engine == "reference":
        r = simulate(params, y0, section.contacts, sample_dt=section.period, **kw)
    else:
        raise ValueError(f"engine = {engine!r} is not valid; choose reference or fast")
    y1 = r.y_final
    on = r.contacts_final == tuple(section.contacts)
    z1 = section.from_state(y1)
    speed = float(y1[0] - y0[0]) / (strides * section.period)
    return MapResult(z1, r.status, bool(on), r.message, speed, r if keep else None)
