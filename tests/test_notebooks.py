"""Every notebook in notebooks/ runs top to bottom and shows its figures (Figs. 1–11, Table 2)."""

import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.notebook

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
#: a cell that draws: matplotlib's plt.show() or a pyvista plotter's .show()
FIGURE = re.compile(r"\.show\(\)")


def test_there_are_notebooks_for_every_figure():
    text = " ".join(p.read_text() for p in NOTEBOOKS)
    for fig in [f"Fig. {i}" for i in range(1, 12)] + ["Table 2"]:
        assert re.search(re.escape(fig) + r"(?!\d)", text), f"no notebook covers {fig}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes_and_shows_every_figure(path, tmp_path, monkeypatch):
    """Executed as nbconvert does (pictures for the 3D figures): an image for every figure
    cell, nothing on stderr (no warnings, no VTK or libigl noise), no error."""
    import nbformat
    from nbclient import NotebookClient

    monkeypatch.setenv("MHW_PROGRESS", "0")
    monkeypatch.setenv("PYVISTA_JUPYTER_BACKEND", "static")
    monkeypatch.delenv("DISPLAY", raising=False)
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), \
        "outputs must be stripped in git"
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    for i, cell in enumerate(c for c in nb.cells if c.cell_type == "code"):
        kinds = [o.output_type for o in cell.outputs]
        assert "error" not in kinds, f"code cell {i} raised"
        stderr = [o.text for o in cell.outputs if o.output_type == "stream" and o.name == "stderr"]
        assert not stderr, f"code cell {i} printed on stderr: {stderr}"
        if FIGURE.search(cell.source):
            images = [o for o in cell.outputs if o.output_type in ("display_data", "execute_result")
                      and "image/png" in o.get("data", {})]
            shows = len(FIGURE.findall(cell.source))
            assert len(images) >= shows, f"code cell {i} draws {shows} figures but shows {len(images)}"
