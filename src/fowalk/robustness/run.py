"""Both robustness measures of one preset in one run: the gait sensitivity norm and the
mean first-passage time, with foot placement on and frozen.

:func:`run_robustness` composes :func:`fowalk.robustness.gsn.gait_sensitivity` (one
linearisation of the stride map per feedback mode) and
:func:`fowalk.robustness.mfpt.run_mfpt` (Monte Carlo walkers on Gaussian ground, one
survival estimate per feedback mode and ground roughness ``sigma``) and computes nothing
of its own. The MFPT cells are journalled in a NetCDF file (``out``) that a rerun with
the same request resumes; the GSN is recomputed (seconds, against minutes of walking).

Feedback modes: ``"on"`` (the preset as it is) and ``"frozen"`` (foot placement held at the
gait's own values, :func:`fowalk.sweeps.switchoff.held_placement`). A model without a
foot-placement law (the passive walkers; the bipedal SLIP, whose attack angle is fixed)
has one mode, ``"n/a"``.

Every failure while running (no gait, a method that fails, a worker that dies) is an
outcome with a message in the result, never an exception; bad input is a
:class:`~fowalk.model.params.ParameterError` naming the field, the value and the valid
range, raised before anything is computed.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fowalk.model.params import ParameterError, Range
from fowalk.util import get_logger

__all__ = [
    "FP_MODES",
    "PRESETS",
    "SIGMAS",
    "VALID",
    "RobustnessResult",
    "RobustnessSettings",
    "check_request",
    "feedback_modes",
    "run_robustness",
    "sigma_key",
]

_LOG = get_logger(__name__)

#: Every built-in preset: the walker family, then the passive walkers.
PRESETS = (
    "case1", "case2", "case3", "point-foot", "bslip",
    "rimless-wheel", "simplest-walker", "compass-gait",
)  # fmt: skip
#: Feedback modes of a model with a foot-placement law.
FP_MODES = ("on", "frozen")
#: The mode of a model without one.
NO_FEEDBACK = "n/a"
#: Default ground roughness: standard deviations of the foothold heights (m).
SIGMAS = (0.002, 0.005, 0.01)
#: Valid values of the numeric request fields (the CLI's options use the same ranges).
VALID: dict[str, Range] = {
    # 0 is flat ground (no fall expected: a lower bound on the MFPT); 1 m is a leg length,
    # beyond which no walker here takes a step
    "sigma": Range(0.0, 1.0, "m"),
    "walkers": Range(1, 10**6, integer=True),
    "max_steps": Range(1, 10**7, integer=True),
    "seed": Range(0, math.inf, integer=True),
}
_BACKENDS = ("serial", "loky", "dask")


@dataclass(frozen=True)
class RobustnessSettings:
    """What a robustness run computes, for several presets: feedback modes, ground
    roughness, walkers and their step cap.

    Use :meth:`full` or :meth:`quick` and :func:`dataclasses.replace` for anything else;
    :meth:`run_kwargs` gives the keywords of :func:`run_robustness`.

    Attributes
    ----------
    name : str
        A label (``"full"``, ``"quick"``, ``"report"``, ...).
    presets : tuple of str
        Presets to run (default every built-in one, :data:`PRESETS`).
    fp : tuple of str
        Feedback modes, of :data:`FP_MODES` (a model without a placement law runs
        ``"n/a"`` whatever is asked).
    sigmas : tuple of float
        Standard deviations of the foothold heights (m), one survival estimate each.
    walkers : int
        Monte Carlo walkers per (mode, sigma).
    max_steps : int
        Footholds after which a walker that has not fallen is censored.
    seed : int
        Seed of the ground profiles (walker ``i``'s ground does not depend on ``walkers``).
    """

    name: str = "full"
    presets: tuple[str, ...] = PRESETS
    fp: tuple[str, ...] = FP_MODES
    sigmas: tuple[float, ...] = SIGMAS
    walkers: int = 200
    max_steps: int = 1000
    seed: int = 0

    @classmethod
    def full(cls) -> RobustnessSettings:
        """200 walkers of up to 1000 steps per (mode, sigma): the MFPT to about +-15 % when
        most walkers fall (the Poisson interval on ~200 falls), and a 95 % lower bound of
        ~5 x 10^4 steps (2 x 10^5 steps at risk) where none does."""
        return cls()

    @classmethod
    def quick(cls) -> RobustnessSettings:
        """Case 2 and the rimless wheel, 20 walkers of up to 50 steps, two roughnesses: a
        check that every part runs (CI, the notebook), not a measurement."""
        return cls(
            name="quick",
            presets=("case2", "rimless-wheel"),
            sigmas=(0.005, 0.01),
            walkers=20,
            max_steps=50,
        )

    def run_kwargs(self) -> dict[str, Any]:
        """The keywords of :func:`run_robustness` (all but the preset)."""
        return {"fp": self.fp, "sigmas": self.sigmas, "walkers": self.walkers,
                "max_steps": self.max_steps, "seed": self.seed}  # fmt: skip

    def to_dict(self) -> dict:
        """The settings as plain JSON values."""
        return dataclasses.asdict(self)


def sigma_key(sigma: float) -> str:
    """The JSON key of a roughness (m): ``0.005`` -> ``"0.005"``."""
    return f"{float(sigma):g}"


def _resolve(preset: Any) -> tuple[Any, str]:
    """Parameters and label of ``preset``: a preset name, or a parameter dataclass."""
    from fowalk.model.registry import model_of
    from fowalk.model.registry import preset as lookup

    if isinstance(preset, str):
        return lookup(preset), preset  # an unknown name: ParameterError naming the valid ones
    return preset, model_of(preset).name


def feedback_modes(params: Any, fp: Iterable[str] = FP_MODES) -> tuple[str, ...]:
    """The feedback modes ``params`` runs: ``fp`` for a model with a foot-placement law
    (it declares ``freeze``, docs/models.md), ``("n/a",)`` for one without (the passive
    walkers, the bipedal SLIP).

    Raises
    ------
    ParameterError
        A mode not in :data:`FP_MODES`, or none.
    """
    from fowalk.model.registry import model_of

    fp = tuple(fp)
    for m in fp:
        if m not in FP_MODES:
            raise ParameterError(f"fp = {m!r} is not valid; valid: {', '.join(FP_MODES)}")
    if not fp:
        raise ParameterError(f"fp = () is not valid; valid: one or more of {', '.join(FP_MODES)}")
    has_law = callable(getattr(model_of(params).module, "freeze", None))
    if not has_law or getattr(params, "model", None) == "bslip":  # bslip: fixed attack angle
        return (NO_FEEDBACK,)
    return fp


def check_request(
    preset: Any,
    *,
    fp: Iterable[str] = FP_MODES,
    sigmas: Iterable[float] = SIGMAS,
    walkers: int = 200,
    max_steps: int = 1000,
    seed: int = 0,
    backend: str = "loky",
    scheduler: str | None = None,
) -> tuple[Any, str, tuple[str, ...], tuple[float, ...]]:
    """Refuse bad input before anything is computed.

    Returns
    -------
    params, label, modes, sigmas
        The preset's parameters, its label, the feedback modes it runs
        (:func:`feedback_modes`) and the roughnesses as floats.

    Raises
    ------
    ParameterError
        An unknown preset or mode; a sigma negative, not finite or over 1 m; walkers out
        of 1..10^6; max_steps < 1; a negative seed; an unknown backend, or a scheduler
        without the dask backend. The message names the field, the value and the valid
        range.
    """
    params, label = _resolve(preset)
    modes = feedback_modes(params, fp)
    sig = tuple(sigmas)
    if not sig:
        raise ParameterError(f"sigma = () is not valid; valid: one or more values in "
                             f"{VALID['sigma']} m")  # fmt: skip
    for s in sig:
        VALID["sigma"].check("sigma", s)
    for name, v in (("walkers", walkers), ("max_steps", max_steps), ("seed", seed)):
        VALID[name].check(name, v)
    if backend not in _BACKENDS:
        raise ParameterError(f"backend = {backend!r} is not valid; valid: {', '.join(_BACKENDS)}")
    if scheduler is not None and backend != "dask":
        raise ParameterError(f"scheduler = {scheduler!r} needs backend 'dask' "
                             f"(got {backend!r})")  # fmt: skip
    return params, label, modes, tuple(float(s) for s in sig)


@dataclass(frozen=True)
class RobustnessResult:
    """Both measures of one preset.

    Attributes
    ----------
    preset : str
        The preset's name (or the model's, for parameters given directly).
    fp : tuple of str
        The feedback modes run (``("on", "frozen")``, a subset, or ``("n/a",)``).
    sigmas : tuple of float
        Roughnesses (m).
    walkers, max_steps, seed : int
        The Monte Carlo request.
    gsn : dict of str to GSNResult
        :class:`fowalk.robustness.gsn.GSNResult` by mode.
    mfpt : dict of (str, float) to SurvivalEstimate
        :class:`fowalk.robustness.mfpt.SurvivalEstimate` by (mode, sigma).
    failures : dict of str to str
        Parts that raised instead of returning an outcome (``"gsn:on"``, ``"mfpt"``):
        their message. The other parts still ran.
    out : str or None
        The MFPT journal (NetCDF).
    elapsed_s : float
        Wall time (s).
    stage_seconds : dict of str to float
        Wall time of the GSN and of the MFPT (s).
    """

    preset: str
    fp: tuple[str, ...]
    sigmas: tuple[float, ...]
    walkers: int
    max_steps: int
    seed: int
    gsn: dict[str, Any] = field(default_factory=dict)
    mfpt: dict[tuple[str, float], Any] = field(default_factory=dict)
    failures: dict[str, str] = field(default_factory=dict)
    out: str | None = None
    elapsed_s: float = 0.0
    stage_seconds: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain JSON values: ``gsn`` {mode: ``GSNResult.to_dict()``}, ``mfpt`` {mode:
        {sigma_key: {estimate, interval, walkers, censored, falls, status, message}}}.

        ``estimate`` is the MFPT in steps (for status ``no_falls`` its 95 % lower bound); an
        unbounded end of ``interval`` is ``None``. A part that failed has status
        ``failed`` and its message, and ``None`` for its numbers.
        """
        gsn = {}
        for m in self.fp:
            if m in self.gsn:
                gsn[m] = self.gsn[m].to_dict()
            else:
                why = self.failures.get(f"gsn:{m}", "not computed")
                gsn[m] = {"status": "failed", "fp": m, "norm": None, "message": why}
        mfpt: dict[str, dict[str, dict]] = {}
        for m in self.fp:
            mfpt[m] = {sigma_key(s): self._cell(m, s) for s in self.sigmas}
        return {
            "preset": self.preset,
            "fp": list(self.fp),
            "sigmas": list(self.sigmas),
            "walkers": self.walkers,
            "max_steps": self.max_steps,
            "seed": self.seed,
            "gsn": gsn,
            "mfpt": mfpt,
            "failures": dict(self.failures),
            "out": self.out,
            "elapsed_s": self.elapsed_s,
            "stage_seconds": dict(self.stage_seconds),
        }

    def _cell(self, mode: str, sigma: float) -> dict:
        est = self.mfpt.get((mode, sigma))
        if est is None:
            why = self.failures.get("mfpt", "not computed")
            return {"estimate": None, "interval": None, "walkers": self.walkers,
                    "censored": None, "falls": None, "status": "failed",
                    "message": why}  # fmt: skip
        return {
            "estimate": _finite(est.mfpt),
            "interval": [_finite(v) for v in est.interval],
            "walkers": int(est.walkers),
            "censored": int(est.censored),
            "falls": int(est.falls),
            "status": getattr(est.status, "value", str(est.status)),
            "message": est.message,
        }


def _finite(v: Any) -> float | None:
    """``v`` as a float, or ``None`` when it is not finite (JSON has no infinity)."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _engine_fp(mode: str) -> str:
    # a model without a placement law runs as it is: the engines' "on"
    return "on" if mode == NO_FEEDBACK else mode


def _rekey(raw: Mapping, modes: tuple[str, ...], sigmas: tuple[float, ...]) -> dict:
    """``run_mfpt``'s estimates by (mode, sigma) of this run (its keys may spell the
    no-feedback mode as ``"on"`` and the sigmas as any float equal to ours)."""
    out = {}
    for (k_fp, k_s), est in raw.items():
        mode = NO_FEEDBACK if modes == (NO_FEEDBACK,) else str(k_fp)
        match = [s for s in sigmas if math.isclose(s, float(k_s), rel_tol=1e-12, abs_tol=0.0)]
        out[(mode, match[0] if match else float(k_s))] = est
    return out


def run_robustness(
    preset: Any,
    *,
    fp: Iterable[str] = FP_MODES,
    sigmas: Iterable[float] = SIGMAS,
    walkers: int = 200,
    max_steps: int = 1000,
    seed: int = 0,
    backend: str = "loky",
    scheduler: str | None = None,
    out: str | Path | None = None,
) -> RobustnessResult:
    """The gait sensitivity norm and the mean first-passage time of one preset.

    Parameters
    ----------
    preset : str or parameter dataclass
        A preset name (:data:`PRESETS`) or parameters of any model.
    fp : iterable of str
        Feedback modes, of ``("on", "frozen")``; a model without a foot-placement law
        runs ``("n/a",)`` instead (:func:`feedback_modes`).
    sigmas : iterable of float
        Standard deviations of the foothold heights (m), each in [0, 1].
    walkers : int
        Monte Carlo walkers per (mode, sigma), 1..10^6.
    max_steps : int
        Footholds (>= 1) after which a walker that has not fallen is censored.
    seed : int
        Seed of the ground profiles (``>= 0``).
    backend : {"loky", "dask", "serial"}
        Executor of the MFPT cells (:mod:`fowalk.sweeps`).
    scheduler : str, optional
        Dask scheduler address (``backend="dask"`` only).
    out : path, optional
        NetCDF journal of the MFPT cells; a rerun with the same request resumes it and
        never recomputes a finished block.

    Returns
    -------
    RobustnessResult

    Raises
    ------
    ParameterError
        Bad input (:func:`check_request`), before anything is computed.
    fowalk.robustness.mfpt.MFPTFileError
        ``out`` is corrupt or journals another request.
    """
    from fowalk.robustness.gsn import gait_sensitivity
    from fowalk.robustness.mfpt import MFPTFileError, run_mfpt

    tic = time.perf_counter()
    params, label, modes, sig = check_request(
        preset, fp=fp, sigmas=sigmas, walkers=walkers, max_steps=max_steps, seed=seed,
        backend=backend, scheduler=scheduler,
    )  # fmt: skip
    failures: dict[str, str] = {}
    gsn: dict[str, Any] = {}
    for m in modes:
        try:
            gsn[m] = gait_sensitivity(params, fp=_engine_fp(m))
        except Exception as exc:  # the part's failure is its outcome; the rest still runs
            _LOG.warning("robustness %s: the GSN (fp %s) failed: %s", label, m, exc,
                         exc_info=_LOG.isEnabledFor(logging.DEBUG))  # fmt: skip
            failures[f"gsn:{m}"] = f"{type(exc).__name__}: {exc}"
    t_gsn = time.perf_counter() - tic
    mfpt: dict[tuple[str, float], Any] = {}
    try:
        raw = run_mfpt(
            params, sig, fp=tuple(_engine_fp(m) for m in modes), n_walkers=walkers,
            max_steps=max_steps, seed=seed, backend=backend, scheduler=scheduler,
            out=None if out is None else str(out),
        )  # fmt: skip
        mfpt = _rekey(raw, modes, sig)
    except MFPTFileError:
        raise  # the journal holds another request: bad input, not an outcome of the run
    except Exception as exc:
        _LOG.warning("robustness %s: the MFPT failed: %s", label, exc,
                     exc_info=_LOG.isEnabledFor(logging.DEBUG))  # fmt: skip
        failures["mfpt"] = f"{type(exc).__name__}: {exc}"
    elapsed = time.perf_counter() - tic
    return RobustnessResult(
        preset=label, fp=modes, sigmas=sig, walkers=int(walkers), max_steps=int(max_steps),
        seed=int(seed), gsn=gsn, mfpt=mfpt, failures=failures,
        out=None if out is None else str(out), elapsed_s=elapsed,
        stage_seconds={"gsn_s": t_gsn, "mfpt_s": elapsed - t_gsn},
    )  # fmt: skip


# --- text of the numbers (the command line, the report and the notebook share it) -------
def gsn_text(d: Mapping[str, Any]) -> str:
    """One GSN of :meth:`RobustnessResult.to_dict` as short text: the norm, or the outcome
    (``unstable (max abs(λ) 1.234)``, ``no gait``, ``failed``)."""
    if d.get("norm") is not None:
        return f"{float(d['norm']):.3g}"
    status = str(d.get("status", "failed")).lower().replace("_", " ")
    lam = _finite(d.get("max_abs_multiplier"))
    if "unstable" in status and lam is not None:
        return f"unstable (max abs(λ) {lam:.3f})"
    return status


def mfpt_text(cell: Mapping[str, Any]) -> str:
    """One MFPT cell of :meth:`RobustnessResult.to_dict` as short text: ``412 [350, 487]``
    (steps, 95 % interval), ``> 5.4e+04`` (no walker fell: the lower bound) or the outcome."""
    status = str(cell.get("status", "failed")).lower()
    est = cell.get("estimate")
    if est is None:
        return status.replace("_", " ")
    if status == "no_falls":
        return f"> {est:.3g}"
    lo, hi = (cell.get("interval") or (None, None))[:2]
    band = f" [{_num(lo)}, {_num(hi)}]" if lo is not None or hi is not None else ""
    return f"{est:.3g}{band}" + ("" if status == "ok" else f" ({status.replace('_', ' ')})")


def _num(v: float | None) -> str:
    return "inf" if v is None else f"{v:.3g}"
