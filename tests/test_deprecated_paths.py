"""Upgrading from 0.2.0: every 0.2.0 module path imports, warns once with a
DeprecationWarning naming the new path and the release that removes it, and gives the
new module's own objects."""

import importlib
import pathlib
import re
import subprocess
import sys
import types
import warnings

import pytest

import nsvctl
from nsvctl import _deprecated

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: The 0.2.0 modules that are imported as modules (nsvctl.blocks is a package now).
MODULE_PATHS = sorted(set(_deprecated.MOVED) - {"nsvctl.blocks"})


def _forget(old):
    """Undo an earlier import of alias ``old`` in this process, so that it imports afresh."""
    sys.modules.pop(old, None)
    child = old.rpartition(".")[2]
    if isinstance(nsvctl.__dict__.get(child), _deprecated.AliasModule):
        del nsvctl.__dict__[child]


def _import_recording(old):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        exec(compile(f"import {old}", __file__, "exec"), {})  # an import statement here
    return sys.modules[old], [w for w in caught if issubclass(w.category, DeprecationWarning)]


def test_the_table_covers_every_module_0_2_0_had():
    """0.2.0 had 37 flat modules besides __init__, __main__, cli, cli_options, extras,
    validate (which kept their paths); each moved to an existing module."""
    assert len(_deprecated.MOVED) == 37
    for new in _deprecated.MOVED.values():
        assert importlib.util.find_spec(new) is not None, new


@pytest.mark.parametrize("old", MODULE_PATHS)
def test_an_old_path_imports_warns_once_and_gives_the_same_objects(old):
    _forget(old)
    new = importlib.import_module(_deprecated.MOVED[old])
    module, caught = _import_recording(old)
    assert len(caught) == 1
    text = str(caught[0].message)
    assert old in text and _deprecated.MOVED[old] in text and "0.5.0" in text
    assert caught[0].filename == __file__  # the importing line, not nsvctl's
    names = [n for n in vars(new) if not n.startswith("__")]
    assert names and all(getattr(module, n) is getattr(new, n) for n in names)
    assert set(module.__all__) <= set(dir(module))
    again, caught = _import_recording(old)
    assert again is module and caught == []  # once per process


def test_importing_an_old_path_keeps_the_function_of_the_same_name():
    _forget("nsvctl.simulate")
    function = nsvctl.simulate
    with pytest.warns(DeprecationWarning, match="nsvctl.engine.simulate"):
        from nsvctl.simulate import simulate, SimulationDiverged
    assert simulate is function is nsvctl.simulate and callable(nsvctl.signals)
    assert SimulationDiverged is nsvctl.SimulationDiverged


def test_old_attribute_paths_work_after_an_import():
    _forget("nsvctl.plant")
    with pytest.warns(DeprecationWarning):
        import nsvctl.plant
    assert nsvctl.plant.Vehicle is nsvctl.Vehicle


def test_the_paper_blocks_old_module_path_warns_and_works():
    nsvctl.blocks.__getattr__.warned.clear()  # as in a new process
    with pytest.warns(DeprecationWarning) as caught:
        from nsvctl.blocks import tsm_law, affine_plant
    assert [str(w.message) for w in caught] == [
        f"nsvctl.blocks.{name} (the 0.2.0 module nsvctl.blocks) is deprecated since nsvctl "
        f"0.3.0 and will be removed in 0.5.0; import {name} from nsvctl.blocks.paper instead"
        for name in ("tsm_law", "affine_plant")
    ]
    assert len(caught) == 2 and all(w.filename == __file__ for w in caught)
    assert tsm_law is nsvctl.tsm_law and affine_plant is nsvctl.affine_plant
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the new paths do not warn
        from nsvctl.blocks import paper, params  # noqa: F401
        from nsvctl.blocks.paper import tsm_law as new  # noqa: F401
    with pytest.raises(AttributeError, match="no_such_block"):
        nsvctl.blocks.no_such_block


@pytest.mark.slow
def test_a_user_script_sees_the_warning_with_python_s_default_filters():
    """DeprecationWarning is shown by default only for code in __main__: the warning must
    name the user's line for the user to see it."""
    done = subprocess.run(
        [sys.executable, "-c", "import nsvctl\nfrom nsvctl.plant import Vehicle"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert re.search(
        r"<string>:2: DeprecationWarning: nsvctl\.plant is deprecated since "
        r"nsvctl 0\.3\.0 and will be removed in 0\.5\.0; import "
        r"nsvctl\.vehicles\.nsv instead",
        done.stderr,
    ), done.stderr


def test_the_upgrade_table_of_the_docs_is_the_code_s():
    """docs/layout.md's table of 0.2.0 paths names every alias and where it points."""
    page = (ROOT / "docs" / "layout.md").read_text()
    rows = re.findall(r"^\| (`nsvctl\..*?) \| `(nsvctl\.[^`]+)`", page, re.M)
    documented = {}
    for old, new in rows:
        names = re.findall(r"`([\w.]+)`", old)
        for name in names:
            full = name if name.startswith("nsvctl.") else f"nsvctl.{name}"
            documented[full] = new.replace("<the same name>", full.rpartition(".")[2])
    assert documented == _deprecated.MOVED
    assert isinstance(nsvctl, types.ModuleType)


def test_the_cascade_s_names_at_blocks_loops_warn_and_are_the_vehicles_cascade_s():
    from nsvctl.vehicles import cascade

    for name in cascade.__all__:
        with pytest.warns(
            DeprecationWarning, match=rf"nsvctl\.blocks\.loops\.{name} .* nsvctl\.vehicles\.cascade"
        ) as caught:
            old = getattr(importlib.import_module("nsvctl.blocks.loops"), name)
        assert old is getattr(cascade, name) and caught[0].filename == __file__
    with pytest.raises(AttributeError, match="no_such_name"):
        importlib.import_module("nsvctl.blocks.loops").no_such_name
