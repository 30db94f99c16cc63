"""The example notebook executes top to bottom, and its numbers are the library's."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

import cruise_smc as cs
from cruise_smc.montecarlo import Uniform, monte_carlo, relative

#: Reads the repository's files: skipped against an installed wheel (tests/conftest.py).
pytestmark = pytest.mark.source_tree

NOTEBOOK = Path(__file__).resolve().parents[2] / "examples" / "robustness_sweep.ipynb"


def test_committed_notebook_has_no_outputs() -> None:
    nb = json.loads(NOTEBOOK.read_text(encoding="utf-8"))
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code
    for cell in code:
        assert cell["outputs"] == [] and cell["execution_count"] is None


@pytest.mark.slow
def test_notebook_executes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    pytest.importorskip("matplotlib")
    pytest.importorskip("pandas")
    # Jupyter's own path migration notice is a DeprecationWarning unless this is set.
    monkeypatch.setenv("JUPYTER_PLATFORM_DIRS", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "data" in o and "image/png" in o["data"]]
    assert len(images) >= 2  # the robustness maps and the histograms
    last = nb.cells[-1].outputs[0]["text"]
    summary = json.loads(last)
    # The same sweep through the API, independently of the kernel.
    axis = cs.Axis.from_physical(0.0206, 0.05, 0.1, 1.0)
    spec = {
        "x1": Uniform(-3.0, 3.0),
        "x2": Uniform(-2.0, 2.0),
        "b": relative(axis.b, 0.3),
        "alpha": relative(axis.alpha, 0.3),
        "beta": axis.beta,
    }
    sweep = monte_carlo(spec, summary["n"], seed=7, settle_tol=1e-2, t_end=10.0, progress=False)
    assert summary["n"] == 200_000
    assert summary["basins"] == {b.name: sweep.basin_fractions()[b].estimate for b in cs.Basin}
    assert summary["settled_within"] == sweep.fraction("settle", within=5.0).estimate
    assert summary["median_settle"] == sweep.quantiles("settle")[0.5]
    # The sweep streamed to a dataset answers as the one in memory.
    assert summary["dataset_basins"] == summary["basins"]
    # The precision targets decided the sample size, and met the targets.
    until = {"GAMMA_R": 2e-3, "settle<=5": 2e-3}
    precise = monte_carlo(
        spec, 10**8, seed=7, settle_tol=1e-2, t_end=10.0, until=until, progress=False
    )
    assert summary["until"] == {
        "n": precise.n_completed,
        "stopped_by": "until",
        "half_widths": dict(precise.half_widths),
    }
    assert precise.n_completed < 10**8
    assert all(precise.half_widths[k] <= h for k, h in until.items())
    assert os.environ["JUPYTER_PLATFORM_DIRS"] == "1"
