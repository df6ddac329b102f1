"""The notebooks a user opens first must run as they are, draw their figures, and the
quickstart's agents must beat its random line."""

import pathlib
import re

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

# figures each notebook must draw: joint_attention's dose-response and its two attention maps
FIGURES = {"joint_attention": 2, "quickstart": 3}
# what the quickstart prints of its run: its agents must clearly beat the random policy
LEARNED = re.compile(r"last training return ([\d.]+) against the random policy's ([\d.]+)")
NOTEBOOKS = sorted((pathlib.Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if "image/png" in o.get("data", {})]
    assert len(images) >= FIGURES.get(path.stem, 0), f"{path.stem} drew {len(images)} figures"
    if path.stem == "quickstart":
        text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                       for o in c.get("outputs", []))
        found = LEARNED.search(text)
        assert found, "the quickstart did not print its run's return"
        trained, random = map(float, found.groups())
        assert trained > 2 * random and trained > random + 5, (trained, random)
