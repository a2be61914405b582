"""Two-parameter atlas maps: determinism across backends, resume, refused files, axes."""

import dataclasses

import numpy as np
import pytest

from fowalk import preset
from fowalk.atlas.maps import (
    MAPS,
    STATUSES,
    MapFileError,
    map_axes,
    read_map,
    run_map,
)
from fowalk.model.params import ParameterError
from fowalk.sweeps.gridfile import journal_dir

# A small map around case 2's own push-off (30 deg over 0.2 T) where the 1.2 m/s gait
# exists in every cell (the map of docs/performance.md shows it up to 34 deg at 0.2 T).
AXES = (("pushoff_angle_deg", 29.0, 31.0), ("pushoff_duration_frac", 0.18, 0.20))
N = (3, 3)


def _same(a, b) -> None:
    """Every data variable and coordinate identical (NaN equal to NaN), bit for bit."""
    assert set(a.data_vars) == set(b.data_vars)
    for k in a.data_vars:
        np.testing.assert_array_equal(a[k].values, b[k].values, err_msg=k)
    for k in a.coords:
        np.testing.assert_array_equal(a[k].values, b[k].values, err_msg=k)


@pytest.fixture(scope="module")
def serial_map(tmp_path_factory):
    out = tmp_path_factory.mktemp("map") / "serial.nc"
    ds = run_map("case2", AXES, n=N, out=out, backend="serial")
    return ds, out


@pytest.mark.slow
def test_serial_and_loky_give_identical_arrays(serial_map):
    ds, _ = serial_map
    ok = ds["status"].values == STATUSES.index("ok")
    # not vacuous: the map found gaits and evaluated their multipliers
    assert ok.sum() >= 6
    assert np.isfinite(ds["frozen_max_modulus"].values[ok]).all()
    assert (ds["done"].values == 1).all()
    # the speed is held by fp_offset_m: the corrector's tolerance (1e-10 of the scale)
    np.testing.assert_allclose(ds["speed"].values[ok], 1.2, rtol=1e-8)
    loky = run_map("case2", AXES, n=N, backend="loky", n_jobs=2)
    _same(ds, loky)


@pytest.mark.slow
def test_resume_after_an_interrupted_run_gives_the_same_file(serial_map, tmp_path):
    ds, full = serial_map
    out = tmp_path / "part.nc"
    part = run_map("case2", AXES, n=N, out=out, backend="serial", max_rows=1)
    assert part["done"].values.sum() == N[0]  # one row of the three
    assert part.attrs["computed_rows"] == 1
    done_first = read_map(out)["done"].values.copy()
    resumed = run_map("case2", AXES, n=N, out=out, backend="serial")
    assert resumed.attrs["computed_rows"] == N[1] - 1  # the saved row was not recomputed
    assert done_first.sum() == N[0]
    a, b = read_map(full), read_map(out)
    _same(a, b)
    assert {k: v for k, v in a.attrs.items()} == {k: v for k, v in b.attrs.items()}


def test_a_file_of_other_settings_is_refused_naming_them(serial_map):
    _, out = serial_map
    with pytest.raises(MapFileError, match=r"map\.speed = 1\.2 in the file, 1\.25 requested"):
        run_map("case2", AXES, n=N, out=out, backend="serial", speed=1.25)
    with pytest.raises(MapFileError, match=r"map\.x\.n = 3 in the file, 4 requested"):
        run_map("case2", AXES, n=(4, 3), out=out, backend="serial")
    with pytest.raises(ParameterError, match=r"params\.ka_ss_Nmprad = 440\.0 in the file"):
        run_map("case2", AXES, n=N, out=out, backend="serial", settings={"ka_ss_Nmprad": 450.0})


def test_a_file_that_is_not_a_map_is_refused(tmp_path):
    bad = tmp_path / "bad.nc"
    bad.write_bytes(b"not a netcdf file")
    with pytest.raises(MapFileError, match="not NetCDF-4"):
        run_map("case2", AXES, n=N, out=bad, backend="serial")


def test_map_axes_are_validated():
    p = preset("case2")
    axes = map_axes(AXES, p)
    assert (axes.x, axes.y) == ("pushoff_angle_deg", "pushoff_duration_frac")
    assert axes.x_range == (29.0, 31.0)
    with pytest.raises(ParameterError, match="map = 'nope' is not valid"):
        map_axes("nope")
    with pytest.raises(ParameterError, match="must differ"):
        map_axes((("foot_length_m", 0.2, 0.3), ("foot_length_m", 0.2, 0.3)))
    with pytest.raises(ParameterError, match="lo < hi"):
        map_axes((("foot_length_m", 0.3, 0.2), ("ka_ss_Nmprad", 300.0, 500.0)))
    with pytest.raises(ParameterError, match="not a continuous parameter|is a choice"):
        map_axes((("ankle_reading", 0.0, 1.0), ("ka_ss_Nmprad", 300.0, 500.0)), p)
    with pytest.raises(ParameterError, match="out of range|not valid"):
        map_axes((("foot_length_m", 0.2, 3.0), ("ka_ss_Nmprad", 300.0, 500.0)), p)
    # every named map sweeps two continuous fields of the walker over their a-priori
    # ranges: OPEN_PARAMETERS, [0, 1] for a blend (map_axes checks them against the fields)
    from fowalk.model.walker import OPEN_PARAMETERS

    bounds = {op.field: (op.lo, op.hi) for op in OPEN_PARAMETERS}
    fields = {f.name: f for f in dataclasses.fields(p)}
    for name in MAPS:
        m = map_axes(name, p)
        for f, r in ((m.x, m.x_range), (m.y, m.y_range)):
            assert "valid" in fields[f].metadata and "choices" not in fields[f].metadata
            assert r == ((0.0, 1.0) if f.endswith("_blend") else bounds[f])


def test_bad_arguments_are_named_errors():
    with pytest.raises(ParameterError, match="backend = 'mpi'"):
        run_map("case2", AXES, n=N, backend="mpi")
    with pytest.raises(ParameterError, match="n = 1"):
        run_map("case2", AXES, n=1)
    with pytest.raises(ParameterError, match="speed = -1"):
        run_map("case2", AXES, n=N, speed=-1.0)
    with pytest.raises(ParameterError, match="frozen_readings"):
        run_map("case2", AXES, n=N, frozen_readings=("heel",))


@pytest.mark.slow
def test_draw_atlas_map_draws_into_the_given_axes(serial_map, tmp_path):
    import matplotlib
    from matplotlib.figure import Figure

    from fowalk.viz.atlas import draw_atlas_map, plot_atlas_map

    backend = matplotlib.get_backend()
    ds, out = serial_map
    fig = Figure()
    ax = fig.subplots()
    assert draw_atlas_map(ds, ax=ax, reading="leg-angle") is ax
    assert ax.collections  # the image (and any outline)
    assert plot_atlas_map(out, tmp_path / "map.png").stat().st_size > 0
    assert matplotlib.get_backend() == backend
    with pytest.raises(ValueError, match="reading = 'heel'"):
        draw_atlas_map(ds, ax=ax, reading="heel")


def test_bench_atlas_bad_cell_count_exits_2(capsys):
    from fowalk.cli import main

    assert main(["bench", "--atlas", "--n", "1"]) == 2
    assert "--n = 1 is out of range; valid range [2, 512]" in capsys.readouterr().err
    assert main(["bench", "--atlas", "--preset", "case1"]) == 2


@pytest.mark.slow
def test_a_killed_run_loses_no_finished_row(serial_map, tmp_path, monkeypatch):
    """A run killed before its final write leaves its rows in the journal only: a reader
    sees them, and the resumed map is the uninterrupted one."""
    import fowalk.atlas.maps as maps

    ds, full = serial_map
    out = tmp_path / "killed.nc"
    real, calls = maps.write_dataset, []

    def write_then_die(path, data):
        calls.append(path)
        if len(calls) > 1:  # the final merge of the journal into the file: killed here
            raise KeyboardInterrupt
        real(path, data)

    monkeypatch.setattr(maps, "write_dataset", write_then_die)
    with pytest.raises(KeyboardInterrupt):
        run_map("case2", AXES, n=N, out=out, backend="serial", max_rows=2)
    monkeypatch.undo()
    assert journal_dir(out).is_dir()
    seen = read_map(out)
    assert seen["done"].values.sum() == 2 * N[0]  # both rows, from the journal
    _same(seen.isel({AXES[1][0]: slice(0, 2)}), ds.isel({AXES[1][0]: slice(0, 2)}))
    resumed = run_map("case2", AXES, n=N, out=out, backend="serial")
    assert resumed.attrs["computed_rows"] == 1
    assert not journal_dir(out).exists()
    _same(read_map(full), read_map(out))
