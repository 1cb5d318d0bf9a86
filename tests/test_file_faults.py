"""Fault test of the files nsvctl writes and reads back: each is damaged in several ways
(flipped bytes, cut, metadata removed or cut, wrong types, a clean-looking edit) and must be
refused, naming the file, or repaired as documented (docs/safety.md), never loaded as if whole;
on the command line, one error line and exit code 2, never a traceback."""

import json
import os

import numpy as np
import pytest
import control

from nsvctl.cli import main
from nsvctl.files.integrity import DamagedFile
from nsvctl.blocks.params import CascadeOptions
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import ScenarioResult, load_result


def _flip(path, offset, count=64):
    """Invert ``count`` bytes of the file from ``offset``."""
    with open(path, "r+b") as fh:
        fh.seek(offset)
        data = fh.read(count)
        fh.seek(offset)
        fh.write(bytes(b ^ 0xFF for b in data))


def _truncate(path, fraction):
    size = os.path.getsize(path)
    with open(path, "r+b") as fh:
        fh.truncate(int(size * fraction))


# ---------------------------------------------------------------- saved results (Parquet)


@pytest.fixture
def saved_result(tmp_path):
    """A saved scenario result: time, 3 outputs and 2 states at 4001 points (synthetic:
    nothing is simulated)."""
    t = np.linspace(0.0, 2.0, 4001)
    rng = np.random.default_rng(7)
    response = control.TimeResponseData(
        t,
        rng.normal(size=(3, t.size)),
        rng.normal(size=(2, t.size)),
        None,
        output_labels=["alpha", "beta", "mu"],
        state_labels=["x[0]", "x[1]"],
        title="fault test",
        sysname="cascade",
        issiso=False,
    )
    result = ScenarioResult(
        response, Scenario(T=2.0), "tuned", CascadeOptions(), {"alpha_rms_deg": 0.01}, 0.5
    )
    folder = tmp_path / "run"
    result.save(str(folder), figures=False)
    return folder, result


def test_saved_result_reloads_whole(saved_result):
    folder, result = saved_result
    back = load_result(str(folder))
    assert np.array_equal(back.response.outputs, result.response.outputs)
    assert np.array_equal(back.response.states, result.response.states)
    assert back.metrics == result.metrics


@pytest.mark.parametrize("fraction", [0.1, 0.3, 0.5, 0.7, 0.9])
def test_parquet_with_flipped_bytes_is_refused(saved_result, fraction):
    folder, _ = saved_result
    path = folder / "timeseries.parquet"
    _flip(path, int(os.path.getsize(path) * fraction))
    with pytest.raises(DamagedFile, match="timeseries.parquet: damaged"):
        load_result(str(folder))


@pytest.mark.parametrize("fraction", [0.5, 0.99])
def test_truncated_parquet_is_refused(saved_result, fraction):
    folder, _ = saved_result
    _truncate(folder / "timeseries.parquet", fraction)
    with pytest.raises(DamagedFile, match="timeseries.parquet: damaged"):
        load_result(str(folder))


def _rewrite(path, change):
    """Rewrite the Parquet file with ``change(table)`` (what another tool could do)."""
    import pyarrow.parquet as pq

    table = change(pq.read_table(path))
    pq.write_table(table, path)


def _schema_metadata(table, change):
    meta = {k.decode(): v.decode() for k, v in table.schema.metadata.items()}
    return table.replace_schema_metadata(change(meta))


@pytest.mark.parametrize(
    "change, problem",
    [
        (lambda t: t.slice(0, t.num_rows // 2), "4001 rows x 6 columns recorded, 2000 x 6 found"),
        (lambda t: t.drop_columns(["beta"]), "4001 rows x 6 columns recorded, 4001 x 5 found"),
        (
            lambda t: _schema_metadata(
                t, lambda m: {k: v for k, v in m.items() if k != "nsvctl_integrity"}
            ),
            "no 'nsvctl_integrity' record",
        ),
        (lambda t: t.replace_schema_metadata(None), "no 'nsvctl_integrity' record"),
        (
            lambda t: _schema_metadata(
                t, lambda m: {**m, "nsvctl_integrity": m["nsvctl_integrity"][:20]}
            ),
            "record is cut or malformed",
        ),
        (
            lambda t: _schema_metadata(t, lambda m: {**m, "metadata": m["metadata"][:40]}),
            "differs from the SHA-256",
        ),
        (
            lambda t: t.set_column(
                1,
                t.schema.field(1).with_type(__import__("pyarrow").float32()),
                t.column(1).cast("float32"),
            ),
            "differs from the SHA-256",
        ),
        (
            lambda t: t.set_column(
                1,
                t.schema.field(1),
                __import__("pyarrow").array(np.asarray(t.column(1)) * (1 + 1e-12)),
            ),
            "differs from the SHA-256",
        ),
    ],
    ids=[
        "rows cut",
        "column dropped",
        "integrity record removed",
        "all metadata removed",
        "integrity record cut",
        "nsvctl metadata cut",
        "column as float32",
        "values edited",
    ],
)
def test_rewritten_parquet_is_refused(saved_result, change, problem):
    folder, _ = saved_result
    _rewrite(folder / "timeseries.parquet", change)
    with pytest.raises(DamagedFile) as info:
        load_result(str(folder))
    assert str(info.value).startswith(f"{folder / 'timeseries.parquet'}: damaged: ")
    assert problem in str(info.value)


# ---------------------------------------------------------------- gains files


@pytest.fixture
def gains_file(tmp_path):
    from nsvctl.files.gains_file import write_gains
    from nsvctl.blocks.params import GAIN_SETS

    return write_gains(str(tmp_path / "mine.json"), GAIN_SETS["tuned"], "mine")


def _edit(path, change):
    data = json.loads(open(path).read())
    change(data)
    with open(path, "w") as fh:
        json.dump(data, fh)


def _set_gain(value, *, version=None):
    def change(data):
        data["gains"]["slow"]["observer"]["K"] = value
        if version is not None:
            data["version"] = version
            data.pop("sha256")

    return change


@pytest.mark.parametrize(
    "damage, error, message",
    [
        (lambda p: _flip(p, os.path.getsize(p) // 2), ValueError, "not valid JSON"),
        (lambda p: _flip(p, os.path.getsize(p) // 2, 1), ValueError, ""),
        (lambda p: _truncate(p, 0.5), ValueError, "not valid JSON"),
        (lambda p: _edit(p, lambda d: d.pop("sha256")), DamagedFile, "no 'sha256' checksum"),
        (
            lambda p: _edit(p, lambda d: d.update(sha256="0" * 64)),
            DamagedFile,
            "differs from the 'sha256' checksum",
        ),
        (lambda p: _edit(p, _set_gain([21.0])), DamagedFile, "differs from the 'sha256' checksum"),
        (
            lambda p: _edit(p, lambda d: d.update(version=4)),
            ValueError,
            "version=4: must be one of [1, 2, 3]",
        ),
        (
            lambda p: _edit(p, lambda d: d.pop("version")),
            ValueError,
            "version=None: must be an integer",
        ),
        (
            lambda p: _edit(p, lambda d: d.update(version="2")),
            ValueError,
            "version='2': must be an integer",
        ),
        (
            lambda p: _edit(p, _set_gain([20.0, 20.0], version=1)),
            ValueError,
            "gains.slow.observer.K: ObserverGains.K=(20.0, 20.0): has 2 channels, the loop has n=3",
        ),
        (
            lambda p: _edit(p, _set_gain(["20"], version=1)),
            ValueError,
            "gains.slow.observer.K='20': must be a real number",
        ),
        (lambda p: _edit(p, _set_gain({"a": 1}, version=1)), ValueError, "gains.slow.observer.K"),
        (
            lambda p: open(p, "w").write("[" * 100_000 + "]" * 100_000),
            ValueError,
            "nested deeper than its reader follows",
        ),
        (
            lambda p: open(p, "w").write('{"a":' * 100_000 + "1" + "}" * 100_000),
            ValueError,
            "nested deeper than its reader follows",
        ),
    ],
    ids=[
        "64 bytes flipped",
        "1 byte flipped",
        "cut",
        "checksum removed",
        "checksum wrong",
        "gain edited",
        "unknown version",
        "no version",
        "version a string",
        "2 values for 3 channels",
        "gain a string",
        "gain a table",
        "nested lists 100000 deep",
        "nested objects 100000 deep",
    ],
)
def test_damaged_gains_files_are_refused_naming_the_file(gains_file, damage, error, message):
    from nsvctl.files.gains_file import load_gains

    damage(gains_file)
    with pytest.raises(error) as info:
        load_gains(gains_file)
    assert str(info.value).startswith(f"{gains_file}: ") and message in str(info.value)
    assert "\n" not in str(info.value)


def _insert_before_gain(text):
    """Write ``text`` into the gains file just before ``K`` of the slow observer, as JSON."""

    def change(path):
        with open(path) as fh:
            content = fh.read()
        head, tail = content.split('"observer": {', 1)
        with open(path, "w") as fh:
            fh.write(head + '"observer": {' + text + tail)

    return change


@pytest.mark.parametrize(
    "damage, message",
    [
        # the hidden first value: the checksum is over what Python keeps (the last one)
        (
            _insert_before_gain('"K": [1000000.0], '),
            "key 'gains.slow.observer.K': given twice in one object",
        ),
        (
            _insert_before_gain('"p": ' + "7" * 5000 + ", "),
            "key 'gains.slow.observer.p': an integer of 5000 digits, more than Python's limit",
        ),
    ],
    ids=["a key given twice", "a 5000-digit integer"],
)
def test_a_malformed_gains_file_is_refused_naming_the_file_and_key(
    gains_file, tmp_path, capsys, damage, message
):
    from nsvctl.files.gains_file import load_gains

    damage(gains_file)
    with pytest.raises(ValueError) as info:
        load_gains(gains_file)
    assert str(info.value).startswith(f"{gains_file}: ") and message in str(info.value)
    code = main(["paper", "--gains", gains_file, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and gains_file in err and message in err
    assert not (tmp_path / "out").exists()


def test_every_json_file_nsvctl_reads_refuses_a_key_given_twice(tmp_path):
    """The reader of :mod:`nsvctl.files.jsonio` is nsvctl's one reader of JSON files: an
    output folder's marker with a key twice is refused as not nsvctl's."""
    from nsvctl.files.outputs import MARKER, output_folder

    folder = tmp_path / "out"
    folder.mkdir()
    (folder / MARKER).write_text(
        '{"owner": "nsvctl paper", "written": [], "owner": "nsvctl compare", "written": []}'
    )
    with pytest.raises(ValueError, match="not an nsvctl outputs marker"):
        with output_folder(str(folder), "nsvctl compare"):
            pass


def test_a_hand_written_gains_file_is_read_as_version_1(gains_file):
    from nsvctl.files.gains_file import load_gains

    _edit(gains_file, _set_gain([20.0, 30.0, 40.0], version=1))
    assert load_gains(gains_file).slow.observer.K == (20.0, 30.0, 40.0)


def _two_channel_gains(path):
    _edit(path, _set_gain([20.0, 20.0], version=1))
    return "gains.slow.observer.K: ObserverGains.K=(20.0, 20.0): has 2 channels, the loop has n=3"


def test_paper_refuses_a_wrong_gains_file_at_once(gains_file, tmp_path, capsys):
    rule = _two_channel_gains(gains_file)
    code = main(["paper", "--gains", gains_file, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and gains_file in err and rule in err
    assert not (tmp_path / "out").exists()  # refused before anything ran


@pytest.mark.parametrize("command", ["campaign", "tune"])
def test_campaigns_and_tunings_refuse_a_wrong_gains_file_at_load(
    gains_file, tmp_path, capsys, command
):
    rule = _two_channel_gains(gains_file)
    definition = tmp_path / "c.toml"
    text = f'name = "c"\ncases = 2\nseed = 1\ngains = "{gains_file}"\n'
    if command == "tune":
        text += (
            '[tune]\ntrials = 2\n[tune.objective]\nmetrics = ["alpha_rms_deg"]\n'
            '[tune.parameters]\n"slow.observer.K" = { low = 2.0, high = 200.0 }\n'
        )
    definition.write_text(text)
    code = main([command, str(definition), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert f"{definition}: {gains_file}: {rule}" in err
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- campaign journals

JOURNAL_CAMPAIGN = (
    'name = "j"\ncases = 4\nseed = 3\nbatch_size = 2\nt_skip = 0.5\n'
    '[scenario]\nT = 1.0\ndt = 1e-3\n'
    '[vary]\neps_F = { dist = "uniform", low = -0.3, high = 0.3 }\n'
)


@pytest.fixture(scope="module")
def finished_campaign(tmp_path_factory):
    """A finished 4-case campaign: (definition file, output folder, journal bytes)."""
    folder = tmp_path_factory.mktemp("campaign")
    definition = folder / "j.toml"
    definition.write_text(JOURNAL_CAMPAIGN)
    out = folder / "out"
    assert (
        main(
            [
                "campaign",
                str(definition),
                "--out",
                str(out),
                "--executor",
                "serial",
                "--no-progress",
            ]
        )
        == 0
    )
    return definition, out, (out / "j.jsonl").read_bytes()


def _journal_copy(finished_campaign, tmp_path):
    import shutil

    definition, out, _ = finished_campaign
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    return definition, copy, copy / "j.jsonl"


def _edit_line(number, change):
    """Rewrite line ``number`` (1-based) of a journal as ``change(row)``, as JSON."""

    def damage(path):
        lines = path.read_bytes().splitlines(keepends=True)
        row = json.loads(lines[number - 1])
        lines[number - 1] = (json.dumps(change(row)) + "\n").encode()
        path.write_bytes(b"".join(lines))

    return damage


def _edit_text(number, change):
    """Rewrite the bytes of line ``number`` (1-based) of a journal as ``change(line)``."""

    def damage(path):
        lines = path.read_bytes().splitlines(keepends=True)
        lines[number - 1] = change(lines[number - 1])
        path.write_bytes(b"".join(lines))

    return damage


def _flip_line(number):
    def damage(path):
        lines = path.read_bytes().splitlines(keepends=True)
        _flip(path, sum(map(len, lines[: number - 1])) + 10, 64)

    return damage


@pytest.mark.parametrize(
    "damage, line, message",
    [
        (_flip_line(2), 2, "not a JSON row"),
        (
            _edit_line(2, lambda r: {**r, "alpha_rms_deg": r["alpha_rms_deg"] * 2}),
            2,
            "the row differs from its 'row_sha256'",
        ),
        (
            _edit_line(3, lambda r: {**r, "passed": not r["passed"]}),
            3,
            "the row differs from its 'row_sha256'",
        ),
        (
            _edit_line(1, lambda r: {k: v for k, v in r.items() if k != "row_sha256"}),
            1,
            "a row without its 'row_sha256'",
        ),
        (_edit_line(1, lambda r: [r]), 1, "a row without its 'row_sha256'"),
        (
            _edit_line(2, lambda r: {**r, "index": str(r["index"])}),
            2,
            "the row differs from its 'row_sha256'",
        ),
        (
            lambda p: p.write_bytes(p.read_bytes() + p.read_bytes().splitlines(keepends=True)[0]),
            5,
            "already recorded",
        ),
        (
            _edit_text(
                2,
                lambda line: line.replace(
                    b'{"index": ', b'{"index": ' + b"1" * 5000 + b', "index": '
                ),
            ),
            2,
            "not a JSON row (key 'index': an integer of 5000 digits",
        ),
        (
            _edit_text(3, lambda line: line.replace(b'{"index": ', b'{"index": 0, "index": ')),
            3,
            "not a JSON row (key 'index': given twice",
        ),
    ],
    ids=[
        "64 bytes flipped",
        "a metric edited",
        "passed flipped",
        "checksum removed",
        "row not an object",
        "index a string",
        "row duplicated",
        "a 5000-digit integer",
        "a key given twice",
    ],
)
def test_a_damaged_journal_is_refused_on_resume(
    finished_campaign, tmp_path, capsys, damage, line, message
):
    definition, out, journal = _journal_copy(finished_campaign, tmp_path)
    damage(journal)
    damaged = journal.read_bytes()
    capsys.readouterr()
    code = main(
        [
            "campaign",
            str(definition),
            "--out",
            str(out),
            "--resume",
            "--executor",
            "serial",
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert f"{journal}:{line}: damaged: " in err and message in err
    assert journal.read_bytes() == damaged  # nothing appended, nothing rewritten


@pytest.mark.slow
@pytest.mark.parametrize("keep", [0.3, 0.7, 0.95])
def test_a_journal_cut_by_a_crash_is_repaired_and_its_cases_run_again(
    finished_campaign, tmp_path, keep
):
    from nsvctl.analysis.journal import read_journal

    definition, out, journal = _journal_copy(finished_campaign, tmp_path)
    whole = read_journal(str(journal))
    _truncate(journal, keep)
    assert (
        main(
            [
                "campaign",
                str(definition),
                "--out",
                str(out),
                "--resume",
                "--executor",
                "serial",
                "--no-progress",
            ]
        )
        == 0
    )
    assert read_journal(str(journal), 4) == whole  # the cut cases ran again, equal
