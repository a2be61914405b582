"""Saving and loading runs: ``.npz`` archives of plain arrays and JSON (no pickles).

Writes are atomic: the file is written next to its destination and moved into place with
:func:`os.replace`, so an interrupted run never leaves a truncated file behind.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from fowalk.model.registry import get_model
from fowalk.sim.ground import Ground
from fowalk.sim.results import Event, Outcome, SimResult
from fowalk.util import atomic_write_bytes

__all__ = ["load_run", "save_run"]

FORMAT = "fowalk-run/1"


def save_run(path: str | Path, result: SimResult, *, summary: dict[str, Any] | None = None) -> None:
    """Save a :class:`SimResult` to ``path`` (``.npz``) atomically."""
    import io

    from fowalk._version import __version__

    ev = result.events
    meta = {
        "format": FORMAT,
        "version": __version__,
        "status": result.status.value,
        "message": result.message,
        "engine": result.engine,
        "model": result.model.name,
        "params": result.params.to_dict(),
        "event_names": [e.name for e in ev],
        "summary": summary,
        # uneven ground: the profile (a Python terrain function is saved as its name only)
        "ground": None if result.ground is None else result.ground.to_dict(),
        "footholds": int(result.footholds),
    }
    extra = {}
    if result.ground is not None:
        extra["event_ground"] = np.array([e.ground_slots for e in ev], dtype=float)
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        meta=np.array(json.dumps(meta)),
        t=result.t,
        y=result.y,
        contacts=result.contacts,
        modes=result.modes,
        event_t=np.array([e.t for e in ev]),
        event_leg=np.array([e.leg for e in ev], dtype=int),
        event_contacts=np.array(
            [(*e.contacts_before, *e.contacts_after) for e in ev], dtype=int
        ).reshape(-1, 2 * (result.contacts.shape[1] if result.contacts.ndim == 2 else 1)),
        event_y=np.array([np.stack([e.y_before, e.y_after]) for e in ev]).reshape(
            -1, 2, result.y.shape[1]
        ),
        event_guard=np.array([e.guard_value for e in ev]),
        event_released=np.array([e.released_J for e in ev]),
        **extra,
    )
    atomic_write_bytes(path, buf.getvalue())


def load_run(path: str | Path) -> SimResult:
    """Load a run saved by :func:`save_run`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"run file {str(path)!r} does not exist")
    try:
        z = np.load(path, allow_pickle=False)
        meta = json.loads(str(z["meta"]))
    except Exception as exc:  # zip, key or JSON errors: not a run file
        raise ValueError(f"{str(path)!r} is not a fowalk run file ({exc})") from None
    if meta.get("format") != FORMAT:
        raise ValueError(f"{str(path)!r} has format {meta.get('format')!r}; expected {FORMAT!r}")
    model = get_model(meta.get("model", "walker"))  # files before the model field: walker
    params = model.params_cls(**meta["params"])
    dec = getattr(model.module, "decode", None)
    k = z["contacts"].shape[1] if z["contacts"].ndim == 2 else 1

    def parts(c: np.ndarray) -> tuple:
        # the module's own decoded parts (the walker: Contact members), as the engines log
        return (
            tuple(dec(model.encode(tuple(int(x) for x in c)))) if dec else tuple(int(x) for x in c)
        )

    ground = _ground_of(meta.get("ground"))
    events = []
    for i, name in enumerate(meta["event_names"]):
        c = z["event_contacts"][i]
        events.append(
            Event(
                float(z["event_t"][i]),
                int(z["event_leg"][i]),
                name,
                parts(c[:k]),
                parts(c[k:]),
                z["event_y"][i, 0],
                z["event_y"][i, 1],
                float(z["event_guard"][i]),
                float(z["event_released"][i]),
                ground_slots=None if ground is None else tuple(z["event_ground"][i].tolist()),
            )
        )
    return SimResult(
        Outcome(meta["status"]),
        meta["message"],
        z["t"],
        z["y"],
        z["contacts"],
        tuple(events),
        params,
        engine=meta.get("engine", "reference"),
        extra={"summary": meta.get("summary")},
        modes=z["modes"] if "modes" in z.files else None,
        ground=ground,
        footholds=int(meta.get("footholds", 0)),
    )


def _ground_of(d: dict | None) -> Ground | None:
    """The :class:`Ground` of a saved run's description (a terrain function comes back as
    ``Ground(None)``: a terrain whose function is not known)."""
    if d is None:
        return None
    if "heights" in d:
        return Ground.steps(d["heights"])
    if "xs" in d:
        return Ground.from_profile(d["xs"], d["zs"])
    return Ground(None)
