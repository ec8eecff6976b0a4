"""Result files by themselves (``orchestrator.results``): the cross-check CSV layout written and read back, the
result file that a run writes as it goes, and the ``.opt`` files, each against the text written out by hand.
"""
import numpy as np
import pytest

from orchestrator import OrchestratorError, RunFailed, results
from orchestrator.results import ResultFile, partial_path, read_csv, read_options, write_csv, write_options


@pytest.mark.parametrize("name, partial", [("run.csv", "run.partial.csv"), ("run.txt", "run.txt.partial.csv"),
                                           ("run", "run.partial.csv"), ("a.csv.csv", "a.csv.partial.csv")])
def test_a_run_is_written_to_its_partial_file_until_it_ends(tmp_path, name, partial):
    assert partial_path(tmp_path / name) == tmp_path / partial


def recorded():
    result = np.zeros(2, dtype=[("time", "f8"), ("x", "f8"), ("on", "?"), ("n", "i8"), ("text", "O")])
    result["time"], result["x"], result["on"], result["n"] = [0.0, 0.1], [1 / 3, -2e-300], [True, False], [7, -1]
    result["text"] = ['say "hi", then go', ""]
    return result


CSV = ('"time","x","on","n","text"\n'
       '0.0,0.3333333333333333,1,7,"say ""hi"", then go"\n'
       '0.1,-2e-300,0,-1,""\n')


def test_a_result_is_written_in_the_cross_check_layout_and_reads_back_to_the_same_doubles(tmp_path):
    path = write_csv(tmp_path / "deep" / "r.csv", recorded())
    assert path.read_text() == CSV
    back = read_csv(path)
    assert back.dtype.names == ("time", "x", "on", "n", "text")
    assert back["x"].tolist() == [1 / 3, -2e-300] and back["on"].tolist() == [1.0, 0.0]
    assert back["n"].tolist() == [7.0, -1.0] and back["text"].tolist() == ['say "hi", then go', ""]
    assert back.dtype["text"] == object and back.dtype["n"] == np.float64
    assert write_csv(tmp_path / "some.csv", recorded(), ["n", "time", "x"]).read_text() == (
        '"time","n","x"\n0.0,7,0.3333333333333333\n0.1,-1,-2e-300\n')


def test_other_tools_booleans_and_spacing_are_read(tmp_path):
    path = tmp_path / "other.csv"
    path.write_text('time, flag ,y\n0, true,1.5\n1,FALSE , 2\n')
    back = read_csv(path)
    assert back.dtype.names == ("time", "flag", "y")
    assert back["flag"].tolist() == [1.0, 0.0] and back["y"].tolist() == [1.5, 2.0]


@pytest.mark.parametrize("text, message", [
    ("", "{path}: empty file, expected a header line"),
    ("\n1,2\n", "{path}: empty file, expected a header line"),
    ("t,y\n0,1\n", "{path}: the first column must be 'time', not 't'"),
    ("time,y,y\n0,1,2\n", "{path}: a column name is given twice"),
    ("time,,y\n0,1,2\n", "{path}: column 2 of the header has no name"),
    ("time,y\n0,1\n1\n", "{path}, line 3: 1 values for 2 columns"),
    ("time,y\n0,1\nsoon,2\n", "{path}, line 3: time 'soon' is not a number"),
    ("time,y\n0,1\n-1,2\n", "{path}: time must be finite and must not decrease"),
    ("time,y\n0,1\ninf,2\n", "{path}: time must be finite and must not decrease"),
], ids=["empty", "no header", "not time", "twice", "unnamed", "short row", "time text", "decreasing", "infinite"])
def test_a_file_that_is_not_a_result_is_named_with_its_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError) as refused:
        read_csv(path)
    assert str(refused.value) == message.format(path=path)


def test_a_missing_result_is_named(tmp_path):
    with pytest.raises(ValueError, match=f"^{tmp_path / 'none.csv'}: No such file or directory$"):
        read_csv(tmp_path / "none.csv")


def test_a_result_file_holds_its_rows_in_the_partial_file_until_the_run_is_complete(tmp_path):
    path = tmp_path / "runs" / "r.csv"
    path.parent.mkdir()
    path.write_text("an earlier run")
    file = ResultFile(path, ["time", "x", "on"], flush_seconds=3600.0)
    assert path.read_text() == "an earlier run"   # until this run has a row
    partial = tmp_path / "runs" / "r.partial.csv"
    assert partial.read_text() == '"time","x","on"\n'
    file.write([0.0, 0.5, True])
    assert not path.exists()                     # an earlier run's result does not look like this one's
    assert not file.due() and file.handed == 1 and file.rows == 0
    assert partial.read_text() == '"time","x","on"\n'   # kept, not yet due
    file.write_columns([np.array([0.1, 0.2]), np.array([1.5, 2.5]), np.array([False, True])])
    assert file.rows == 3 and file.handed == 3
    assert partial.read_text() == '"time","x","on"\n0.0,0.5,1\n0.1,1.5,0\n0.2,2.5,1\n'
    assert file.complete() == path and not partial.exists()
    assert path.read_text() == '"time","x","on"\n0.0,0.5,1\n0.1,1.5,0\n0.2,2.5,1\n'


@pytest.mark.parametrize("first", ["row", "columns", None])
def test_an_earlier_result_goes_with_the_first_row_and_stays_if_the_run_ends_before_it(tmp_path, first):
    path = tmp_path / "r.csv"
    path.write_text("an earlier run")
    file = ResultFile(path, ["time"], flush_seconds=3600.0)
    if first == "row":
        file.write([0.0])
    elif first == "columns":
        file.write_columns([np.array([0.0, 0.1])])
    assert path.exists() is (first is None)
    assert file.abandon() == tmp_path / "r.partial.csv"
    assert (path.read_text() == "an earlier run") if first is None else not path.exists()


def test_an_earlier_result_that_cannot_be_removed_fails_the_run_at_its_first_row_naming_it(tmp_path):
    (tmp_path / "r.csv").mkdir()   # a folder where the result goes
    file = ResultFile(tmp_path / "r.csv", ["time"], flush_seconds=3600.0)
    with pytest.raises(RunFailed) as failed:
        file.write([0.0])
    assert str(failed.value).startswith(f"{tmp_path / 'r.csv'}: the earlier result cannot be removed (")   # the OS's why
    assert file.abandon() == tmp_path / "r.partial.csv"


def test_rows_are_written_when_due_and_an_abandoned_run_keeps_them_in_its_partial_file(tmp_path):
    file = ResultFile(tmp_path / "a" / "b" / "r.csv", ["time", "n"], flush_seconds=0.0)
    file.write([0.0, np.int64(3)])
    assert file.rows == 1                          # due at once
    many = ResultFile(tmp_path / "many.csv", ["time"], flush_seconds=3600.0)
    for k in range(600):                           # three chunks of at most 256 rows
        many.write([float(k)])
    many.flush()
    assert many.rows == 600 and many.handed == 600
    assert many.abandon() == tmp_path / "many.partial.csv" and not (tmp_path / "many.csv").exists()
    assert read_csv(tmp_path / "many.partial.csv")["time"].tolist() == [float(k) for k in range(600)]
    file.write([1.0, 4])
    assert file.abandon().read_text() == '"time","n"\n0.0,3\n1.0,4\n'


def test_a_result_file_that_cannot_be_made_is_named(tmp_path):
    (tmp_path / "plain").write_text("a file, not a folder")
    with pytest.raises(OrchestratorError, match=f"^{tmp_path / 'plain' / 'r.partial.csv'}: cannot be written "):
        ResultFile(tmp_path / "plain" / "r.csv", ["time"])


def test_the_options_of_a_reference_result_are_written_and_read_back(tmp_path):
    path = write_options(tmp_path / "M_ref.opt", 0.0, 2.5, 0.01)
    assert path.read_text() == "StartTime, 0.0\nStopTime, 2.5\nStepSize, 0.01\nRelTol, 0.0001\n"
    assert read_options(path) == {"StartTime": 0.0, "StopTime": 2.5, "StepSize": 0.01, "RelTol": 1e-4}
    path.write_text("StartTime, 0\n\nStopTime: 2\n")
    with pytest.raises(ValueError) as refused:
        read_options(path)
    assert str(refused.value) == f"{path}, line 3: expected 'Key, number', got 'StopTime: 2'"


def test_a_result_is_written_into_folders_made_for_it_and_a_time_given_twice_is_read(tmp_path):
    # a reference result of another tool may give one time twice (an event: the values before and after it)
    result = np.array([(0.0, 1.0), (0.5, 1.0), (0.5, 2.0)], dtype=[("time", "f8"), ("y", "f8")])
    path = write_csv(tmp_path / "a" / "b" / "r.csv", result)
    assert path.read_bytes() == b'"time","y"\n0.0,1.0\n0.5,1.0\n0.5,2.0\n'
    assert read_csv(path).tolist() == result.tolist()


def test_a_file_that_is_not_text_is_named_with_what_cannot_be_read(tmp_path):
    path = tmp_path / "binary.csv"
    path.write_bytes(b"\xff\xfetime,y\n")
    with pytest.raises(ValueError) as refused:
        read_csv(path)
    assert str(refused.value) == f"{path}: 'utf-8' codec can't decode byte 0xff in position 0: invalid start byte"


def test_an_option_with_more_than_one_value_is_refused(tmp_path):
    path = tmp_path / "M_ref.opt"
    path.write_text("StartTime, 0\nStepSize, 1e-3, 5\n")
    with pytest.raises(ValueError) as refused:
        read_options(path)
    assert str(refused.value) == f"{path}, line 2: expected 'Key, number', got 'StepSize, 1e-3, 5'"


class FillingUp:
    """The raw file of a ResultFile that takes ``room`` more bytes and then raises ``error`` (a full disk, or an
    interruption), after writing what fitted of the last write."""

    def __init__(self, raw, room, error):
        self.raw, self.room, self.error = raw, room, error

    def write(self, data):
        if self.room <= 0:
            raise self.error
        written = self.raw.write(data[:self.room])
        self.room -= written
        return written

    def __getattr__(self, name):
        return getattr(self.raw, name)


HEADER, ROW_0, ROW_1 = '"time","x"\n', "0.0,1.5\n", "0.5,2.5\n"


@pytest.mark.parametrize("rows_before", [0, 1, 2])
def test_a_full_disk_midway_through_a_row_leaves_the_whole_rows_and_names_how_many(tmp_path, rows_before):
    file = ResultFile(tmp_path / "r.csv", ["time", "x"], flush_seconds=3600.0)
    for k in range(rows_before):   # each flushed by itself
        file.write([0.5 * k, 1.5 + k])
        file.flush()
    file._file = FillingUp(file._file, 3, OSError(28, "No space left on device"))   # "1.0" of the next row fits
    file.write([0.5 * rows_before, 9.0])
    with pytest.raises(RunFailed) as failed:
        file.flush()
    whole = HEADER + (ROW_0 + ROW_1)[:len(ROW_0) * rows_before]
    assert str(failed.value) == f"{file.partial}: No space left on device after {rows_before} rows; those are kept"
    assert file.partial.read_text() == whole and file.rows == file.handed == rows_before   # the rest is dropped
    assert file.abandon() == file.partial and file.partial.read_text() == whole


def test_an_interruption_midway_through_a_row_leaves_the_whole_rows_and_the_rest_is_written_once(tmp_path):
    file = ResultFile(tmp_path / "r.csv", ["time", "x"], flush_seconds=3600.0)
    file.write([0.0, 1.5])
    file.flush()
    raw = file._file
    file._file = FillingUp(raw, 3, KeyboardInterrupt())
    file.write([0.5, 2.5])
    with pytest.raises(KeyboardInterrupt):
        file.flush()
    assert file.partial.read_text() == HEADER + ROW_0 and file.rows == 1 and file.handed == 2
    file._file = raw
    assert file.abandon().read_text() == HEADER + ROW_0 + ROW_1


def test_rows_kept_are_due_to_be_written_a_second_after_the_last_write(tmp_path, monkeypatch):
    now = [100.0]
    monkeypatch.setattr(results.time, "monotonic", lambda: now[0])
    file = ResultFile(tmp_path / "r.csv", ["time"])
    now[0] = 100.999
    assert not file.due()
    now[0] = 101.0
    assert file.due()
    file.flush()
    now[0] = 101.5
    assert not file.due()


@pytest.mark.parametrize("column, said", [
    ("u", "'abc' at t = 1 s is not a number"),     # the first text that is no number, at its time
    ("n", None), ("flag", None),                    # numbers, Booleans
])
def test_a_column_of_text_that_is_no_number_is_said_with_its_first_such_value(tmp_path, column, said):
    path = tmp_path / "in.csv"
    path.write_text("time,u,n,flag\n0,1.5,1,true\n1,abc,2,false\n2,def,3,true\n")
    assert results.not_a_number(read_csv(path), column) == said


@pytest.mark.parametrize("value, said", [
    ("9007199254740991", None),                                        # 2^53 - 1: exact
    ("9007199254740993", "9007199254740992 at t = 1 s is 2^53 or more"),   # read rounded to 2^53
    ("-9007199254740992", "-9007199254740992 at t = 1 s is 2^53 or more"),
    ("abc", None),                                                     # text: not_a_number's to say
])
def test_an_integer_a_double_does_not_hold_exactly_is_said_with_its_time(tmp_path, value, said):
    path = tmp_path / "in.csv"
    path.write_text(f"time,big\n0,1\n1,{value}\n")
    found = results.inexact_integer(read_csv(path), "big")
    assert found == (None if said is None else said + " in magnitude, which a table's numbers (read as doubles) do "
                                                      "not hold exactly")
