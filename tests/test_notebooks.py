"""Execute every notebook in notebooks/ (short simulations) and check its figures.

The kernel is the interpreter running the tests: a ``python3`` kernelspec pointing at
``sys.executable`` is written to a temporary ``JUPYTER_PATH`` (searched first), so a
``python3`` kernelspec installed elsewhere (user or system) cannot pick another Python.
The kernel inherits the environment: ``FOWALK_QUICK=1``, ``FOWALK_FIG_DIR`` = a temporary
folder, and ``PYTHONPATH`` with the folder holding the imported ``fowalk`` (so a source
checkout works as well as ``pip install -e``).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

import fowalk

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NB_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.ipynb"))
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
CELL_TIMEOUT_S = 600
#: Figures each notebook must save (any other notebook must save at least one PNG).
EXPECTED = {
    "01_model_and_inputs.ipynb": [
        "fig3_leg_length.png",
        "fig5_pushoff.png",
        "fig7_stiffness.png",
        "fig8_transitions.png",
        "fig8_transitions_point_foot.png",
    ],
    "02_gait_vs_human.ipynb": ["fig9_human.png"],
    "03_point_foot_vs_ankle.ipynb": ["fig10_point_foot.png"],
    "04_floquet_spectra.ipynb": ["floquet_spectra.png"],
    "05_basins.ipynb": ["basin_case2_fpon.png", "basin_case2_fpoff.png"],
    "06_switch_off.ipynb": ["fig11_switch_off_case2.png", "fig11_switch_off_point-foot.png"],
    "07_continuation.ipynb": ["continuation_simplest_walker.png", "continuation_case2.png"],
    "08_claim_atlas.ipynb": ["atlas_map_case2_pushoff.png", "atlas_branches_case2.png"],
    "09_robustness.ipynb": ["robustness_survival.png"],
}


@pytest.fixture(scope="module")
def kernel_env(tmp_path_factory):
    """A python3 kernelspec for this interpreter, and the kernel's environment."""
    jp = tmp_path_factory.mktemp("jupyter")
    spec = jp / "kernels" / "python3"
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    spec.joinpath("kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": "Python 3 (tests)", "language": "python"})
    )
    src = str(Path(fowalk.__file__).resolve().parents[1])
    env = {
        "JUPYTER_PATH": os.pathsep.join([str(jp), os.environ.get("JUPYTER_PATH", "")]),
        "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]),
        "FOWALK_QUICK": "1",
        "MPLBACKEND": "Agg",
    }
    saved = {k: os.environ.get(k) for k in [*env, "FOWALK_FIG_DIR"]}
    os.environ.update(env)
    yield env
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def _execute(nb, cwd: Path) -> None:
    client = nbclient.NotebookClient(
        nb,
        kernel_name="python3",
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(cwd)}},
    )
    client.execute()


def test_kernel_is_this_interpreter(kernel_env, tmp_path):
    code = "import sys, fowalk\nprint(sys.executable)\nprint(fowalk.__file__)"
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(code)])
    _execute(nb, tmp_path)
    out = nb.cells[0].outputs[0]["text"].split()
    assert out[0] == sys.executable
    assert Path(out[1]).resolve() == Path(fowalk.__file__).resolve()


def test_notebooks_found():
    assert {p.name for p in NOTEBOOKS} >= set(EXPECTED)


@pytest.mark.slow  # each notebook runs simulations, orbit searches or a basin sweep
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_and_saves_figures(path, kernel_env, tmp_path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:  # committed clean: no outputs, no execution counts
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, path.name
    fig_dir = tmp_path / "figures"
    os.environ["FOWALK_FIG_DIR"] = str(fig_dir)
    _execute(nb, path.parent)  # a failing cell raises CellExecutionError
    pngs = sorted(fig_dir.glob("*.png"))
    assert pngs, f"{path.name} saved no figure in {fig_dir}"
    for name in EXPECTED.get(path.name, []):
        f = fig_dir / name
        assert f.is_file(), f"{path.name} did not save {name}"
    for f in pngs:
        data = f.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 5000, f"{f.name} is not a real PNG"
