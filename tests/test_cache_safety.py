"""The compile cache cannot serve damaged or stale code, and lives in a private folder.

What nsvctl keeps there is code it runs (generated modules, numba's machine code and
pickles): a damaged entry is found, discarded with a notice and compiled again; a change
to any of nsvctl's sources gives new machine code; a folder others can write is refused.
"""

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

RUN = """
import numba, numpy as np, nsvctl

@numba.njit
def lag_update(t, x, u, p, dx):
    dx[0] = (u[0] - x[0]) / p[0]

lag = nsvctl.compiled_system(lag_update, None, inputs=["u"], outputs=["y"], states=["y"],
                             params={"tau": 0.25}, name="lag", feedthrough=False)
resp = nsvctl.simulate(lag, nsvctl.time_grid(1.0, 1e-3), 1.0, 0.0, engine="linked")
print(repr(float(resp.outputs[-1])))
"""


def run(cache, code=RUN, **env):
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "NSVCTL_CACHE_DIR": str(cache), **env},
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip(), out.stderr


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A cache folder with the lag's loop compiled in it, and that run's result."""
    folder = tmp_path_factory.mktemp("cache") / "nsvctl"
    result, _ = run(folder)
    return folder, result


def numba_files(folder, pattern):
    return sorted((folder / "__pycache__").glob(pattern))


@pytest.mark.slow
def test_a_new_cache_folder_is_private(cache):
    folder, _ = cache
    assert folder.stat().st_mode & 0o777 == 0o700


@pytest.mark.slow
@pytest.mark.parametrize(
    "damage", ["truncate module", "garbage index", "truncate data", "flip data bytes"]
)
def test_a_damaged_entry_is_discarded_with_a_notice_and_compiled_again(cache, damage):
    folder, expected = cache
    block = next(p for p in sorted(folder.glob("nsvctl_block_*.py")))
    if damage == "truncate module":
        block.write_text(block.read_text()[:40])
    else:
        index = numba_files(folder, f"{block.stem}.*.nbi")[0]
        data = numba_files(folder, f"{block.stem}.*.nbc")[0]
        if damage == "garbage index":
            index.write_bytes(b"not a pickle")
        elif damage == "truncate data":
            data.write_bytes(data.read_bytes()[:100])
        else:
            raw = bytearray(data.read_bytes())
            raw[len(raw) // 2 : len(raw) // 2 + 64] = bytes(64)
            data.write_bytes(bytes(raw))
    result, notes = run(folder)
    assert result == expected
    assert "compile cache:" in notes and block.stem in notes, notes
    assert str(folder) not in notes  # a notice names no path of the cache
    again, notes = run(folder)  # repaired: no notice any more
    assert again == expected and "compile cache:" not in notes


@pytest.mark.slow
def test_an_entry_is_compiled_on_disk_only_while_its_recorded_files_are_there(
    cache, tmp_path, monkeypatch
):
    """What a loop's preparation counts as compiled (no compile announced or estimated) is
    an entry that loads without a compile: recorded with its checksums, its files there."""
    from nsvctl.engine import codegen

    folder = tmp_path / "nsvctl"
    shutil.copytree(cache[0], folder)
    monkeypatch.setenv("NSVCTL_CACHE_DIR", str(folder))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    stem = next(p.stem for p in sorted(folder.glob("nsvctl_block_*.py")))
    assert codegen.cached_on_disk(stem)
    assert not codegen.cached_on_disk("nsvctl_block_" + "0" * 24)  # never compiled
    manifest = folder / f"{stem}.sha256"
    recorded = manifest.read_text()
    manifest.unlink()  # unrecorded files are discarded when the module loads
    assert numba_files(folder, f"{stem}.*.nbi") and not codegen.cached_on_disk(stem)
    manifest.write_text(recorded)
    assert codegen.cached_on_disk(stem)
    numba_files(folder, f"{stem}.*.nbi")[0].unlink()  # recorded, but gone
    assert not codegen.cached_on_disk(stem)
    manifest.write_text("[1, 2]")  # not a record
    assert not codegen.cached_on_disk(stem)


@pytest.mark.slow
def test_a_cache_folder_others_can_write_is_refused(tmp_path):
    folder = tmp_path / "shared"
    folder.mkdir()
    folder.chmod(0o777)
    code = RUN.replace("print(", "import sys; print(")
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "NSVCTL_CACHE_DIR": str(folder)},
    )
    assert out.returncode != 0
    assert f"NSVCTL_CACHE_DIR='{folder}': is writable by group or others (mode 777)" in out.stderr


def test_a_cache_path_that_is_a_file_is_refused_naming_it(tmp_path):
    path = tmp_path / "plain"
    path.write_text("")
    out = subprocess.run(
        [sys.executable, "-c", RUN],
        capture_output=True,
        text=True,
        env={**os.environ, "NSVCTL_CACHE_DIR": str(path)},
    )
    assert out.returncode != 0
    assert f"NSVCTL_CACHE_DIR='{path}': is a file; must be a folder" in out.stderr


PLANT = """
import sys
sys.path.insert(0, sys.argv[1])
import numpy as np, nsvctl
assert nsvctl.__file__.startswith(sys.argv[1])
from nsvctl.vehicles.nsv import Vehicle, plant_derivative
x = np.array([0.05, 0.01, 0.02, 0.1, 0.2, 0.3])
print(repr(float(plant_derivative(x, np.zeros(3), np.zeros(3), np.zeros(3),
                                  Vehicle().constants())[5])))
"""


@pytest.mark.slow
def test_an_edit_of_a_module_that_machine_code_calls_into_gives_new_machine_code(tmp_path):
    """plant_derivative (vehicles/nsv.py) is cached by numba and inlines the kernels of
    blocks/kernels.py: an edit of blocks/kernels.py alone must change what it computes."""
    copy = tmp_path / "src"
    shutil.copytree(ROOT / "nsvctl", copy / "nsvctl", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(
        ROOT / "analysis", copy / "analysis", ignore=shutil.ignore_patterns("__pycache__")
    )
    (copy / "nsvctl" / "analysis").symlink_to(copy / "analysis")
    env = {"NSVCTL_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(copy)}
    before, _ = run(tmp_path, PLANT.replace("sys.argv[1]", repr(str(copy))), **env)
    kernels = copy / "nsvctl" / "blocks" / "kernels.py"
    text = kernels.read_text()
    assert "    return F + Gu + D\n" in text
    kernels.write_text(text.replace("    return F + Gu + D\n", "    return 2.0 * (F + Gu + D)\n"))
    after, _ = run(tmp_path, PLANT.replace("sys.argv[1]", repr(str(copy))), **env)
    assert float(after) == pytest.approx(2.0 * float(before), rel=1e-12)
    assert float(before) != 0.0


TABLE_RUN = """
import numpy as np, nsvctl
lag = nsvctl.first_order_actuator(1, 0.25, (-2.0, 2.0), 10.0, inputs="u", outputs="y")
resp = nsvctl.simulate(lag, nsvctl.time_grid(1.0, 1e-3), 1.0, 0.0, engine="linked")
print(repr(float(resp.outputs[-1])))
"""


@pytest.mark.slow
@pytest.mark.parametrize("entry", ["nsvctl_table_*.call", "loop_template.integrate"])
def test_a_damaged_entry_of_nsvctls_own_code_is_discarded_and_compiled_again(tmp_path, entry):
    """nsvctl's block functions (the C function generated for each function of their
    table, in the compile cache) and the runner of linked loops (in numba's cache of nsvctl's modules), each
    compiled once per install: their files are checksummed too."""
    numba_cache = tmp_path / "numba"
    env = {"NUMBA_CACHE_DIR": str(numba_cache)}
    expected, _ = run(tmp_path / "nsvctl", TABLE_RUN, **env)
    data = next(numba_cache.rglob(f"{entry}-*.nbc"))
    entry = data.name.partition("-")[0].rpartition(".")[0] if "table" in entry else entry
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2 : len(raw) // 2 + 64] = bytes(64)
    data.write_bytes(bytes(raw))
    result, notes = run(tmp_path / "nsvctl", TABLE_RUN, **env)
    assert result == expected
    assert "compile cache:" in notes and entry in notes, notes
    again, notes = run(tmp_path / "nsvctl", TABLE_RUN, **env)
    assert again == expected and "compile cache:" not in notes


@pytest.mark.slow
@pytest.mark.parametrize("numba_cache_dir", [None, "numba"])
def test_nsvctl_looks_for_numba_cache_files_where_numba_keeps_them(tmp_path, numba_cache_dir):
    """The checksums, the staleness check and the compile estimates read numba's cache
    folder: it must be numba's own (with NUMBA_CACHE_DIR, a hashed sub-folder)."""
    code = (
        "from nsvctl.engine.compiled import numba_cache_folder; from nsvctl.blocks import kernels; "
        "import pathlib; print(numba_cache_folder(pathlib.Path(kernels.__file__).parent) "
        "== pathlib.Path(kernels.saturate.stats.cache_path))"
    )
    env = {"NUMBA_CACHE_DIR": str(tmp_path / numba_cache_dir)} if numba_cache_dir else {}
    out, _ = run(tmp_path / "nsvctl", code, **env)
    assert out == "True"


#: What both second-process scripts do first: with the argument ``thread`` another thread
#: runs (so the second process is a new Python, not a fork); nsvctl's log kept in ``notes``.
SECOND_PROCESS = """
import logging, sys, threading
from nsvctl.blocks import functions, library
from nsvctl.engine import linking, registry
done = threading.Event()
if sys.argv[1:] == ["thread"]:
    threading.Thread(target=done.wait).start()
forks = linking.forks()
notes = []
class Keep(logging.Handler):
    def emit(self, record):
        notes.append(record.getMessage())
logger = logging.getLogger("nsvctl")
logger.addHandler(Keep())
logger.setLevel(logging.DEBUG)
"""

SHARED_COMPILE = (
    SECOND_PROCESS
    + """
keys = [library.LIBRARY_BLOCKS.unit(library.gain_output).key,
        functions.PAPER_BLOCKS.unit(functions.law_output).key]
here, there = linking.table_shares(keys)
h2, t2 = linking.table_shares(keys, here_extra=100.0)    # this process is busy: all there
assert (not h2 and len(t2) == 2) if there else (len(h2) == 2 and not t2)
seen = []
meanwhile = lambda: seen.append([k.is_compiled() for k in here + there])
linking.compile_tables(keys, meanwhile)
print(len(here), len(there), all(registry.table_function(key).is_compiled() for key in keys),
      [note for note in notes if "second process" in note], seen, forks)
done.set()
"""
)


def _with_second_process(tmp_path, code, second):
    """Run ``code`` on empty caches; with ``second="thread"`` it starts another thread
    first, so its second compile process is a new Python, not a fork."""
    out = subprocess.run(
        [sys.executable, "-c", code, *(["thread"] if second == "thread" else [])],
        capture_output=True,
        text=True,
        env={
            **os.environ,
            "NSVCTL_CACHE_DIR": str(tmp_path / "nsvctl"),
            "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
        },
    )
    assert out.returncode == 0, out.stderr
    return out


@pytest.mark.slow
@pytest.mark.parametrize("second", ["fork", "thread"])
def test_tables_compile_in_two_processes_and_this_one_loads_the_others_share(tmp_path, second):
    """On two cores the first loop after an install compiles half of nsvctl's table functions in a
    second process, forked from a process that runs one thread (on Linux) and a new Python
    process otherwise: it must succeed (no fallback), and this process must load its share
    from numba's cache without a damaged-file notice; on one core it compiles both."""
    out = _with_second_process(tmp_path, SHARED_COMPILE, second)
    two = len(os.sched_getaffinity(0)) >= 2
    forks = second == "fork" and sys.platform.startswith("linux")
    # what this process compiles meanwhile runs after its own share, before it loads the other
    expected = "1 1 True [] [[True, False]]" if two else "2 0 True [] [[True, True]]"
    assert out.stdout.strip() == f"{expected} {forks}", (out.stdout, out.stderr)
    assert "compile cache:" not in out.stderr


FAILED_SHARE = (
    SECOND_PROCESS
    + """
import numba

@numba.njit
def broken(t, x, u, p, y):
    y[0] = not_defined_anywhere

table = registry.FunctionTable("test_failed_share", (broken, library.gain_output), (1.0, 1.0))
here, there = linking.table_shares([u.key for u in table.units])
try:
    linking.compile_tables([u.key for u in table.units])
except Exception as exc:
    print(type(exc).__name__, [u.name for u in here], [u.name for u in there],
          table.units[1].is_compiled(),
          [("not_defined_anywhere" in n) for n in notes if "second process failed" in n])
done.set()
"""
)


@pytest.mark.slow
@pytest.mark.parametrize("second", ["fork", "thread"])
def test_a_second_process_that_fails_leaves_its_share_to_this_one(tmp_path, second):
    """A share the second process (forked or new) cannot compile is compiled here: the
    error is this process's own (as without a second process), and the second process's
    output is in the debug log, not on the terminal.  On one core there is no second
    process: this one compiles both and raises the same error."""
    out = _with_second_process(tmp_path, FAILED_SHARE, second)
    # the second process's failure is logged (a forked one failed on the function itself; a
    # new Python cannot import this script's table), and this process raises numba's error
    said = "True" if second == "fork" and sys.platform.startswith("linux") else "False"
    expected = (
        f"TypingError ['gain_output'] ['broken'] True [{said}]"
        if len(os.sched_getaffinity(0)) >= 2
        else "TypingError ['broken', 'gain_output'] [] False []"
    )
    assert out.stdout.strip() == expected, (out.stdout, out.stderr)
    assert "not_defined_anywhere" not in out.stderr


FIRST_RUN = """
import numba, numpy as np, nsvctl
from nsvctl.engine import codegen, loop_template

@numba.njit
def F(x, out):
    out[0] = -x[0]

@numba.njit
def G(x, out):
    out[0, 0] = 1.0

loop = nsvctl.tsm_loop(1, F, G, nsvctl.LoopGains(), nsvctl.SaturationLimits(1.0, -1.0))
t = nsvctl.time_grid(0.5, 1e-3)
U = np.vstack([np.sin(t), np.cos(t), 0.1 * np.ones_like(t)])
x0 = nsvctl.initial_state(loop, {"x[0]": 0.2, "z[0]": 0.2})
linked = nsvctl.simulate(loop, t, U, x0, method="euler", engine="linked")
ready = len(loop_template.integrate.signatures)
fused = nsvctl.simulate(loop, t, U, x0, method="euler", engine="fused")
print(ready, len(loop_template.integrate.signatures), np.array_equal(linked.outputs, fused.outputs))
"""


@pytest.mark.slow
def test_the_first_run_compiles_its_runner_while_the_tables_compile_and_only_once(tmp_path):
    """After an install the linked runner of the first run compiles while nsvctl's tables
    compile in a second process, without running (its addresses are placeholders then):
    the run that follows uses that compile, and equals the fused tier's."""
    out, notes = run(tmp_path / "nsvctl", FIRST_RUN, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    assert out == "1 1 True", (out, notes)
    assert notes.count("runner (single) of linked loops") == 1  # in the parts notice
    assert "compile cache:" not in notes


HOLD_ENTRY = """
import sys, time
from nsvctl.engine import codegen, compiled
from nsvctl.blocks import library
unit = library.LIBRARY_BLOCKS.unit(library.lag_actuator_update)   # the one TABLE_RUN calls
folder, stem = codegen._numba_cache_folder(), f"nsvctl_table_{unit.hash()}"
with compiled.entry_lock(folder, stem):
    half = folder / f"{stem}.call-0.py311.nbi"   # an entry another process still writes
    half.write_bytes(b"not yet")
    print("held", flush=True)
    time.sleep(float(sys.argv[1]))
    half.unlink()
"""


@pytest.mark.slow
def test_a_process_waits_for_an_entry_another_is_writing_instead_of_discarding_it(tmp_path):
    """Two workers of a campaign start on empty caches together: while one writes an entry
    of nsvctl's cache (its checksums not recorded yet) the other waits on the entry's OS
    lock, then compiles or loads it; it never takes the half-written files for damaged
    ones and discards them."""
    env = {
        **os.environ,
        "NSVCTL_CACHE_DIR": str(tmp_path / "nsvctl"),
        "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
    }
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_ENTRY, "20"], env=env, text=True, stdout=subprocess.PIPE
    )
    assert holder.stdout.readline().strip() == "held"
    out = subprocess.run([sys.executable, "-c", TABLE_RUN], env=env, text=True, capture_output=True)
    holder.wait()
    assert out.returncode == 0, out.stderr
    assert "compile cache:" not in out.stderr, out.stderr
    assert abs(float(out.stdout) - (1.0 - math.exp(-4.0))) < 2e-3  # the lag's response


SINGLE_OR_BATCH = """
import sys, numba, numpy as np, nsvctl
from nsvctl.engine.batch import CaseBatch, simulate_batch

@numba.njit
def lag_update(t, x, u, p, dx):
    dx[0] = (p[1] - x[0]) / p[0]

lag = nsvctl.compiled_system(lag_update, None, inputs=[], outputs=["y"], states=["y"],
                             params={"tau": 0.25, "target": 1.0}, name="lag", feedthrough=False)
if sys.argv[1] == "batch":
    batch = CaseBatch(lag, np.zeros((2, 1)), np.array([[0.25, 1.0], [0.5, 1.0]]), [None, None],
                      1.0, 1e-3, "euler")
    print(repr(float(simulate_batch(batch, metrics=False, threads=1).final_state[0, 0])))
else:
    resp = nsvctl.simulate(lag, nsvctl.time_grid(1.0, 1e-3), engine="linked")
    print(repr(float(resp.outputs[0, -1])))
"""


@pytest.mark.slow
@pytest.mark.parametrize(
    "rounds",
    [
        [["single"], ["batch"], ["single"]],  # one after the other: deterministic
        [["single", "batch", "single"], ["single", "batch"]],  # together on an empty cache
    ],
    ids=["in-turn", "together"],
)
def test_workers_sharing_an_empty_cache_give_no_damaged_entry_notice(tmp_path, rounds):
    """Campaign and tuning workers share nsvctl's cache, some running single runs, some
    batches, in turn or together, starting from an empty cache.  The runners of linked
    loops call one another (a batch's runner calls the single run's), and numba writes a
    callee's files when it compiles a caller: no process may find files another wrote
    unrecorded and discard them as damaged ("compile cache: discarded ...")."""
    env = {
        **os.environ,
        "NSVCTL_CACHE_DIR": str(tmp_path / "nsvctl"),
        "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
    }
    expected = 1.0 - (1.0 - 1e-3 / 0.25) ** 1000  # Euler on the lag, 1000 steps
    for kinds in rounds:
        workers = [
            subprocess.Popen(
                [sys.executable, "-c", SINGLE_OR_BATCH, kind],
                env=env,
                text=True,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
            )
            for kind in kinds
        ]
        for kind, worker in zip(kinds, workers):
            out, err = worker.communicate()
            assert worker.returncode == 0, err
            assert "compile cache:" not in err, (kind, err)
            assert float(out) == pytest.approx(expected, rel=1e-12)
