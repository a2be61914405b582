"""``fowalk robustness``: how large a disturbance does a gait survive?

The gait sensitivity norm (foot placement on and frozen) and the mean first-passage time
on Gaussian ground of each roughness ``--sigma`` (:func:`fowalk.robustness.run.run_robustness`).
Every option is checked before anything is computed: a sigma negative, not finite or over
1 m, ``--max-steps`` below 1, ``--walkers`` out of 1..10^6, an unknown preset, ``--fp off``
for a model without a foot-placement law, or a scheduler without dask is a named error
with exit code 2. A part that fails while running is an outcome in the output.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fowalk.cli.common import DEFAULT_PRESET, Option, UsageError
from fowalk.robustness.run import SIGMAS, VALID

__all__ = ["add_parsers", "cmd_robustness", "request_from_args"]


def _floats(text: str) -> tuple[float, ...]:
    """``0.002,0.005`` -> (0.002, 0.005); text that is not a number raises ValueError."""
    items = [t.strip() for t in str(text).split(",") if t.strip()]
    if not items:
        raise ValueError(text)
    return tuple(float(t) for t in items)


SIGMA = Option("--sigma", VALID["sigma"], "standard deviations of the foothold heights "
               f"(default {','.join(f'{x:g}' for x in SIGMAS)})",
               convert=_floats, metavar="S[,S...]")  # fmt: skip
WALKERS = Option("--walkers", VALID["walkers"], "Monte Carlo walkers per feedback mode and sigma")
MAX_STEPS = Option("--max-steps", VALID["max_steps"],
                   "footholds after which a walker that has not fallen is censored")  # fmt: skip
SEED = Option("--seed", VALID["seed"], "seed of the ground profiles")

#: ``--fp`` -> the feedback modes of :func:`fowalk.robustness.run.run_robustness`.
FP = {"on": ("on",), "off": ("frozen",), "both": ("on", "frozen")}


def request_from_args(args: argparse.Namespace) -> dict:
    """The keywords of :func:`~fowalk.robustness.run.run_robustness` given on the command
    line (the preset included)."""
    return {
        "preset": args.preset,
        "fp": FP[args.fp],
        "sigmas": SIGMAS if args.sigma is None else args.sigma,
        "walkers": args.walkers,
        "max_steps": args.max_steps,
        "seed": args.seed,
        "backend": args.backend,
        "scheduler": args.scheduler,
        "out": args.out,
    }


def cmd_robustness(args: argparse.Namespace) -> int:
    """``fowalk robustness``: run both measures; print a table (or one JSON object)."""
    from fowalk.robustness.run import NO_FEEDBACK, check_request, run_robustness
    from fowalk.util import atomic_write_bytes, dumps

    if args.scheduler and args.backend != "dask":
        raise UsageError(f"--scheduler needs --backend dask (got --backend {args.backend})")
    request = request_from_args(args)
    check = {k: v for k, v in request.items() if k != "out"}
    modes = check_request(**check)[2]  # exit 2 before any computation
    if args.fp == "off" and modes == (NO_FEEDBACK,):
        raise UsageError(f"--fp off: preset {args.preset!r} has no foot-placement law to "
                         f"freeze (fp n/a); use --fp on or both")  # fmt: skip
    from fowalk.robustness.mfpt import MFPTFileError

    try:
        result = run_robustness(request.pop("preset"), **request)
    except MFPTFileError as exc:  # --out names a corrupt file or another request's journal
        raise UsageError(f"--out {args.out}: {exc}") from None
    summary = result.to_dict()
    if args.out:  # the summary next to the journal: rob.nc -> rob.json
        atomic_write_bytes(Path(args.out).with_suffix(".json"), dumps(summary, indent=1).encode())
    if args.json:
        print(dumps(summary))
    else:
        _print(summary)
    return 0


def _print(s: dict) -> None:
    from tabulate import tabulate

    from fowalk.robustness.run import gsn_text, mfpt_text, sigma_key

    print(f"fowalk robustness: preset {s['preset']}, {s['walkers']} walkers of up to "
          f"{s['max_steps']} steps per cell, seed {s['seed']}, {s['elapsed_s']:.0f} s")  # fmt: skip
    head = ["fp", "GSN", *(f"MFPT (steps), sigma {sigma_key(x)} m" for x in s["sigmas"])]
    body = [
        [m, gsn_text(s["gsn"][m]), *(mfpt_text(s["mfpt"][m][sigma_key(x)]) for x in s["sigmas"])]
        for m in s["fp"]
    ]
    print(tabulate(body, headers=head, disable_numparse=True))
    for m in s["fp"]:
        g = s["gsn"][m]
        if g.get("norm") is None and g.get("message"):
            print(f"  GSN fp {m}: {g['message']}")
        for x in s["sigmas"]:
            c = s["mfpt"][m][sigma_key(x)]
            if c["status"] not in ("ok", "no_falls"):
                print(f"  MFPT fp {m}, sigma {sigma_key(x)} m: {c['status']}: {c['message']}")
    if s.get("out"):
        print(f"  journal {s['out']} (a rerun resumes it); summary "
              f"{Path(s['out']).with_suffix('.json')}")  # fmt: skip


def add_parsers(sub) -> None:
    """Register ``fowalk robustness`` on the CLI's subparsers."""
    sp = sub.add_parser("robustness", help="how large a disturbance a gait survives: gait "
                        "sensitivity norm and mean first-passage time on rough ground")  # fmt: skip
    sp.add_argument("--preset", default=DEFAULT_PRESET, metavar="NAME",
                    help=f"the preset (default {DEFAULT_PRESET}; fowalk models lists "
                    "them)")  # fmt: skip
    sp.add_argument("--fp", choices=list(FP), default="both",
                    help="foot placement on, frozen at the gait's values (off), or both "
                    "(default; a model without a placement law runs once, fp n/a)")  # fmt: skip
    SIGMA.add(sp, default=None)
    WALKERS.add(sp, default=200)
    MAX_STEPS.add(sp, default=1000)
    SEED.add(sp, default=0)
    sp.add_argument("--backend", choices=["loky", "dask", "serial"], default="loky")
    sp.add_argument("--scheduler", default=None, metavar="ADDRESS", help="dask scheduler")
    sp.add_argument("--out", default=None, metavar="FILE.nc",
                    help="NetCDF journal of the Monte Carlo cells (a rerun resumes it); the "
                    "summary is written next to it as FILE.json")  # fmt: skip
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_robustness)
