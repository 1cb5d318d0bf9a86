"""The module paths of nsvctl 0.2.0, as deprecated aliases of their modules in 0.3.0.

nsvctl 0.3.0 groups its modules into subpackages.  Each 0.2.0 path imports and gives the
objects of its 0.3.0 module, with one :class:`DeprecationWarning` naming the new
path and the release that removes the old one, as numpy and python-control deprecate a
path.  :data:`MOVED` is the one table of old to new paths; :func:`install` puts the
import hook that serves them on :data:`sys.meta_path` (``nsvctl/__init__`` calls it), and
:func:`package_getattr` serves ``from nsvctl.blocks import tsm_law``, the one 0.2.0 module
whose path is a package's in 0.3.0.
"""

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import types
import warnings

#: The release whose modules moved, and the release that removes the old paths.
SINCE, REMOVED_IN = "0.3.0", "0.5.0"

_ENGINE = (
    "system",
    "codegen",
    "compiled",
    "linking",
    "loop_template",
    "integrate",
    "simulate",
    "batch",
    "blockcheck",
    "signals",
    "notices",
    "progress",
)
_GROUPS = {
    "blocks": ("kernels", "library", "linear", "loops", "params"),
    "engine": _ENGINE,
    "vehicles": ("atmosphere", "effectors"),
    "studies": ("scenario", "study", "paper", "metrics", "figures", "plotting"),
    "files": (
        "columnar",
        "jsonio",
        "integrity",
        "gains_file",
        "example_files",
        "tables",
        "outputs",
    ),
}

#: Every 0.2.0 module path -> the module that holds its contents since 0.3.0.
MOVED = {
    "nsvctl.blocks": "nsvctl.blocks.paper",
    "nsvctl.block_functions": "nsvctl.blocks.functions",
    "nsvctl.plant": "nsvctl.vehicles.nsv",
    "nsvctl.winged_cone_vehicle": "nsvctl.vehicles.winged_cone",
    "nsvctl.wingedcone": "nsvctl.vehicles.winged_cone_aero",
    **{
        f"nsvctl.{name}": f"nsvctl.{group}.{name}"
        for group, names in _GROUPS.items()
        for name in names
    },
}


def message(old, name=None):
    """The deprecation message of 0.2.0 module path ``old`` (of its attribute ``name``, for
    a path that is now a package's)."""
    what = old if name is None else f"{old}.{name} (the 0.2.0 module {old})"
    new = MOVED[old] if name is None else f"{name} from {MOVED[old]}"
    return (
        f"{what} is deprecated since nsvctl {SINCE} and will be removed in {REMOVED_IN}; "
        f"import {new} instead"
    )


def _warn(stacklevel, *old):
    """Warn of :func:`message` ``(*old)``, attributed to the frame ``stacklevel`` above the
    caller."""
    warnings.warn(message(*old), DeprecationWarning, stacklevel=stacklevel + 1)


class AliasModule(types.ModuleType):
    """A 0.2.0 module path: every attribute is the new module's own object."""

    def __init__(self, name, target):
        super().__init__(name, f"Deprecated alias of :mod:`{target.__name__}`: {message(name)}.")
        self.__dict__["_target"] = target
        self.__dict__["__all__"] = list(
            getattr(target, "__all__", None) or [n for n in vars(target) if not n.startswith("_")]
        )

    def __getattr__(self, name):
        return getattr(self.__dict__["_target"], name)

    def __dir__(self):
        return sorted(set(dir(self.__dict__["_target"])) | set(self.__dict__))


class _AliasFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """The import hook: finds each path of :data:`MOVED` that no file provides."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED or fullname == "nsvctl.blocks":
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec):
        # stacklevel 2: the import machinery's own frames are skipped by warnings, so the
        # warning names the line of the user's import statement
        _warn(2, spec.name)
        return AliasModule(spec.name, importlib.import_module(MOVED[spec.name]))

    def exec_module(self, module):
        pass


class _Package(types.ModuleType):
    """nsvctl's own module: an alias module never replaces a name of the API."""

    def __setattr__(self, name, value):
        # importing the alias nsvctl.simulate sets nsvctl.simulate to it; the function stays
        if isinstance(value, AliasModule) and not isinstance(
            self.__dict__.get(name, value), types.ModuleType
        ):
            return
        super().__setattr__(name, value)


def install(package):
    """Serve the 0.2.0 paths under ``package`` (nsvctl's module), once per process."""
    if not any(isinstance(finder, _AliasFinder) for finder in sys.meta_path):
        sys.meta_path.append(_AliasFinder())
    package.__class__ = _Package


def package_getattr(package_name):
    """A module ``__getattr__`` for package ``package_name`` whose path was a 0.2.0 module:
    a name of the old module warns (once per process, as an old module path) and gives the
    new module's object."""
    warned = set()

    def __getattr__(name):
        if name.startswith("__") or importlib.util.find_spec(f"{package_name}.{name}"):
            # the package's own submodule, which the import system loads next
            raise AttributeError(f"module {package_name!r} has no attribute {name!r}")
        target = importlib.import_module(MOVED[package_name])
        if not hasattr(target, name):
            raise AttributeError(f"module {package_name!r} has no attribute {name!r}")
        if name not in warned:  # `from ... import name` looks it up twice
            warned.add(name)
            _warn(2, package_name, name)
        return getattr(target, name)

    __getattr__.warned = warned  # the names warned of so far
    return __getattr__
