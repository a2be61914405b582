"""Charts of the gait sensitivity norm: one stride (map iteration) of a model with its
disturbance inputs, in coordinates relative to the stance foothold, and the central
finite differences that linearise it (:mod:`fowalk.robustness.gsn` says why and how)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from fowalk.maps.returnmap import crossing_index, final_mode
from fowalk.sim.api import simulate
from fowalk.stability.orbits import StrideFailed

#: Integration tolerance (rtol = atol) of the strides that are differenced.
RTOL = 1e-11


# ---------------------------------------------------------------------------------------
# Charts: one stride with inputs, in coordinates relative to the stance foothold
# ---------------------------------------------------------------------------------------
def _push_walker(y: np.ndarray, dv: float, params) -> None:
    from fowalk.model.equations import S

    y[S.VX] += dv


def _push_rimless(y: np.ndarray, dv: float, params) -> None:
    # The hub is at l (sin theta, cos theta) from the stance foot (theta from the vertical),
    # its velocity l omega (cos theta, -sin theta); the rigid spoke takes the radial part of
    # a horizontal impulse, so the tangential speed changes by dv cos(theta).
    from fowalk.models.rimless_wheel import State

    y[State.OMEGA] += dv * math.cos(y[State.THETA]) / params.leg_length_m


#: Push of the mass by a horizontal velocity change ``dv`` (m/s), per model name.
PUSHES = {"walker": _push_walker, "rimless-wheel": _push_rimless}


class _Chart:
    """One stride (map iteration) with inputs: ``run(v, ground, push) -> (v+, g)``."""

    names: tuple[str, ...]
    scales: np.ndarray
    ground_inputs: tuple[str, ...]
    indicators: dict[str, str]

    def __init__(self, params, section, orbit_period: float, push_phase: float, engine: str):
        self.p, self.sec, self.model = params, section, section.model
        self.T = orbit_period
        self.push_phase, self.engine = push_phase, engine
        self.push = PUSHES.get(self.model.name)

    def _sim(self, y, mode, t0, duration, ground, max_strides=None):
        kw = {} if ground is None else {"ground": ground}
        return simulate(self.p, y, int(mode), engine=self.engine, t0=t0, duration=duration,
                        rtol=RTOL, atol=RTOL, sample_dt=duration, max_strides=max_strides,
                        **kw)  # fmt: skip

    def _ran(self, r, what: str):
        if not r.ok:
            raise StrideFailed(f"{what}: {r.status.value} ({r.message})")
        return r


class _WalkerChart(_Chart):
    """The walker's stroboscopic stride map (module doc)."""

    ground_inputs = ("ground_l", "ground_r")

    def __init__(self, params, section, orbit_period, push_phase, engine):
        super().__init__(params, section, orbit_period, push_phase, engine)
        from fowalk.model.equations import FLAT, STANCE, SWING

        pairs = ((FLAT, SWING), (STANCE, SWING))
        if not section.stroboscopic or tuple(section.contacts) not in pairs:
            raise StrideFailed(f"the GSN chart needs the stroboscopic section in left single "
                               f"support; the orbit is on {section.name!r}")  # fmt: skip
        self.nz = section.dim
        self.iy = section.names.index("y")
        self.names = (*section.names, "d", "mem_t", "mem_x", "mem_heel")
        self.scales = np.concatenate([section.scales, np.ones(4)])
        self.T = section.period
        self.ankle = params.model == "ankle"
        ind = {"stride_time": "s", "stride_length": "m", "speed": "m/s"}
        if self.ankle:
            ind["heel_off"] = "1"
        self.indicators = ind

    def run(self, v, heights=None, push=0.0, strides=1):
        """``strides`` strides from chart state ``v`` (its ``d`` must be 0: a run starts
        with the swing foot's foothold at the stance height) over the absolute foothold
        heights ``heights`` (``z_1 .. z_M``, m, ``z_1 = 0``: the swing foot at the start
        lands on it), with a push of ``push`` (m/s) at ``push_phase`` of the first stride
        (flat ground only). Returns the chart state after the last stride and its
        indicators."""
        from fowalk.model.equations import S

        if v[self.nz] != 0.0:
            raise ValueError("the walker chart starts with d = 0")
        z, mem = v[: self.nz], np.asarray(v[self.nz + 1 :], dtype=float)
        t0 = self.sec.time(crossing_index(self.p))
        y = self.sec.to_state(z)
        hs = np.zeros(0) if heights is None else np.asarray(heights, dtype=float)
        if hs.size and hs[0] != 0.0:
            raise ValueError("the first foothold of a walker chart run is at the stance height")
        gr = hs if np.any(hs) else None
        if gr is not None and push != 0.0:
            raise ValueError("a push and a foothold are differenced separately")
        mode, t, events = self.sec.mode, t0, []
        cut = [t0 + self.push_phase * self.T] if push != 0.0 else []
        for t_end in [*cut, t0 + strides * self.T]:
            r = self._ran(self._sim(y, mode, t, t_end - t, gr), "stride failed")
            y, mode, t = r.y_final.copy(), final_mode(self.model, r), float(r.t[-1])
            events += list(r.events)
            if cut and t_end == cut[0]:
                self.push(y, push, self.p)
        if mode != self.sec.mode:
            raise StrideFailed(
                f"the stride ended in mode {mode}, not the section's {self.sec.mode}"
            )
        td = [e for e in events if e.name == "touchdown" and e.leg == 0]
        ho = [e for e in events if e.name == "heel_off" and e.leg == 0]
        if len(td) != strides or (self.ankle and len(ho) != strides):
            raise StrideFailed(
                f"{len(td)} left touchdowns and {len(ho)} left heel-offs in {strides} "
                "stride(s); the chart needs one of each per stride"
            )
        # (t, mass x, heel x) of the left touchdowns, the one before the run from memory
        rec = [(t0 - mem[0], -mem[1], -mem[2])]
        rec += [(float(e.t), float(e.y_after[S.X]), float(e.y_after[S.L_ANCHOR])) for e in td]
        (ta, xa, ha), (tb, xb, hb) = rec[-2], rec[-1]
        g = {"stride_time": tb - ta, "stride_length": hb - ha, "speed": (xb - xa) / (tb - ta)}
        if self.ankle:  # the left clock phase at heel-off: section phase + elapsed fraction
            t_s = t0 + (strides - 1) * self.T
            g["heel_off"] = (float(ho[-1].t) - t_s) / self.T + self.sec.phase
        zn = self.sec.from_state(y, t)
        stance = _height(hs, 2 * strides)  # the left foot's foothold: the 2k-th landing
        zn[self.iy] -= stance
        d = _height(hs, 2 * strides + 1) - stance
        mem_new = [t - tb, float(y[S.X]) - xb, float(y[S.X]) - hb]
        return np.concatenate([zn, [d], mem_new]), g


def _height(hs: np.ndarray, k: int) -> float:
    """``z_k`` of a profile ``hs`` (0 for k = 0 or no profile; the last beyond the end)."""
    if k <= 0 or hs.size == 0:
        return 0.0
    return float(hs[min(k, hs.size) - 1])


class _StepChart(_Chart):
    """A passive model's step map at heel strike: the dynamic state after the impact."""

    ground_inputs = ("ground",)

    def __init__(self, params, section, orbit_period, push_phase, engine):
        super().__init__(params, section, orbit_period, push_phase, engine)
        mod, m = self.model.module, self.model
        self.n = int(getattr(mod, "N_DYN", m.n_err))
        self.pos = getattr(mod, "POSITION", None)
        if (
            section.stroboscopic
            or section.guard is not None
            or section.count != 1
            or ((section.event, section.leg) != (m.stride_event, m.stride_leg))
        ):
            raise StrideFailed(f"the GSN chart of {m.name!r} needs a section at one firing of "
                               f"its stride event {m.stride_event!r}")  # fmt: skip
        if self.pos is None or int(self.pos) < self.n:
            raise StrideFailed(f"the GSN chart of {m.name!r} needs a POSITION after the "
                               "dynamic state entries")  # fmt: skip
        self.names = tuple(m.state(i).name for i in range(self.n))
        self.scales = np.ones(self.n)
        # units of the model's own length (its ground slot's field: m, or leg lengths l
        # for the dimensionless simplest walker, whose time unit is then sqrt(l/g))
        lu = "m"
        for slot in m.ground_slots:
            f = {f.name: f for f in dataclasses.fields(m.params_cls)}.get(slot.param)
            lu = f.metadata.get("unit", "m") if f is not None else "m"
        tu = "s" if lu == "m" else f"sqrt({lu}/g)"
        self.indicators = {"step_time": tu, "step_length": lu, "speed": f"{lu}/{tu}"}
        self.input_units = {"ground": lu, "push": "m/s"}
        self.t0, self.mode0 = 0.0, section.mode

    def start(self, v):
        y = np.zeros(self.model.n_state)
        y[: self.n] = v
        return y

    def run(self, v, heights=None, push=0.0, strides=1):
        """One step from ``v``: to the next firing of the stride event (module doc)."""
        y0 = self.start(v)
        hs = None if heights is None or not np.any(heights) else np.asarray(heights, float)
        limit = self.sec.max_time
        y, mode, t = y0, self.mode0, self.t0
        if push != 0.0:
            tp = self.push_phase * self.T
            r = self._ran(self._sim(y, mode, t, tp, hs, max_strides=0), "stride failed")
            if any(e.name == self.model.stride_event for e in r.events):
                raise StrideFailed(f"the step ended before the push at {tp:.4g} s")
            y, mode, t = r.y_final.copy(), final_mode(self.model, r), float(r.t[-1])
            self.push(y, push, self.p)
        r = self._ran(self._sim(y, mode, t, limit, hs, max_strides=0), "stride failed")
        hits = [e for e in r.events if e.name == self.model.stride_event]
        if not hits:
            raise StrideFailed(f"no {self.model.stride_event} within {limit:g} s")
        e = hits[0]
        if int(e.mode_after) != self.mode0:
            raise StrideFailed(f"the step ended in mode {e.mode_after}, not {self.mode0}")
        dt = float(e.t) - self.t0
        step = float(e.y_after[self.pos] - y0[self.pos])
        g = {"step_time": dt, "step_length": step, "speed": step / dt}
        return np.array(e.y_after[: self.n], dtype=float), g


def _central(fn, h: float):
    """Central difference of ``fn(+h)``, ``fn(-h)`` (each ``(v, g)``): ``(dv, dg) / (2h)``."""
    (vp, gp), (vm, gm) = fn(h), fn(-h)
    return (vp - vm) / (2 * h), (gp - gm) / (2 * h)


def _jacobians(chart: _Chart, v0: np.ndarray, inputs: tuple[str, ...], eps: float):
    """``A, B, C, D`` of the chart at ``v0`` by central differences (module doc)."""
    ind = tuple(chart.indicators)

    def run(v, heights=None, push=0.0, strides=1):
        vn, g = chart.run(v, heights, push, strides)
        return vn, np.array([g[k] for k in ind])

    walker = isinstance(chart, _WalkerChart)
    n = v0.size
    A, C = np.zeros((n, n)), np.zeros((len(ind), n))
    skip = {chart.nz} if walker else set()
    for j in range(n):
        if j in skip:
            continue
        h = eps * chart.scales[j]

        def f(s, j=j):
            v = v0.copy()
            v[j] += s
            return run(v)

        A[:, j], C[:, j] = _central(f, h)
    cols_b, cols_d = [], []
    for name in inputs:
        if name == "push":
            db, dd = _central(lambda s: run(v0, push=s), eps)
        elif name == "ground":
            db, dd = _central(lambda s: run(v0, heights=[s]), eps)
        elif name == "ground_l":
            db, dd = _central(lambda s: run(v0, heights=[0.0, s]), eps)
        elif name == "ground_r":
            db, dd = _central(lambda s: run(v0, heights=[0.0, 0.0, s]), eps)
            db[chart.nz] = 1.0  # d after the stride is this foothold, by definition
        else:  # pragma: no cover - names come from the chart
            raise ValueError(name)
        cols_b.append(db)
        cols_d.append(dd)
    if walker and "ground_r" in inputs:
        # (without ground inputs d stays 0 and its column is never excited)
        # d's column: two strides, the right foot's next foothold raised in the first
        # (stride 1 moves v by b h, b the ground_r column; stride 2 by A b h)
        b = _central(lambda s: run(v0, heights=[0.0, 0.0, s]), eps)[0]
        b[chart.nz] = 1.0
        dv2, dg2 = _central(lambda s: run(v0, heights=[0.0, 0.0, s], strides=2), eps)
        rest = [k for k in range(n) if k != chart.nz]
        A[:, chart.nz] = dv2 - A[:, rest] @ b[rest]
        C[:, chart.nz] = dg2 - C[:, rest] @ b[rest]
    m = len(inputs)
    B = np.array(cols_b).T if m else np.zeros((n, 0))
    D = np.array(cols_d).T if m else np.zeros((len(ind), 0))
    return A, B, C, D
