"""Where models come from: the built-in models, installed packages, and files.

A model is found by name among the built-in models (:data:`BUILTIN`, imported on first
use), then among the entry points of the group ``fowalk.models`` (an installed package
registers ``name = "package.module"``), or loaded from a ``.py`` file path. A preset name
(``case2``, ``simplest-walker``) is looked up in the presets of every built-in model.
"""

from __future__ import annotations

from functools import cache
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from fowalk.model.interface import Model, ModelError, load_model
from fowalk.model.params import ParameterError

__all__ = ["BUILTIN", "ENTRY_POINT_GROUP", "available", "get_model", "model_of", "preset"]

#: Built-in models: name -> module (imported when first asked for).
BUILTIN: dict[str, str] = {
    "walker": "fowalk.model.walker",
    "rimless-wheel": "fowalk.models.rimless_wheel",
    "simplest-walker": "fowalk.models.simplest_walker",
    "compass-gait": "fowalk.models.compass_gait",
}
#: Entry-point group under which installed packages register models.
ENTRY_POINT_GROUP = "fowalk.models"

_BY_PARAMS: dict[type, Model] = {}


def _register(m: Model) -> Model:
    _BY_PARAMS[m.params_cls] = m
    return m


def _entry_points() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def available() -> list[str]:
    """Names of the built-in and installed models."""
    return [*BUILTIN, *(n for n in _entry_points() if n not in BUILTIN)]


@cache
def _by_name(name: str) -> Model:
    if name in BUILTIN:
        return _register(load_model(BUILTIN[name]))
    eps = _entry_points()
    if name in eps:
        target = eps[name].value.split(":")[0]
        return _register(load_model(target))
    raise ModelError(f"model = {name!r} is not valid; choose one of: {', '.join(available())}, "
                     f"or give a path to a .py file")  # fmt: skip


@cache
def _by_path(path: str) -> Model:
    return _register(load_model(path))


def get_model(name_or_path: str | Path) -> Model:
    """The model named ``name_or_path`` (built-in or installed) or in that ``.py`` file."""
    text = str(name_or_path)
    if text.endswith(".py"):
        return _by_path(str(Path(text).resolve()))
    return _by_name(text)


def model_of(params: Any) -> Model:
    """The model whose parameter class ``params`` is an instance of."""
    cls = type(params)
    if cls not in _BY_PARAMS:
        for name in BUILTIN:  # a built-in parameter class made before its model was loaded
            m = _by_name(name)
            if m.params_cls is cls:
                break
    try:
        return _BY_PARAMS[cls]
    except KeyError:
        raise ModelError(
            f"no loaded model has parameters of type {cls.__name__}; load its model first "
            f"(fowalk.model.registry.get_model)"
        ) from None


def preset(name: str, model: str | Path | None = None) -> Any:
    """The parameters of preset ``name``: of ``model`` if given, else of whichever built-in
    model has a preset of that name."""
    if model is not None:
        return get_model(model).preset(name)
    for m in BUILTIN:
        mod = get_model(m)
        if name in mod.presets:
            return mod.presets[name]
    names = [n for m in BUILTIN for n in get_model(m).presets]
    raise ParameterError(f"preset = {name!r} is not valid; choose one of: {', '.join(names)}")
