"""The evaluation notebook executes (small run counts) and shows every figure."""

from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent


def test_evaluation_notebook_executes(tmp_path, monkeypatch):
    monkeypatch.setenv("L2M_NOTEBOOK_RUNS", "2")
    monkeypatch.setenv("L2M_NOTEBOOK_OUT", str(tmp_path))
    nb = nbformat.read(ROOT / "docs" / "evaluation.ipynb", as_version=4)
    NotebookClient(nb, timeout=900, kernel_name="python3",
                   resources={"metadata": {"path": str(ROOT)}}).execute()
    images = sum(1 for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                 if "image/png" in o.get("data", {}))
    assert images >= 6
    assert (tmp_path / "fitts" / "fitts.json").exists()


def test_evaluation_notebook_shows_the_committed_results(monkeypatch):
    """By default (no runs) every study's committed JSON and figure in docs/results/ is read and
    shown: a study renamed or moved there breaks this, not only a rerun."""
    monkeypatch.delenv("L2M_NOTEBOOK_RUNS", raising=False)
    nb = nbformat.read(ROOT / "docs" / "evaluation.ipynb", as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(ROOT)}}).execute()
    code = [c for c in nb.cells if c.cell_type == "code"]
    images = sum(1 for c in code for o in c.get("outputs", []) if "image/png" in o.get("data", {}))
    text = "".join(o.get("text", "") for c in code for o in c.get("outputs", [])
                   if o.get("output_type") == "stream")
    assert images == 8                  # every study with a figure (success and dtw have none)
    assert text.count("docs/results/") == 10 and "out/notebook" not in text
