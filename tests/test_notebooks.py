"""Every notebook runs top to bottom headless (nbclient), as a user runs it, and every cell
that draws shows its figure (the kernel uses the inline backend, as Jupyter does).

A notebook's cell tagged "parameters" holds the settings a user may change (papermill's
convention). The tests put a cell of cheaper settings after it, as ``papermill -p`` does:
the small camera and short episodes the behaviour's own tests use. The notebooks' defaults
at full size are run by hand (``jupyter nbconvert --execute``) and looked at.
"""

import json
import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient
from nbformat.v4 import new_code_cell

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))

#: A cell that calls one of these is expected to show a picture.
DRAWS = re.compile(r"\b(plt\.(show|imshow|plot|figure|subplots)|\.imshow\(|display\(|"
                   r"show_image|show_figure|\.plot\(|fig\s*$)", re.M)
#: The report's figures each notebook promises (at least this many images).
MIN_IMAGES = {"00_tour": 1, "01_recognition_and_arrangement": 4, "02_snake_boundary": 3,
              "03_spanner_trajectory": 2, "04_fridge_navigation": 3}

#: The cheaper settings put after a notebook's "parameters" cell (the behaviour tests' own:
#: tests/behaviors/test_boundary_loop.py's 256 px camera, test_spanner.py's small calibration
#: grid and quicker grasp, test_fridge_loop.py's short episode).
PARAMETERS = {
    "02_snake_boundary": "CAMERA_PX = 256",
    "03_spanner_trajectory": 'OVERRIDES = ["calibration.grid=[3, 3, 2]", '
                             '"application.grasp_durations=[1.0, 0.5, 0.3, 0.2]", '
                             '"application.handover_time=2.2"]',
    "04_fridge_navigation": 'OVERRIDES = ["navigation.max_time=5.0", "camera_supersample=1"]',
}


def _parameters_cell(notebook) -> int:
    tagged = [k for k, cell in enumerate(notebook.cells)
              if "parameters" in cell.get("metadata", {}).get("tags", [])]
    assert len(tagged) == 1, f"{len(tagged)} cells tagged 'parameters'"
    return tagged[0]


def with_parameters(notebook, source: str):
    """``notebook`` with a cell of ``source`` after its "parameters" cell (papermill's
    "injected-parameters"); every name set there must be a parameter the notebook uses."""
    k = _parameters_cell(notebook)
    names = re.findall(r"^(\w+)\s*=", source, re.M)
    declared = re.findall(r"^(\w+)\s*=", notebook.cells[k].source, re.M)
    later = "\n".join(c.source for c in notebook.cells[k + 1:] if c.cell_type == "code")
    for name in names:
        assert name in declared, f"{name} is not a parameter of the notebook ({declared})"
        assert re.search(rf"\b{name}\b", later), f"the notebook never uses {name}"
    notebook.cells.insert(k + 1, new_code_cell(source,
                                               metadata={"tags": ["injected-parameters"]}))
    return notebook


def test_injected_parameters_must_be_the_notebooks_own():
    path = next(p for p in NOTEBOOKS if p.stem == "02_snake_boundary")
    notebook = with_parameters(nbformat.read(path, as_version=4), "CAMERA_PX = 64")
    k = _parameters_cell(notebook)
    assert notebook.cells[k + 1].source == "CAMERA_PX = 64"
    with pytest.raises(AssertionError, match="not a parameter"):
        with_parameters(nbformat.read(path, as_version=4), "CAMERA_SIZE = 64")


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
def test_notebook_runs_and_shows_its_figures(path, monkeypatch, request):
    # Jupyter's own default: figures go inline into the cell's output.
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    notebook = nbformat.read(path, as_version=4)
    if path.stem in PARAMETERS:
        notebook = with_parameters(notebook, PARAMETERS[path.stem])
    if path.stem == "01_recognition_and_arrangement":
        # the run's models and calibration of the default table (tests/conftest.py): the
        # notebook loads them and demonstrates, learns and restores its relations
        folder = request.getfixturevalue("arrange_knowledge_dir")
        notebook = with_parameters(notebook, f"KNOWLEDGE_DIR = {str(folder)!r}")
    if path.stem == "04_fridge_navigation":
        # the run's refrigerator knowledge (tests/conftest.py), as the behaviour learns it
        folder = request.getfixturevalue("fridge_knowledge_folder")
        notebook = with_parameters(notebook, f"KNOWLEDGE_DIR = {str(folder)!r}")
    NotebookClient(notebook, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    silent = [k for k, cell in enumerate(notebook.cells)
              if cell.cell_type == "code" and DRAWS.search(cell.source) and _images(cell) == 0]
    assert not silent, f"{path.name}: cells {silent} draw but show no image"
    total = sum(_images(c) for c in notebook.cells if c.cell_type == "code")
    assert total >= MIN_IMAGES.get(path.stem, 1), f"{path.name}: only {total} images"
