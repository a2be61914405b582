"""The readings registry (``fowalk.model.walker_readings``) against the parameter fields.

The registry is data the claim atlas trusts: every option must be valid parameters, every
blend a [0, 1] field that is 0 in today's presets and whose end point 1 is one of the
reading's discrete options (the same runtime vector, so the same model bit for bit), and
every open parameter's range must lie inside its field's valid range and contain the
presets' value (a branch from the preset goes both ways to the bounds).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fowalk.model import walker
from fowalk.model.params import ParameterError, WalkerParams, preset
from fowalk.model.registry import model_of
from fowalk.model.walker_readings import (
    OPEN_PARAMETERS,
    READINGS,
    combinations,
    open_parameter,
    reading,
)

FIELDS = {f.name: f for f in dataclasses.fields(WalkerParams)}
ANKLE_PRESETS = ("case1", "case2", "case3")


def test_model_module_exports_the_registry():
    # the atlas reads the readings from the model module of the parameters
    mod = model_of(preset("case2")).module
    assert mod.READINGS is READINGS and mod.OPEN_PARAMETERS is OPEN_PARAMETERS
    assert walker.READINGS is READINGS


def test_names_unique():
    assert len({r.name for r in READINGS}) == len(READINGS)
    assert len({o.field for o in OPEN_PARAMETERS}) == len(OPEN_PARAMETERS)
    for r in READINGS:
        assert len(set(r.option_names)) == len(r.options)
        assert r.default in r.option_names
        assert r.source


@pytest.mark.parametrize("name", ANKLE_PRESETS)
def test_default_options_are_the_presets(name):
    """The default option of every reading is what the presets use: applying the default
    combination changes nothing."""
    p = preset(name)
    (default,) = combinations()[:1]
    assert dataclasses.replace(p, **default) == p
    for r in READINGS:
        assert all(getattr(p, k) == v for k, v in r.settings(r.default).items())


def test_every_option_is_valid_params():
    p = preset("case2")
    for r in READINGS:
        for option, settings in r.options:
            q = dataclasses.replace(p, **settings)  # raises ParameterError if invalid
            assert all(getattr(q, k) == v for k, v in settings.items()), (r.name, option)


def test_blends_are_unit_fields_zero_by_default():
    for r in READINGS:
        if r.blend is None:
            continue
        f = FIELDS[r.blend]
        assert f.type in ("float", float) and f.metadata["range"] == (0.0, 1.0), r.blend
        assert f.default == 0.0
        for name in ANKLE_PRESETS:
            assert getattr(preset(name), r.blend) == 0.0


def test_blend_end_point_is_a_discrete_option():
    """Blend 1 from the default option is one of the other options: the same runtime
    vector, hence the same model in every backend."""
    p = preset("case2")
    for r in READINGS:
        if r.blend is None:
            continue
        base = dataclasses.replace(p, **r.settings(r.default))
        end = dataclasses.replace(base, **{r.blend: 1.0}).vector()
        others = [dataclasses.replace(p, **r.settings(o)).vector() for o in r.option_names
                  if o != r.default]  # fmt: skip
        assert any(np.array_equal(end, v) for v in others), r.name
        # and blend 0 is the default option itself
        assert np.array_equal(dataclasses.replace(base, **{r.blend: 0.0}).vector(), base.vector())


def test_open_parameters_inside_field_ranges():
    for o in OPEN_PARAMETERS:
        f = FIELDS[o.field]
        assert "valid" in f.metadata, o.field  # a float field, not a choice or a flag
        assert o.lo < o.hi and o.width == o.hi - o.lo
        assert f.metadata["valid"].contains(o.lo) and f.metadata["valid"].contains(o.hi)
        assert o.why
        for name in ANKLE_PRESETS:
            v = getattr(preset(name), o.field)
            assert o.lo <= v <= o.hi, (o.field, name, v)
    # the blends are not open parameters: their range is [0, 1] by definition
    blends = {r.blend for r in READINGS}
    assert not blends & {o.field for o in OPEN_PARAMETERS}


def test_open_parameter_bounds_are_valid_params():
    p = preset("case2")
    for o in OPEN_PARAMETERS:
        for v in (o.lo, o.hi):
            try:
                dataclasses.replace(p, **{o.field: v})
            except ParameterError as exc:  # only cross-field rules may refuse an end alone
                pytest.fail(f"{o.field} = {v}: {exc}")


def test_combinations_product_default_first():
    combos = combinations()
    n = math.prod(len(r.options) for r in READINGS)
    assert len(combos) == n
    assert len({tuple(sorted(c.items())) for c in combos}) == n  # all distinct
    keys = {k for r in READINGS for _, s in r.options for k in s}
    assert all(set(c) == keys for c in combos)  # every combination names every field
    assert combos[0] == {k: v for r in READINGS for k, v in r.settings(r.default).items()}
    p = preset("case2")
    for c in combos:
        dataclasses.replace(p, **c)  # every combination is valid params


def test_combinations_orbit_changing_only():
    combos = combinations(orbit_changing_only=True)
    moving = [r for r in READINGS if r.orbit_changing]
    assert len(combos) == math.prod(len(r.options) for r in moving)
    frozen = {k for r in READINGS if not r.orbit_changing for _, s in r.options for k in s}
    assert frozen and not any(frozen & set(c) for c in combos)
    assert combinations(()) == [{}]


def test_lookup_errors_name_the_valid_values():
    with pytest.raises(KeyError, match="toe_contact"):
        reading("nope")
    with pytest.raises(KeyError, match="foot_length_m"):
        open_parameter("nope")
    with pytest.raises(KeyError, match="vertical-neutral"):
        reading("ankle").settings("nope")
