"""Every notebook runs top to bottom headless (nbclient), as a user runs it, and every cell
that draws shows its figure (the kernel uses the inline backend, as Jupyter does)."""

import json
import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))

#: A cell that calls one of these is expected to show a picture.
DRAWS = re.compile(r"\b(plt\.(show|imshow|plot|figure|subplots)|\.imshow\(|display\(|"
                   r"show_image|show_figure|\.plot\(|fig\s*$)", re.M)
#: The report's figures each notebook promises (at least this many images).
MIN_IMAGES = {"00_tour": 1, "01_recognition_and_arrangement": 4, "02_snake_boundary": 3,
              "03_spanner_trajectory": 2, "04_fridge_navigation": 3}


def test_notebooks_are_committed_without_outputs():
    assert NOTEBOOKS
    for path in NOTEBOOKS:
        # an id on every cell of the file (nbformat 4.5: reading adds the missing ones with
        # a warning today; its future versions refuse such a file)
        raw = json.loads(path.read_text(encoding="utf-8"))
        assert [k for k, cell in enumerate(raw["cells"]) if "id" not in cell] == [], path.name
        notebook = nbformat.read(path, as_version=4)
        for cell in notebook.cells:
            if cell.cell_type == "code":
                assert not cell.outputs and cell.execution_count is None, path.name


def _images(cell) -> int:
    return sum("image/png" in out.get("data", {}) for out in cell.get("outputs", []))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_and_shows_its_figures(path, monkeypatch):
    # Jupyter's own default: figures go inline into the cell's output.
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    notebook = nbformat.read(path, as_version=4)
    NotebookClient(notebook, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    silent = [k for k, cell in enumerate(notebook.cells)
              if cell.cell_type == "code" and DRAWS.search(cell.source) and _images(cell) == 0]
    assert not silent, f"{path.name}: cells {silent} draw but show no image"
    total = sum(_images(c) for c in notebook.cells if c.cell_type == "code")
    assert total >= MIN_IMAGES.get(path.stem, 1), f"{path.name}: only {total} images"
