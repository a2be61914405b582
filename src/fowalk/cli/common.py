"""Shared pieces of the commands: the usage error, the parser, numeric options and parameters.

Every numeric option is an :class:`Option`: its flag, its :class:`~fowalk.model.params.Range`
(unit and valid values) and its help, declared once. :meth:`Option.add` registers it on a
command's parser, and :func:`validate_options` checks every registered option of the
command that ran with :meth:`Range.check <fowalk.model.params.Range.check>`, the same test
the parameter fields go through. A bad value (NaN, an infinity, out of range, not a
number) is a :class:`~fowalk.model.params.ParameterError` naming the option, the value
and the valid range: exit code 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fowalk.model.params import Range

__all__ = [
    "Option",
    "Parser",
    "Selection",
    "UnsupportedModel",
    "UsageError",
    "add_param_args",
    "configure_logging",
    "fmt",
    "options_of",
    "params_from_args",
    "require_walker",
    "select_model",
    "validate_options",
]

#: The namespace attribute under which each command's parser lists its options.
_OPTIONS = "_numeric_options"


class UsageError(Exception):
    """Bad input from the command line (exit code 2)."""


class Parser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors raise :class:`UsageError`.

    argparse would print the usage and exit; raising lets ``main`` print the one-line
    ``error: ...`` of every other bad input and return 2 (also when called in-process).
    """

    def error(self, message: str):  # noqa: D102 (argparse's hook)
        raise UsageError(f"{message} (see {self.prog} --help)")


@dataclass(frozen=True)
class Option:
    """A numeric command-line option: its flag, valid values with unit, and help text.

    Parameters
    ----------
    flag : str
        The option, e.g. ``"--duration"``.
    valid : Range
        Valid values and unit; each value of the option must pass ``valid.check``.
    help : str
        Help text; the unit and the valid range are appended.
    convert : callable, optional
        Text -> value (a number or a tuple of numbers, each checked); default ``int`` or
        ``float`` by ``valid.integer``. It raises ``ValueError`` for text it cannot read.
    metavar : str, optional
    """

    flag: str
    valid: Range
    help: str
    convert: Callable[[str], Any] | None = None
    metavar: str | None = None

    @property
    def dest(self) -> str:
        """The namespace attribute argparse stores the value under."""
        return self.flag.lstrip("-").replace("-", "_")

    def parse(self, text: str) -> Any:
        """argparse ``type``: read the text; refuse what is not a number, naming the range."""
        conv = self.convert or (int if self.valid.integer else float)
        try:
            return conv(text)
        except ValueError:
            unit = f" {self.valid.unit}" if self.valid.unit else ""
            if self.convert is not None:
                what = f"is not valid; expected {self.metavar}, each in"
            else:
                what = f"is not {'an integer' if self.valid.integer else 'a number'}; valid range"
            raise argparse.ArgumentTypeError(f"{text!r} {what} {self.valid}{unit}") from None

    def check(self, value: Any) -> Any:
        """Return ``value`` (every element of a tuple) if valid, else raise ParameterError."""
        for v in value if isinstance(value, tuple) else (value,):
            self.valid.check(self.flag, v)
        return value

    def add(self, parser: argparse.ArgumentParser, *, default: Any = None) -> None:
        """Add the option to ``parser`` and list it for :func:`validate_options`."""
        unit = f" {self.valid.unit}" if self.valid.unit else ""
        dflt = "" if default is None else f"; default {default}"
        parser.add_argument(
            self.flag, type=self.parse, default=default, metavar=self.metavar,
            help=f"{self.help} (valid {self.valid}{unit}{dflt})",
        )  # fmt: skip
        parser.set_defaults(**{_OPTIONS: (*(parser.get_default(_OPTIONS) or ()), self)})


def options_of(parser: argparse.ArgumentParser) -> tuple[Option, ...]:
    """The options registered on one command's parser (:meth:`Option.add`)."""
    return tuple(parser.get_default(_OPTIONS) or ())


def validate_options(args: argparse.Namespace) -> None:
    """Check every numeric option of the command that ran; raise ParameterError if bad."""
    for opt in getattr(args, _OPTIONS, ()):
        value = getattr(args, opt.dest)
        if value is not None:
            opt.check(value)


def count_pair(text: str, sep: str) -> tuple[int, ...]:
    vals = tuple(int(p) for p in str(text).lower().split(sep))
    if len(vals) not in (1, 2):
        raise ValueError(text)
    return vals * 2 if len(vals) == 1 else vals


# --- the numeric options, each declared once ---------------------------------------------
_POS = {"open_lo": True}
DURATION = Option("--duration", Range(0.0, 1e5, "s", **_POS), "simulated time")
RTOL = Option("--rtol", Range(0.0, 1e-2, open_lo=True, open_hi=True), "integrator tolerance")


#: The preset of a command given neither ``--preset`` nor ``--model``.
DEFAULT_PRESET = "case2"


class UnsupportedModel(UsageError):
    """A command that needs one kind of model was given another (exit code 2)."""


@dataclass(frozen=True)
class Selection:
    """The model and parameters a command runs: ``--model``, ``--preset``, ``--params``
    and ``--set`` resolved.

    Attributes
    ----------
    model : fowalk.model.interface.Model
        The selected model.
    preset : str
        The preset the parameters start from.
    params : parameter dataclass
        The preset with the ``--params`` file and the ``--set`` overrides applied (validated
        against the model's field metadata).
    """

    model: Any
    preset: str
    params: Any

    @property
    def is_walker(self) -> bool:
        """Whether the model is the forced-oscillation walker family."""
        from fowalk.model.params import WalkerParams

        return isinstance(self.params, WalkerParams)


def select_model(args: argparse.Namespace) -> Selection:
    """Resolve ``--model``, ``--preset``, ``--params`` and ``--set`` of ``args``.

    Without ``--model``, ``--preset`` (default :data:`DEFAULT_PRESET`) is looked up among
    the presets of every built-in model (:func:`fowalk.model.registry.preset`). With
    ``--model NAME`` (built-in or installed, entry-point group ``fowalk.models``) or ``--model
    path/to/model.py``, ``--preset`` chooses among that model's presets (default its first).
    The result is stored on ``args`` (a second call returns it), and ``args.preset`` is set
    to the resolved preset name, which the commands use as a label.

    Raises
    ------
    fowalk.model.interface.ModelError
        The model file does not exist, fails to import or lacks a name the interface needs.
    fowalk.model.params.ParameterError
        An unknown preset or parameter, or a value out of its range.
    """
    cached = getattr(args, "_selection", None)
    if cached is not None:
        return cached
    from fowalk.model import registry
    from fowalk.model.params import load_overrides, parse_set, with_overrides

    name = args.preset
    if getattr(args, "model", None):
        model = registry.get_model(args.model)
        name = name or next(iter(model.presets))
        p = model.preset(name)
    else:
        name = name or DEFAULT_PRESET
        p = registry.preset(name)
        model = registry.model_of(p)
    if args.params:
        p = with_overrides(p, load_overrides(args.params))
    if args.set:
        p = with_overrides(p, parse_set(args.set))
    sel = Selection(model=model, preset=name, params=p)
    args._selection = sel
    args.preset = name
    return sel


def params_from_args(args: argparse.Namespace):
    """The parameters of :func:`select_model`: the preset with the ``--params`` file and
    ``--set`` overrides."""
    return select_model(args).params


def require_walker(sel: Selection, command: str, why: str) -> None:
    """Refuse a model other than the walker family for ``command`` (:class:`UnsupportedModel`,
    exit code 2); ``why`` says what the command needs that only the walker has."""
    if not sel.is_walker:
        from fowalk.model.params import PRESETS

        raise UnsupportedModel(
            f"fowalk {command} is for the walker model only ({why}); model "
            f"{sel.model.name!r} (preset {sel.preset!r}) is not; valid presets: "
            f"{', '.join(PRESETS)}"
        )


def add_param_args(sp: argparse.ArgumentParser) -> None:
    """Add ``--model``, ``--preset``, ``--params`` and ``--set`` to a command's parser."""
    sp.add_argument(
        "--model", default=None, metavar="NAME|FILE.py",
        help="the model: a built-in or installed model name (see fowalk models) or a "
        "model module's .py file (docs/models.md); default: the model of --preset",
    )  # fmt: skip
    sp.add_argument(
        "--preset", default=None, metavar="NAME",
        help=f"parameter preset (default {DEFAULT_PRESET}; with --model: that model's first)",
    )  # fmt: skip
    sp.add_argument("--params", metavar="FILE", help="TOML or JSON file of overrides")
    sp.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override one parameter (repeatable)"
    )


class _StderrHandler(logging.StreamHandler):
    """A stream handler that writes to whatever ``sys.stderr`` is at the time of writing
    (pytest's capture, a redirected stream), not the one it was created with."""

    @property
    def stream(self):  # noqa: D102
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def configure_logging(*, quiet: bool = False, verbose: bool = False) -> None:
    """Send the ``fowalk`` logger to stderr with a plain format, at INFO (default), WARNING
    (``quiet``) or DEBUG (``verbose``)."""
    from fowalk.util import get_logger

    log = get_logger()
    log.setLevel(logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO)
    if not any(isinstance(h, _StderrHandler) for h in log.handlers):
        h = _StderrHandler()
        h.setFormatter(logging.Formatter("%(message)s"))
        log.addHandler(h)
        log.propagate = False


def fmt(v: Any, spec: str = ".3f") -> str:
    """``v`` formatted with ``spec``, or ``n/a`` for ``None``."""
    return "n/a" if v is None else format(v, spec)


def emit(obj: Any, args: argparse.Namespace) -> bool:
    """Write ``obj`` as JSON to ``--out`` (if given) and print it on one line with ``--json``.

    Returns whether it was printed, so that a command prints its text summary otherwise.
    """
    from fowalk.util import atomic_write_bytes, dumps

    if getattr(args, "out", None):
        atomic_write_bytes(args.out, dumps(obj, indent=1).encode())
    if getattr(args, "json", False):
        print(dumps(obj))
        return True
    return False


def has_feedback(params: Any) -> bool:
    """Whether the model of ``params`` has a feedback law that ``--fp off`` freezes (it
    declares ``freeze``; docs/models.md)."""
    from fowalk.model.registry import model_of

    return callable(getattr(model_of(params).module, "freeze", None))


def check_fp(args: argparse.Namespace, params: Any) -> None:
    """``--fp off`` for a model without feedback is a usage error (exit code 2)."""
    if getattr(args, "fp", "on") == "off" and not has_feedback(params):
        from fowalk.model.registry import model_of

        raise UsageError(f"--fp off: model {model_of(params).name!r} has no feedback to switch "
                         f"off (it declares no freeze(); docs/models.md)")  # fmt: skip
