"""Command-line interface: ``fowalk report | simulate | plot | orbit | floquet | basin |
switch-off | compare | continue | atlas | robustness | params | models | bench``.

The commands that take parameters select the model with ``--preset NAME`` (a preset of
any built-in model) or ``--model NAME|path/to/model.py`` (a built-in, installed or file
model; ``--preset`` then chooses among its presets).

Bad input (an unknown parameter, a value out of range, NaN or an infinity, a missing or
corrupt file, a model file that is missing, fails to import or breaks the model interface,
a walker-only command given another model) prints one line ``error: ...`` naming the
field or option, the value and the valid range, and exits with code 2; no traceback.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from fowalk.cli import (
    atlas,
    basin,
    compare,
    continuation,
    report,
    robustness,
    run,
    stability,
    switchoff,
)
from fowalk.cli.common import Parser, UsageError, configure_logging
from fowalk.cli.common import validate_options as _validate_options

__all__ = ["build_parser", "main"]

_DESCRIPTION = """\
Stability analysis of reduced-order walking models: simulate the forced-oscillation walker
(with ankles and feet, its point-foot baseline, the bipedal SLIP), find its periodic gaits
and their Floquet multipliers with and without foot-placement feedback, map basins of
attraction, and compare the gaits with human walking data. The classic passive walkers are
built in, and any model written on the model interface runs too (--model FILE.py; see
`fowalk models` and docs/models.md)."""

_EPILOG = """\
Start with `fowalk report` (every answer in one run) or `fowalk COMMAND --help`.
Every command runs the compiled engine unless given `--engine reference`. Bad input exits
with code 2 and one `error:` line naming the option or parameter, its value and its range."""


def build_parser() -> Parser:
    """The ``fowalk`` argument parser, with every command registered."""
    import argparse

    ap = Parser(
        prog="fowalk", description=_DESCRIPTION, epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    verbosity = ap.add_mutually_exclusive_group()
    verbosity.add_argument("-q", "--quiet", action="store_true",
                           help="only warnings and errors on stderr")  # fmt: skip
    verbosity.add_argument("-v", "--verbose", action="store_true",
                           help="also debugging messages on stderr")  # fmt: skip
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="COMMAND")
    for commands in (run, stability, report, basin, switchoff, compare, continuation, atlas,
                     robustness):  # fmt: skip
        commands.add_parsers(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``fowalk`` console script; returns the exit code."""
    from fowalk.model.interface import ModelError
    from fowalk.model.params import ParameterError

    try:
        args = build_parser().parse_args(argv)
        configure_logging(quiet=args.quiet, verbose=args.verbose)
        _validate_options(args)
        return args.func(args)
    except (ParameterError, ModelError, UsageError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
