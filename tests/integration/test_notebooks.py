"""The notebooks in notebooks/ run top to bottom, and their own checks pass.

Each notebook is stored as a jupytext "percent" script (no outputs kept); here it is converted
with ``jupytext.read`` and executed cell by cell in a fresh ``python3`` kernel by nbclient, in a
temporary working directory. A cell that raises fails the test, and every notebook ends with
``assert`` cells on its key results (K(q) against Pinocchio, J N = 0, ...), so a wrong result
fails it too. The last cell prints ``all checks passed`` once they hold.

The kernel is a separate process: pytest's ``filterwarnings = error`` does not reach it, so a
warning there would only be printed. The test therefore fails on any warning the kernel prints
(a stderr output naming one), which keeps the notebooks as warning-free as the library.
"""

import time
from collections.abc import Callable
from pathlib import Path

import jupytext  # type: ignore[import-untyped]
import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"
NAMES = ("kinematics", "redundancy", "vision", "control", "dynamics")
CELL_TIMEOUT_S = 120


def test_every_notebook_is_tested() -> None:
    assert sorted(path.stem for path in NOTEBOOKS.glob("*.py")) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_notebook_runs(
    name: str, tmp_path: Path, record_property: Callable[[str, object], None]
) -> None:
    notebook = jupytext.read(NOTEBOOKS / f"{name}.py")
    assert notebook.cells, f"{name}.py has no cells"
    assert any(cell.cell_type == "markdown" for cell in notebook.cells)
    client = NotebookClient(
        notebook,
        timeout=CELL_TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    began = time.perf_counter()
    client.execute()
    elapsed = time.perf_counter() - began
    print(f"{name}: {elapsed:.1f} s")
    record_property("seconds", round(elapsed, 1))

    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    warnings = [
        output.get("text", "")
        for cell in code
        for output in cell.get("outputs", [])
        if output.get("output_type") == "stream"
        and output.get("name") == "stderr"
        and "Warning" in output.get("text", "")
    ]
    assert not warnings, f"{name} printed warnings: {warnings}"
    last = "".join(
        output.get("text", "")
        for output in code[-1].get("outputs", [])
        if output.get("output_type") == "stream"
    )
    assert "all checks passed" in last, f"{name}'s last cell printed {last!r}"
    nbformat.validate(notebook)


@pytest.mark.parametrize("name", NAMES)
def test_notebook_is_stored_as_jupytext_writes_it(name: str) -> None:
    """Opening a notebook in Jupyter (jupytext) and saving it changes nothing: no diff noise."""
    path = NOTEBOOKS / f"{name}.py"
    text = path.read_text()
    assert jupytext.writes(jupytext.reads(text, fmt="py:percent"), fmt="py:percent") == text
