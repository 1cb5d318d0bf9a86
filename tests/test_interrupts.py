"""A Ctrl-C that a finalizer swallows still ends a command (nsvctl.interrupts)."""

import json
import signal
import sys

import pytest

from nsvctl.engine.progress import progress_bar
from nsvctl.files.outputs import MARKER, output_folder
from nsvctl.interrupts import raise_if_interrupted, remembered_interrupts


class LosesCtrlC:
    """Ctrl-C pressed while Python runs a finalizer (matplotlib's transforms have weakref
    callbacks, so drawing a figure runs many): the KeyboardInterrupt is raised inside the
    finalizer, printed as "Exception ignored", and lost."""

    def __del__(self):
        signal.raise_signal(signal.SIGINT)


@pytest.fixture
def lost(monkeypatch):
    """The exceptions finalizers lost (Python's unraisable hook), with Python's own Ctrl-C
    handler installed whatever the test runner left (a background run ignores SIGINT)."""
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(u.exc_type))
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield seen
    signal.signal(signal.SIGINT, previous)


def test_without_remembering_a_lost_ctrl_c_lets_the_outputs_look_finished(tmp_path, lost):
    """Why the module exists: the same block, with Python's handler alone."""
    folder = tmp_path / "out"
    with output_folder(str(folder), "nsvctl compare"):
        (folder / "comparison.json").write_text("{}")
        LosesCtrlC()
    assert lost == [KeyboardInterrupt]
    assert "incomplete" not in json.loads((folder / MARKER).read_text())


def test_a_remembered_ctrl_c_marks_the_outputs_incomplete(tmp_path, lost):
    folder = tmp_path / "out"
    with remembered_interrupts():
        with pytest.raises(KeyboardInterrupt):
            with output_folder(str(folder), "nsvctl compare"):
                (folder / "comparison.json").write_text("{}")
                LosesCtrlC()
                written_after = True  # the block went on: the interrupt was lost here
    assert lost == [KeyboardInterrupt] and written_after
    marker = json.loads((folder / MARKER).read_text())
    assert marker["incomplete"] is True and marker["written"] == ["comparison.json"]
    raise_if_interrupted()  # forgotten once the command has ended


def test_a_remembered_ctrl_c_ends_a_run_at_its_next_progress_step(lost):
    steps = []
    with remembered_interrupts():
        bar = progress_bar(3, False, "test", "step")
        with pytest.raises(KeyboardInterrupt):
            for step in range(3):
                if step == 1:
                    LosesCtrlC()
                bar.update(1)
                steps.append(step)
    assert steps == [0] and lost == [KeyboardInterrupt]


def test_a_ctrl_c_that_propagates_ends_the_block_as_before(lost):
    with remembered_interrupts():
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    assert lost == []
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_an_ignored_or_foreign_sigint_handler_is_left_alone(lost):
    def foreign(signum, frame):
        pass

    for handler in (signal.SIG_IGN, foreign):
        signal.signal(signal.SIGINT, handler)
        with remembered_interrupts():
            assert signal.getsignal(signal.SIGINT) is handler
            signal.raise_signal(signal.SIGINT)  # ignored, or handled by its owner
            raise_if_interrupted()
        assert signal.getsignal(signal.SIGINT) is handler
