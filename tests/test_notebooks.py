"""The walkthrough notebooks run from top to bottom, and the stored copies read well on a code host.

Each notebook is executed in a fresh Jupyter kernel (nbclient) from ``notebooks/``, as a reader
would run it; a cell that raises fails the test with the cell's traceback. The notebooks assert
what they show (notebook 03 that PPO learned, notebook 06 that random play matches the committed
baseline, ...), so a broken learner or a changed API fails here too. The committed ``.ipynb`` files
are checked as stored: executed, without errors or stderr noise, without absolute paths of the
machine that ran them, and small.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from machine_paths import MACHINE_PATH

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NAMES = sorted(path.stem for path in NOTEBOOKS.glob("*.ipynb"))
MAX_BYTES = 1_000_000


def test_the_walkthroughs_are_there():
    assert {"01_warehouse_tour", "02_train_and_evaluate", "03_bring_your_own_torchrl_loop",
            "04_reproduce_the_paper"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_stored_notebook_reads_well(name):
    path = NOTEBOOKS / f"{name}.ipynb"
    assert path.stat().st_size < MAX_BYTES, f"{name} is {path.stat().st_size:,} bytes; keep it under 1 MB"
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    assert notebook.cells[0].cell_type == "markdown", "a notebook opens with its story"
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert code and all(cell.execution_count for cell in code), f"{name} is stored unexecuted (or partly)"
    counts = [cell.execution_count for cell in code]
    assert counts == sorted(counts), f"{name} was executed out of order: {counts}"
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type == "code" and "plt.show()" in cell.source:  # a figure that never showed is a bug
            assert any("image/png" in output.get("data", {}) for output in cell.outputs), \
                f"{name} cell {index} draws a figure but stores no image (a non-inline matplotlib backend?)"
        for output in cell.get("outputs", []):
            assert output.output_type != "error", f"{name} cell {index} stores an error"
            if output.output_type == "stream":
                assert output.name == "stdout", f"{name} cell {index} stores stderr: {output.text[:300]}"
            text = output.get("text", "") + "".join(v for k, v in output.get("data", {}).items()
                                                    if k.startswith("text/") and isinstance(v, str))
            match = MACHINE_PATH.search(text)
            assert not match, f"{name} cell {index} shows a machine path: ...{text[max(match.start() - 60, 0):][:160]}"


@pytest.mark.learning  # a reader's run: notebooks 02 and 03 train (03 until PPO learns), each in a fresh kernel
@pytest.mark.parametrize("name", NAMES)
def test_notebook_runs(name):
    notebook = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOKS)}})
    client.execute()  # the kernel inherits this environment; raises CellExecutionError naming the failing cell
