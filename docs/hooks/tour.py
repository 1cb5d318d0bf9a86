"""MkDocs hook: the notebook pages (docs/tour.md and docs/python_control_user.md, jupytext
notebooks) are executed at build time and shown with their outputs: printed text, tables and
figures.

Each notebook runs on a kernel of the interpreter that builds the site, in a scratch folder
(over local sockets on POSIX); a cell that raises stops the build.  Its figures are embedded in the page as PNG data.
"""

import json
import os
import pathlib
import sys
import tempfile

NOTEBOOKS = ("tour.md", "python_control_user.md")
"""The pages that are notebooks (paths in docs/)."""


def _kernel(folder):
    """A kernel spec of this very interpreter, in ``folder``; returns its name."""
    spec = pathlib.Path(folder, "kernels", "nsvctl-docs")
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": "nsvctl docs",
                "language": "python",
            }
        )
    )
    return "nsvctl-docs"


def executed(path):
    """The notebook of ``path`` after running every cell."""
    import jupytext
    import nbclient
    from traitlets.config import Config

    notebook = jupytext.read(path)
    with tempfile.TemporaryDirectory() as folder:
        before = os.environ.get("JUPYTER_PATH")
        os.environ["JUPYTER_PATH"] = folder
        config = Config()
        if os.name == "posix":  # local sockets: no network port, nothing in plain text
            config.KernelManager.transport = "ipc"
            config.KernelManager.ip = os.path.join(folder, "kernel-ipc")
        try:
            nbclient.NotebookClient(
                notebook,
                timeout=600,
                kernel_name=_kernel(folder),
                config=config,
                resources={"metadata": {"path": folder}},
            ).execute()
        finally:
            if before is None:
                del os.environ["JUPYTER_PATH"]
            else:
                os.environ["JUPYTER_PATH"] = before
    return notebook


def _output(output):
    """One cell output as Markdown."""
    if output.output_type == "stream":
        return f"```text\n{output.text.rstrip()}\n```"
    data = output.get("data", {})
    if "image/png" in data:
        png = data["image/png"].replace("\n", "")
        return f'<img alt="cell output" src="data:image/png;base64,{png}">'
    if "text/plain" in data:
        return f"```text\n{data['text/plain'].rstrip()}\n```"
    return ""


def as_markdown(notebook):
    """The notebook as Markdown: its text cells, each code cell, then its outputs."""
    parts = []
    for cell in notebook.cells:
        if cell.cell_type == "markdown":
            parts.append(cell.source)
        elif cell.cell_type == "code":
            parts.append(f"```python\n{cell.source}\n```")
            parts.extend(filter(None, map(_output, cell.outputs)))
    return "\n\n".join(parts) + "\n"


def on_page_markdown(markdown, page, config, files):
    """Replace a notebook's Markdown by its executed form (other pages are left as they are)."""
    if page.file.src_uri not in NOTEBOOKS:
        return markdown
    return as_markdown(executed(page.file.abs_src_path))
