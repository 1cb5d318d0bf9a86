"""MkDocs hook of the API pages: the sources as installed, the other projects' inventories,
and every unresolved cross-reference reported as a warning.

* **As installed.**  The folder ``analysis/`` installs as ``nsvctl.analysis``; griffe reads
  the sources from a scratch copy laid out the same way (``nsvctl/`` with ``analysis/``
  inside it), so that the pages name ``nsvctl.analysis.trim``, as a user imports it.
* **Under the names users import.**  A name ``import nsvctl`` provides (``nsvctl.simulate``,
  defined in ``nsvctl.engine.simulate``) is shown in its module's section under that name:
  each ``::: module`` line of a page under ``api/`` becomes the module's heading and
  docstring, then its names of ``nsvctl`` (``::: nsvctl.simulate``), then its other members.
* **Inventories.**  The types and exceptions of the docstrings (``float``, ``ValueError``,
  ``control.TimeResponseData``, ``numpy.ndarray``, ...) link to the documentation of Python,
  numpy, scipy, python-control and matplotlib.  Their ``objects.inv`` files are written at
  build time from the installed packages (the public names each one defines, at the address
  its documentation gives such a name), so that the build needs no network, follows the
  installed versions and keeps no copy of another project's files in the repository.
* **Unresolved references.**  A name mkdocstrings links by itself (a type, a base class) that
  has no target is logged by mkdocs-autorefs at DEBUG, where nobody sees it; here it is a
  WARNING, which the strict build refuses.  Two exceptions: a private name (``_Gains``, a
  base class) has no entry by design (the pages leave out names starting with ``_``); and a
  row of a class's ``Attributes`` or ``Parameters`` table (a field) links to the field's own
  entry when there is one, and a field documented by its row alone has none.
"""

import builtins
import importlib
import inspect
import logging
import pathlib
import re
import shutil
import sys
import tempfile
import zlib

from mkdocs.plugins import event_priority

_SCRATCH = []  # the scratch folder of the build, removed after it
_SCRATCH_PREFIX = "nsvctl-docs-"

STDLIB = (
    "typing",
    "pathlib",
    "os",
    "logging",
    "collections",
    "dataclasses",
    "warnings",
    "json",
    "enum",
    "concurrent.futures",
    "contextlib",
    "multiprocessing",
    "tempfile",
    "types",
    "argparse",
)
"""The standard-library modules whose names the Python inventory holds (with the builtins)."""

STDTYPES = {
    "str",
    "list",
    "tuple",
    "dict",
    "set",
    "frozenset",
    "bytes",
    "bytearray",
    "range",
    "memoryview",
}
"""Builtin types documented in Python's "Built-in Types" page (the others: "Built-in
Functions")."""


def _public(module):
    """The public names a module defines: its ``__all__`` and the classes and functions
    defined in it or in its submodules (``os.PathLike`` is not in ``os.__all__``;
    ``control.StateSpace`` is defined in ``control.statesp``)."""
    names = set(getattr(module, "__all__", ()))
    names |= {
        n
        for n, v in vars(module).items()
        if (inspect.isclass(v) or inspect.isfunction(v))
        and f"{getattr(v, '__module__', None)}.".startswith(f"{module.__name__}.")
    }
    return sorted(n for n in names if not n.startswith("_") and hasattr(module, n))


def _role(value):
    """The Sphinx role of a Python object."""
    if inspect.isclass(value):
        return "exception" if issubclass(value, BaseException) else "class"
    return "function" if callable(value) else "data"


def python_entries():
    """``(name, role, uri)`` of the builtins and of :data:`STDLIB` in Python's documentation."""
    for name, value in vars(builtins).items():
        if name.startswith("_"):
            continue
        role = _role(value)
        if role == "exception":
            yield name, role, f"library/exceptions.html#{name}"
        elif name in STDTYPES:
            yield name, role, f"library/stdtypes.html#{name}"
        elif role == "data":
            yield name, role, f"library/constants.html#{name}"
        else:
            yield name, role, f"library/functions.html#{name}"
    for module in STDLIB:
        loaded = importlib.import_module(module)
        yield module, "module", f"library/{module}.html#module-{module}"
        for name in _public(loaded):
            role = _role(getattr(loaded, name))
            yield f"{module}.{name}", role, f"library/{module}.html#{module}.{name}"


def generated_entries(modules, page):
    """``(name, role, uri)`` of the public names of ``modules``, each on its own generated page
    (``page`` formats the full name into the page's address), as numpy, scipy and
    python-control document them."""
    for module in modules:
        loaded = importlib.import_module(module)
        for name in _public(loaded):
            full = f"{module}.{name}"
            value = getattr(loaded, name)
            if inspect.ismodule(value):
                continue
            yield full, _role(value), f"{page.format(full)}#{full}"


def inventories():
    """``{project: (version, base address, entries)}`` of the other projects' inventories."""
    import control
    import numpy
    import scipy

    python = f"{sys.version_info.major}.{sys.version_info.minor}"
    numpy_version = ".".join(numpy.__version__.split(".")[:2])
    return {
        "Python": (python, f"https://docs.python.org/{python}/", python_entries()),
        "NumPy": (
            numpy.__version__,
            f"https://numpy.org/doc/{numpy_version}/",
            generated_entries(
                ("numpy", "numpy.linalg", "numpy.random"), "reference/generated/{}.html"
            ),
        ),
        "SciPy": (
            scipy.__version__,
            f"https://docs.scipy.org/doc/scipy-{scipy.__version__}/",
            generated_entries(
                (
                    "scipy.linalg",
                    "scipy.optimize",
                    "scipy.integrate",
                    "scipy.interpolate",
                    "scipy.signal",
                    "scipy.stats",
                ),
                "reference/generated/{}.html",
            ),
        ),
        **_matplotlib(),
        "python-control": (
            control.__version__,
            f"https://python-control.readthedocs.io/en/{control.__version__}/",
            generated_entries(("control",), "generated/{}.html"),
        ),
    }


def _matplotlib():
    """The inventory of matplotlib's figures and axes, if matplotlib (an extra) is installed."""
    try:
        import matplotlib
    except ImportError:
        return {}
    return {
        "Matplotlib": (
            matplotlib.__version__,
            "https://matplotlib.org/stable/",
            generated_entries(("matplotlib.figure", "matplotlib.axes"), "api/_as_gen/{}.html"),
        )
    }


def write_inventory(path, project, version, entries):
    """Write a Sphinx ``objects.inv`` (version 2) of ``entries`` at ``path``."""
    lines = sorted({f"{name} py:{role} 1 {uri} -" for name, role, uri in entries})
    head = (
        f"# Sphinx inventory version 2\n# Project: {project}\n# Version: {version}\n"
        "# The remainder of this file is compressed using zlib.\n"
    )
    path.write_bytes(head.encode() + zlib.compress(("\n".join(lines) + "\n").encode()))
    return len(lines)


def _as_installed(root, scratch):
    """Copy the sources of ``root`` into ``scratch`` as they install: nsvctl/analysis."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(root / "nsvctl", scratch / "nsvctl", ignore=ignore)
    shutil.copytree(root / "analysis", scratch / "nsvctl" / "analysis", ignore=ignore)


@event_priority(100)  # before mkdocstrings reads its options and fetches inventories
def on_config(config):
    """Lay out the sources as installed and write the inventories, in a scratch folder."""
    root = pathlib.Path(config.config_file_path).parent
    scratch = pathlib.Path(tempfile.mkdtemp(prefix=_SCRATCH_PREFIX))
    _SCRATCH.append(scratch)
    _as_installed(root, scratch)
    python = config.plugins["mkdocstrings"].config.handlers.setdefault("python", {})
    python["paths"] = [str(scratch)]
    listed = [
        inv
        for inv in python.get("inventories", [])  # not those of a build before
        if _SCRATCH_PREFIX not in str(inv)
    ]
    for project, (version, base, entries) in inventories().items():
        path = scratch / f"{project}.inv"
        write_inventory(path, project, version, entries)
        listed.append({"url": path.as_uri(), "base_url": base})
    python["inventories"] = listed
    _report_unresolved(config)
    return config


def on_post_build(config):
    """Remove the scratch folder."""
    while _SCRATCH:
        shutil.rmtree(_SCRATCH.pop(), ignore_errors=True)


on_build_error = on_shutdown = lambda **kwargs: on_post_build(None)


class _Unresolved(logging.Filter):
    """Raise mkdocs-autorefs' DEBUG record of an unresolved reference to a WARNING."""

    PREFIX = "Unresolved optional cross-reference: "

    def __init__(self, config, shown):
        super().__init__()
        self.config, self.shown = config, shown

    def filter(self, record):
        text = record.getMessage()
        if record.levelno == logging.DEBUG and self.PREFIX in text:
            identifier = text.split(self.PREFIX, 1)[1]
            if _private(identifier) or _field_row(self.config, identifier):
                return self.shown
            record.levelno, record.levelname = logging.WARNING, "WARNING"
            record.msg, record.args = (
                "API pages: no target for the cross-reference %r (not "
                "documented here nor in an inventory)",
                (identifier,),
            )
            return True
        return record.levelno >= logging.INFO or self.shown


def _report_unresolved(config):
    """Install :class:`_Unresolved` on mkdocs-autorefs' loggers."""
    loggers = [
        logging.getLogger(name)
        for name, logger in list(logging.root.manager.loggerDict.items())
        if name.startswith("mkdocs.plugins.mkdocs_autorefs") and isinstance(logger, logging.Logger)
    ]
    shown = [logger.isEnabledFor(logging.DEBUG) for logger in loggers]  # mkdocs build -v
    for logger, debug in zip(loggers, shown):
        logger.filters = [f for f in logger.filters if not isinstance(f, _Unresolved)]
        logger.addFilter(_Unresolved(config, debug))
        logger.setLevel(logging.DEBUG)


def _private(identifier):
    """Whether a part of the dotted ``identifier`` starts with an underscore."""
    return any(part.startswith("_") for part in identifier.split("."))


def _field_row(config, identifier):
    """Whether ``identifier`` is ``<class>.<name>`` of a row of that class's Attributes or
    Parameters table."""
    handler = config.plugins["mkdocstrings"].handlers.get_handler("python")
    parent, _, name = identifier.rpartition(".")  # a row may name several: "a, b : int"
    try:
        cls = handler._modules_collection[parent]
    except (KeyError, ValueError):
        return False
    if not (getattr(cls, "is_class", False) and cls.docstring):
        return False
    rows = [
        row.name
        for section in cls.docstring.parsed
        if section.kind.value in ("attributes", "parameters")
        for row in section.value
    ]
    return any(name == row or name in row.split(", ") for row in rows)


_DIRECTIVE = re.compile(r"^::: (\S+)$", re.M)


def _public_names(config):
    """``{module path: [names of nsvctl it defines]}``, in the order of ``nsvctl``'s table
    (as ``docs/hooks/griffe_nsvctl.py`` lists them)."""
    handler = config.plugins["mkdocstrings"].handlers.get_handler("python")
    package = handler.collect("nsvctl", handler.get_options({}))
    names = {}
    for name, module in package.extra["nsvctl"].get("public", {}).items():
        names.setdefault(module, []).append(name)
    return names


def _section(module, names):
    """The directives of ``module``'s section, its names of ``nsvctl`` under those names."""
    if not names:
        return f"::: {module}"
    others = "|".join(map(re.escape, names))
    return "\n\n".join(
        [f"::: {module}\n    options:\n      members: false"]
        + [f"::: nsvctl.{name}\n    options:\n      heading_level: 3" for name in names]
        + [
            f"::: {module}\n    options:\n      show_root_heading: false\n      heading_level: 3\n"
            f"      show_root_toc_entry: false\n      show_docstring_description: false\n"
            f"      filters: [\"!^_\", \"!^({others})$\"]"
        ]
    )


def on_page_markdown(markdown, page, config, files):
    """Show each module's names of ``nsvctl`` under those names (pages under ``api/``)."""
    if not page.file.src_uri.startswith("api/"):
        return markdown
    names = _public_names(config)
    return _DIRECTIVE.sub(lambda m: _section(m.group(1), names.get(m.group(1), [])), markdown)
