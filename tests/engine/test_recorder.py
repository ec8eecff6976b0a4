"""The recording observer by itself (``orchestrator.observer.Recorder``), on a stand-in for an execution whose
stored values the test sets step by step: typed and scaled columns, Strings, the CSV as the run goes, the
memory bound.
"""
import numpy as np
import pytest

from orchestrator import OrchestratorError, observer
from orchestrator.observer import Recorder
from orchestrator.units import Affine


class StandIn:
    """What a Recorder asks of an execution: names, types, where each value is stored, and the store."""

    n_steps = 2
    types = {"A.x": "Real", "A.on": "Boolean", "A.n": "Integer", "A.s": "String"}

    def __init__(self):
        self.values = np.zeros(3)
        self.texts = [""]

    def output_variables(self):
        return list(self.types)

    def variable_type(self, name):
        return self.types[name]

    def value_source(self, name):
        return {"A.x": (0, None, Affine(2.0, 1.0)), "A.on": (1, None, None), "A.n": (2, None, None),
                "A.s": (None, (self.texts, 0), None)}[name]


STEPS = [((0.5, 0.0, 2.6), "first"), ((1.0, -1.0, -0.4), 'a "quoted", text'), ((-1.5, 1.0, 7.0), "")]


def run(recorder, execution, steps=STEPS, error=None):
    recorder.prepare(execution)
    recorder.started(execution, np.array([0.0, 0.5, 1.0][:len(steps)]))
    for k, (numbers, text) in enumerate(steps):
        execution.values[:] = numbers
        execution.texts[0] = text
        recorder.observed(k, 0.5 * k)
    recorder.finished(len(steps) - 1, error)
    return recorder


def test_every_output_is_recorded_typed_and_scaled_at_every_point(tmp_path):
    result = run(Recorder(csv_path=tmp_path / "r.csv"), StandIn()).result
    assert result.dtype.names == ("time", "A.x", "A.on", "A.n", "A.s")
    assert [result.dtype[n].kind for n in result.dtype.names] == ["f", "f", "b", "i", "O"]
    assert result["time"].tolist() == [0.0, 0.5, 1.0]
    assert result["A.x"].tolist() == [2.0, 3.0, -2.0]              # 2 v + 1
    assert result["A.on"].tolist() == [False, True, True]           # anything but 0 is true
    assert result["A.n"].tolist() == [3, 0, 7]                      # rounded, not cut
    assert result["A.s"].tolist() == ["first", 'a "quoted", text', ""]
    assert (tmp_path / "r.csv").read_text() == ('"time","A.x","A.on","A.n","A.s"\n0.0,2.0,0,3,"first"\n'
                                                '0.5,3.0,1,0,"a ""quoted"", text"\n1.0,-2.0,1,7,""\n')


def test_the_variables_asked_for_are_recorded_once_each_in_the_order_first_named():
    result = run(Recorder(["A.n", "A.x", "A.n"]), StandIn()).result
    assert result.dtype.names == ("time", "A.n", "A.x") and result["A.n"].tolist() == [3, 0, 7]


def test_a_run_that_fails_keeps_its_rows_in_the_partial_file(tmp_path):
    recorder = run(Recorder(["A.x"], tmp_path / "r.csv"), StandIn(), STEPS[:2], error=RuntimeError("stopped"))
    assert recorder.written == tmp_path / "r.partial.csv" and not (tmp_path / "r.csv").exists()
    assert recorder.written.read_text() == '"time","A.x"\n0.0,2.0\n0.5,3.0\n'
    assert recorder.result["A.x"].tolist() == [2.0, 3.0]


def test_a_run_that_never_started_leaves_an_empty_partial_file(tmp_path):
    recorder = Recorder(["A.x"], tmp_path / "r.csv")
    recorder.prepare(StandIn())
    recorder.finished(0, RuntimeError("refused"))
    assert recorder.result is None and recorder.written.read_text() == '"time","A.x"\n'


def test_recording_more_than_memory_allows_is_refused_before_the_run(monkeypatch):
    monkeypatch.setattr(observer, "MAX_RECORDED_VALUES", 15)   # (2 steps + 1) x (4 variables + time) = 15
    Recorder().prepare(StandIn())
    monkeypatch.setattr(observer, "MAX_RECORDED_VALUES", 14)
    with pytest.raises(OrchestratorError) as refused:
        Recorder().prepare(StandIn())
    assert str(refused.value) == ("recording 4 variables over 2 steps would keep 15 values in memory (at most 14); "
                                  "record fewer variables, or run a shorter or coarser experiment")


@pytest.mark.parametrize("error", [None, RuntimeError("stopped")])
def test_rows_written_as_the_run_goes_are_in_the_file_once_each(tmp_path, monkeypatch, error):
    # every point is due to be written at once: the file is written at every step, and again at the end
    monkeypatch.setattr(observer.ResultFile, "due", lambda self: True)
    recorder = run(Recorder(["A.n", "A.s"], tmp_path / "r.csv"), StandIn(), error=error)
    assert recorder.written.read_text() == '"time","A.n","A.s"\n0.0,3,"first"\n0.5,0,"a ""quoted"", text"\n1.0,7,""\n'


def test_a_recorder_without_a_file_writes_none():
    recorder = run(Recorder(["A.x"]), StandIn())
    assert recorder.file is None and recorder.written is None and recorder.result["A.x"].tolist() == [2.0, 3.0, -2.0]
