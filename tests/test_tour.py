"""The notebook pages (docs/tour.md and docs/python_control_user.md, jupytext Markdown)
execute from top to bottom."""

import json
import pathlib
import sys

import jupytext
import nbclient
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _executed(page, tmp_path, monkeypatch):
    """The code cells of docs/``page`` after running it on a kernel of this very interpreter
    (whatever other "python3" kernels the machine has)."""
    spec = tmp_path / "jupyter" / "kernels" / "nsvctl-tests"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": "nsvctl tests",
                "language": "python",
            }
        )
    )
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    notebook = jupytext.read(ROOT / "docs" / page)
    nbclient.NotebookClient(
        notebook,
        timeout=600,
        kernel_name="nsvctl-tests",
        resources={"metadata": {"path": str(tmp_path)}},
    ).execute()
    return [c for c in notebook.cells if c.cell_type == "code"]


def _images(code, calls):
    """(figures shown per cell, those expected: one in each cell making a figure)."""
    images = {
        k: sum("image/png" in o.get("data", {}) for o in c.outputs) for k, c in enumerate(code)
    }
    drawing = {k for k, c in enumerate(code) if any(call in c.source for call in calls)}
    return images, {k: int(k in drawing) for k in images}, drawing


@pytest.mark.slow
def test_tour_notebook_executes(tmp_path, monkeypatch):
    code = _executed("tour.md", tmp_path, monkeypatch)
    assert len(code) >= 6
    text = "".join(o.get("text", "") for c in code for o in c.outputs)
    # Each figure shows exactly once, in its own cell (and no cell shows one by accident).
    images, expected, drawing = _images(
        code, ("attitude_figure(", "time_response_plot(", "overlay_figure(")
    )
    assert len(drawing) == 3  # the attitude figure, python-control's plot, the overlay
    assert images == expected, (images, drawing)
    assert "fastest closed-loop pole" in text
    table = text[text.index("scenario  controller") :]
    assert "tsm" in table and "lqr" in table


@pytest.mark.slow
def test_python_control_user_notebook_executes(tmp_path, monkeypatch):
    code = _executed("python_control_user.md", tmp_path, monkeypatch)
    source = "\n".join(c.source for c in code)
    for call in (
        "control.ss(",
        "control.lqr(",
        "control.interconnect(",
        "control.input_output_response(",
        "nsvctl.simulate(",
        "to_pandas()",
        "nsvctl.loop_figure(",
    ):
        assert call in source, call
    images, expected, drawing = _images(code, ("loop_figure(",))
    assert len(drawing) == 1 and images == expected, (images, drawing)
    text = "".join(
        o.get("text", "") or o.get("data", {}).get("text/plain", "")
        for c in code
        for o in c.outputs
    )
    assert "largest difference:" in text
    # the sweep's table: one last row per value of B, the error shrinking as B grows
    errors = [float(line.split("=")[-1]) for line in text.splitlines() if line.startswith("B = ")]
    assert len(errors) == 3 and errors[0] > errors[1] > errors[2]
