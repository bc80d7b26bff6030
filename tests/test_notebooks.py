"""Every notebook runs top to bottom (short mode: CONTOUR_SERVO_FAST=1; in the slow set)
and is committed without outputs, saying how to run it."""

from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


@pytest.mark.slow  # about 22 s for the five: the default suite keeps its minute
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs(path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("CONTOUR_SERVO_FAST", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    notebook = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(notebook, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    errors = [o for c in notebook.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebooks_are_committed_without_outputs_and_say_how_to_run(path):
    """Outputs are made by running a notebook, not committed (they went stale); the first
    cell says how to run it, with the extra that installs Jupyter."""
    nbformat = pytest.importorskip("nbformat")
    notebook = nbformat.read(path, as_version=4)
    assert all(not cell.get("outputs") and cell.get("execution_count") is None
               for cell in notebook.cells if cell.cell_type == "code")
    first = notebook.cells[0]
    assert first.cell_type == "markdown" and '.[notebooks]' in first.source
    assert "CONTOUR_SERVO_FAST=1" in first.source and "assert" in "".join(
        cell.source for cell in notebook.cells if cell.cell_type == "code")
