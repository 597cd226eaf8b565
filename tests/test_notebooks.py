"""Every notebook in notebooks/ executes (quick setting) in a real kernel, with its own
(inline) matplotlib backend, and its executed outputs show figures; outputs are kept out of git.
The notebooks assert what their text claims, so an error output fails the test."""

import json
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes_and_shows_figures(path, tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    raw = json.loads(path.read_text())
    assert all(not c.get("outputs") for c in raw["cells"] if c["cell_type"] == "code"), \
        f"{path.name} has committed outputs; clear them"
    monkeypatch.setenv("QVSYM_QUICK", "1")
    monkeypatch.delenv("MPLBACKEND", raising=False)   # the kernel's inline backend, as a user has it
    nb = nbformat.read(str(path), as_version=4)
    client = nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = [o for c in nb.cells for o in c.get("outputs", [])]
    errors = [o for o in outputs if o.get("output_type") == "error"]
    assert not errors
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert images, f"{path.name}: the executed notebook shows no figure"
