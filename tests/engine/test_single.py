"""One FMU simulated alone with fmpy (:func:`orchestrator.single.simulate_single`, the ``simulate`` command), in
this process, on native FMI 2.0 FMUs made here: the times, start values and inputs given, the outputs recorded in
the order asked, the CSV written as the run goes, and what ends a run early or refuses it."""
import dataclasses

import fmpy.simulation
import numpy as np
import pytest

from cfmu import CModel, Var, build, with_description
from fmu_factory import NONE_LATER_SLAVE, UNDECIDED_LATER_SLAVE, build_plain_fmu
from orchestrator import OrchestratorError, RunFailed
from orchestrator.results import read_csv
from orchestrator.single import SingleRun, _call_of, _print_but_missing_inputs, simulate_single

# y = k t + u; n counts the steps; on = y > 1; label says so
RAMP = CModel("Ramp", [Var("u", causality="input", start=0.0), Var("k", causality="parameter", start=1.0),
                       Var("y", causality="output"), Var("n", "Integer", causality="output"),
                       Var("on", "Boolean", causality="output"), Var("label", "String", causality="output")],
              outputs='V(y) = V(k) * t + V(u); V(on) = V(y) > 1.0; strcpy(V(label), V(on) ? "high" : "low");',
              step="V(n) += 1;", dependencies={"y": ["u"], "n": [], "on": ["u"], "label": ["u"]},
              stop_time=1.0, step_size=0.25)


@pytest.fixture(scope="module")
def ramp(tmp_path_factory):
    return build(RAMP, tmp_path_factory.mktemp("ramp"))


def test_the_fmus_default_experiment_and_every_output_in_its_order(ramp):
    result = simulate_single(ramp, SingleRun())
    assert result.dtype.names == ("time", "y", "n", "on", "label")
    assert list(result["time"]) == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert list(result["y"]) == pytest.approx([0.0, 0.25, 0.5, 0.75, 1.0], abs=1e-15)
    assert list(result["n"]) == [0, 1, 2, 3, 4] and list(result["on"]) == [False] * 5
    assert list(result["label"]) == ["low"] * 5


def test_times_and_start_values_given_override_the_fmus(ramp):
    result = simulate_single(ramp, SingleRun(stop_time=0.6, step=0.2, start_values={"k": "2.5"}))
    assert list(result["time"]) == pytest.approx([0.0, 0.2, 0.4, 0.6], abs=1e-15)
    assert list(result["y"]) == pytest.approx([0.0, 0.5, 1.0, 1.5], abs=1e-15)
    assert list(result["on"]) == [False, False, False, True] and result["label"][-1] == "high"


def test_the_outputs_asked_for_are_recorded_in_that_order_inputs_and_parameters_too(ramp):
    result = simulate_single(ramp, SingleRun(outputs=("label", "n", "k")))
    assert result.dtype.names == ("time", "label", "n", "k") and list(result["k"]) == [1.0] * 5


def test_inputs_are_fed_from_a_table(ramp):
    inputs = np.array([(0.0, 0.0), (1.0, 2.0)], dtype=[("time", "f8"), ("u", "f8")])   # u = 2 t
    result = simulate_single(ramp, SingleRun(inputs=inputs))
    # set at each communication point, before the step from it: y(t + h) = (t + h) + 2 t
    assert list(result["y"]) == pytest.approx([0.0, 0.25, 1.0, 1.75, 2.5], abs=1e-12)


# y = u + w
SUM = CModel("Sum", [Var("u", causality="input", start=0.0), Var("w", causality="input", start=0.5),
                     Var("y", causality="output")], outputs="V(y) = V(u) + V(w);", dependencies={"y": ["u", "w"]},
             stop_time=1.0, step_size=0.5)


@pytest.mark.parametrize("columns, left_out, y", [(("time", "u"), "w", 1.0 + 0.5), (("time", "w"), "u", 0.0 + 1.0),
                                                  (("time", "u", "w"), None, 1.0 + 1.0)])
def test_an_input_a_table_leaves_out_keeps_its_start_value_and_is_told_once(tmp_path, capsys, columns, left_out, y):
    fmu = build(SUM, tmp_path)
    inputs = np.array([(0.0,) + (1.0,) * (len(columns) - 1)], dtype=[(name, "f8") for name in columns])   # all 1
    notes = []
    result = simulate_single(fmu, SingleRun(inputs=inputs), notes=notes)
    assert list(result["y"]) == [y] * 3
    assert notes == ([] if left_out is None else [f"{fmu}: inputs without a column in the table keep their start "
                                                  f"values: {left_out}"])
    assert capsys.readouterr().out == ""   # not fmpy's line per input as well
    assert not hasattr(fmpy.simulation, "print")   # fmpy prints as before outside the run


@pytest.mark.parametrize("args, kwargs, printed", [
    (('Warning: missing input for variable "w"',), {}, ""),   # held back: simulate_single says it once
    (("Warning: something else",), {}, "Warning: something else\n"),
    (("a", 2), {"sep": "-", "end": "!\n"}, "a-2!\n"),
    ((3,), {}, "3\n"),
    ((), {}, "\n"),
])
def test_fmpys_other_lines_are_printed_as_they_were_during_a_run(capsys, args, kwargs, printed):
    _print_but_missing_inputs(*args, **kwargs)
    assert capsys.readouterr().out == printed


def test_the_csv_holds_the_rows_of_the_result(ramp, tmp_path):
    result = simulate_single(ramp, SingleRun(), tmp_path / "out" / "r.csv")
    written = read_csv(tmp_path / "out" / "r.csv")
    assert written.dtype.names == result.dtype.names
    for name in ("time", "y", "n"):
        assert list(written[name]) == pytest.approx(list(result[name]), abs=0)
    assert list(written["label"]) == list(result["label"]) and not (tmp_path / "out" / "r.partial.csv").exists()


@pytest.mark.parametrize("run, message", [
    (SingleRun(start_values={"nope": "1"}), "{fmu}: no variable 'nope'"),
    (SingleRun(start_values={"k": "fast"}), "{fmu}: 'k': 'fast' is not a valid Real"),
    (SingleRun(start_values={"y": "1"}), "{fmu}: variable 'y' "),
    (SingleRun(outputs=("nope",)), "{fmu}: no variable 'nope' to record"),
    (SingleRun(step=0.0), "{fmu}: step 0 s: the step must be positive and finite"),
])
def test_what_cannot_be_run_is_refused_before_it_starts_naming_the_fmu(ramp, tmp_path, run, message):
    with pytest.raises(OrchestratorError) as refused:
        simulate_single(ramp, run, tmp_path / "r.csv")
    assert str(refused.value).startswith(message.format(fmu=ramp)), str(refused.value)
    assert not isinstance(refused.value, RunFailed) and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("columns, message", [
    (("time", "nope"), "{fmu}: input column 'nope': the FMU has no input of that name (its inputs: u)"),
    (("time", "k"), "{fmu}: input column 'k': the FMU has no input of that name (its inputs: u)"),   # a parameter
    (("t", "u"), "{fmu}: inputs: the first column must be 'time'"),
])
def test_a_table_of_inputs_naming_no_input_is_refused(ramp, columns, message):
    inputs = np.zeros(2, dtype=[(name, "f8") for name in columns])
    with pytest.raises(OrchestratorError) as refused:
        simulate_single(ramp, SingleRun(inputs=inputs))
    assert str(refused.value) == message.format(fmu=ramp)


# the inputs fmpy cannot set from a table's column: y = u + n, the String, the Binary and the array feed nothing
MIXED = CModel("Mixed", [Var("u", "Float64", causality="input", start=0.0), Var("n", "Int32", causality="input", start=0),
                         Var("s", "String", causality="input", start=""),
                         Var("bin", "Binary", causality="input", start="00"),
                         Var("w", "Float64", causality="input", start=0.0, dimensions=(3,)),
                         Var("y", "Float64", causality="output")],
               outputs="V(y) = V(u) + V(n);", dependencies={"y": ["u", "n"]}, stop_time=1.0, step_size=0.5,
               fmi_version=3)


@pytest.mark.parametrize("column, values, message", [
    ("u", ["1", "abc", "2"], "input column 'u': 'abc' at t = 0.5 s is not a number"),
    ("n", ["true", "1", "many"], "input column 'n': 'many' at t = 1 s is not a number"),   # a Boolean's text reads
    ("s", ["a", "b", "c"], "input column 's': a String input cannot be fed from a table of inputs (numbers and "
                           "Booleans only); give it a start value instead"),
    ("bin", ["00", "01", "ff"], "input column 'bin': a Binary input cannot be fed from a table of inputs (numbers "
                                "and Booleans only); give it a start value instead"),
    ("w", [1.0, 2.0, 3.0], "input column 'w': an array input cannot be fed from a table of inputs (one value per "
                           "column)"),
])
def test_a_column_that_fmpy_would_misread_is_refused_naming_it(tmp_path, column, values, message):
    fmu = build(MIXED, tmp_path)
    kind = "f8" if isinstance(values[0], float) else "O"
    inputs = np.array(list(zip([0.0, 0.5, 1.0], values)), dtype=[("time", "f8"), (column, kind)])
    with pytest.raises(OrchestratorError) as refused:
        simulate_single(fmu, SingleRun(inputs=inputs))
    assert str(refused.value) == f"{fmu}: {message}" and not isinstance(refused.value, RunFailed)


WIDE_INPUT = CModel("WideInput", [Var("big", "Int64", causality="input", start=0), Var("y", "Float64", causality="output")],
                    outputs="V(y) = (double)V(big);", dependencies={"y": ["big"]}, stop_time=1.0, step_size=0.5,
                    fmi_version=3)


def test_a_64_bit_integer_a_table_cannot_hold_exactly_is_refused_naming_it(tmp_path):
    # the table's numbers are doubles, and fmpy would feed 2^53 + 1 as 2^53 (2^64 - 1 to a UInt64 as 0)
    fmu = build(WIDE_INPUT, tmp_path)
    (tmp_path / "in.csv").write_text("time,big\n0,1\n0.5,9007199254740993\n")
    with pytest.raises(OrchestratorError) as refused:
        simulate_single(fmu, SingleRun(inputs=read_csv(tmp_path / "in.csv")))
    assert str(refused.value) == (f"{fmu}: input column 'big': 9007199254740992 at t = 0.5 s is 2^53 or more in "
                                  f"magnitude, which a table's numbers (read as doubles) do not hold exactly")
    (tmp_path / "in.csv").write_text("time,big\n0,1\n0.5,9007199254740991\n")   # 2^53 - 1 passes, exactly
    assert simulate_single(fmu, SingleRun(inputs=read_csv(tmp_path / "in.csv")))["y"][-1] == 9007199254740991.0


def test_a_real_input_of_2_53_or_more_is_fed_as_it_is(tmp_path):
    # a double of any size is what a Real input takes: only 64-bit integers are held to 2^53
    fmu = build(MIXED, tmp_path)
    inputs = np.array([(0.0, 1e20), (1.0, 1e20)], dtype=[("time", "f8"), ("u", "f8")])
    assert simulate_single(fmu, SingleRun(inputs=inputs))["y"][-1] == 1e20


def test_what_is_no_fmu_file_is_refused(tmp_path):
    with pytest.raises(OrchestratorError, match="no such FMU file"):
        simulate_single(tmp_path / "none.fmu", SingleRun())
    with pytest.raises(OrchestratorError, match="a folder, not an FMU file"):
        simulate_single(tmp_path, SingleRun())


@pytest.mark.parametrize("defect, message", [
    ("nan-output", "y became nan at t = 0.5 s"),
    ("do-step-error", "fmi2DoStep failed ("),
])
def test_a_run_failing_midway_keeps_what_it_recorded(tmp_path, defect, message):
    fmu = build(dataclasses.replace(RAMP, defects={defect}), tmp_path)
    with pytest.raises(RunFailed) as failed:
        simulate_single(fmu, SingleRun(), tmp_path / "r.csv")
    partial = tmp_path / "r.partial.csv"
    assert str(failed.value).startswith(f"{fmu}: {message}") and str(failed.value).endswith(
        f" (results up to then in {partial})")
    assert list(read_csv(partial)["time"])[:2] == [0.0, 0.25] and not (tmp_path / "r.csv").exists()


def test_an_fmu_that_cannot_be_instantiated_is_refused_naming_the_call(tmp_path):
    fmu = build(dataclasses.replace(RAMP, defects={"wrong-guid"}), tmp_path)
    with pytest.raises(OrchestratorError) as refused:
        simulate_single(fmu, SingleRun(), tmp_path / "r.csv")
    assert str(refused.value).startswith(f"{fmu}: fmi2Instantiate failed (") and not isinstance(refused.value, RunFailed)


def test_the_fmus_start_time_is_where_the_run_starts(ramp, tmp_path):
    late = with_description(ramp, lambda text: text.replace('startTime="0.0"', 'startTime="0.5"'), tmp_path / "Ramp.fmu")
    result = simulate_single(late, SingleRun())
    assert list(result["time"]) == [0.5, 0.75, 1.0] and list(result["n"]) == [0, 1, 2]


def test_the_step_given_is_the_step_taken_not_only_the_output_interval(ramp):
    assert list(simulate_single(ramp, SingleRun(stop_time=0.6, step=0.2))["n"]) == [0, 1, 2, 3]


FMPYS_RECORDER = fmpy.simulation.Recorder


def test_fmpys_recorder_is_its_own_again_after_a_run(ramp):
    simulate_single(ramp, SingleRun())
    assert fmpy.simulation.Recorder is FMPYS_RECORDER


# an enumeration output; three reals, the middle one an array of 2 x 2 (FMI 3.0), read in one call; bytes that are
# no UTF-8 in a string
GEARBOX = CModel("Gearbox", [Var("gear", "Enumeration", "output", declared_type="Gear"),
                             Var("note", "String", causality="output")],
                 outputs='V(gear) = t < 0.5 ? 1 : 2; strcpy(V(note), "\\xff ok");', dependencies={"gear": [], "note": []},
                 types={"Gear": {"low": 1, "high": 2}}, stop_time=1.0, step_size=0.5)
WIDE = CModel("Wide", [Var("a", "Float64", causality="output"), Var("grid", "Float64", "output", dimensions=(2, 2)),
                       Var("b", "Float64", causality="output"), Var("e", "Enumeration", "output", declared_type="Gear")],
              outputs="V(a) = 1.0; for (int i = 0; i < 4; i++) A(grid)[i] = i + t; V(b) = 2.0; V(e) = 2;",
              dependencies={"a": [], "grid": [], "b": [], "e": []}, types={"Gear": {"low": 1, "high": 2}},
              stop_time=1.0, step_size=0.5, fmi_version=3)


def test_an_enumeration_and_a_string_that_is_no_utf8(tmp_path):
    fmu = build(GEARBOX, tmp_path)
    result = simulate_single(fmu, SingleRun())
    assert result.dtype["gear"] == np.int32 and list(result["gear"]) == [1, 2, 2]
    assert list(result["note"]) == ["\ufffd ok"] * 3
    with pytest.raises(OrchestratorError, match=r"input column 'u': the FMU has no input of that name \(it has none\)$"):
        simulate_single(fmu, SingleRun(inputs=np.zeros(1, dtype=[("time", "f8"), ("u", "f8")])))


def test_values_of_one_type_read_in_one_call_land_in_their_columns_arrays_in_their_shape(tmp_path):
    fmu = build(WIDE, tmp_path)
    result = simulate_single(fmu, SingleRun())
    assert list(result["a"]) == [1.0] * 3 and list(result["b"]) == [2.0] * 3
    assert result.dtype["e"] == np.int64 and list(result["e"]) == [2] * 3   # an FMI 3.0 enumeration is 64-bit
    assert np.stack(result["grid"]).tolist() == [[[0.0, 1.0], [2.0, 3.0]], [[0.5, 1.5], [2.5, 3.5]], [[1.0, 2.0], [3.0, 4.0]]]
    # FMI 3.0's independent variable asked for: the time column, once
    assert simulate_single(fmu, SingleRun(outputs=("time", "b"))).dtype.names == ("time", "b")


def test_a_nan_from_the_start_ends_the_run_at_its_first_row(tmp_path):
    nan = CModel("Nan", [Var("y", causality="output")], outputs="V(y) = NAN;", dependencies={"y": []})
    with pytest.raises(RunFailed, match=r": y became nan at t = 0 s"):
        simulate_single(build(nan, tmp_path), SingleRun())


# RAMP in FMI 3.0's types
RAMP3 = dataclasses.replace(RAMP, name="Ramp3", fmi_version=3, variables=[
    dataclasses.replace(v, type={"Real": "Float64", "Integer": "Int32"}.get(v.type, v.type)) for v in RAMP.variables])


@pytest.mark.parametrize("model, defect, message", [
    (RAMP, "do-step-error", "fmi2DoStep failed (the step is refused)"),   # what the FMU logged
    (RAMP3, "do-step-error", "fmi3DoStep failed (the step is refused)"),   # FMI 3.0's logger has no instance name
    (RAMP, "nan-output", "y became nan at t = 0.5 s"),
])
def test_a_failure_without_a_csv_names_no_partial_file(tmp_path, model, defect, message):
    fmu = build(dataclasses.replace(model, defects={defect}), tmp_path)
    with pytest.raises(RunFailed) as failed:
        simulate_single(fmu, SingleRun())
    assert str(failed.value) == f"{fmu}: {message}"


def test_a_call_fmpy_did_not_make_is_an_fmi_call():
    assert _call_of(SystemError("no traceback")) == "an FMI call"


def test_a_first_step_refused_is_refused_input_not_a_failure_midway(tmp_path):
    # no message logged: said so
    picky = dataclasses.replace(RAMP, name="Picky", step="if (V(k) < 0) return fmi2Error; V(n) += 1;")
    fmu = build(picky, tmp_path)
    with pytest.raises(OrchestratorError) as refused:
        simulate_single(fmu, SingleRun(start_values={"k": "-1"}), tmp_path / "r.csv")
    assert str(refused.value) == f"{fmu}: fmi2DoStep failed (no message)" and not isinstance(refused.value, RunFailed)


@pytest.mark.parametrize("model, message", [(RAMP, "fmi2Instantiate failed (wrong GUID or type)"),
                                            (RAMP3, "fmi3InstantiateCoSimulation failed (wrong instantiation token)")])
def test_an_fmu_that_cannot_be_instantiated_says_what_it_logged(tmp_path, model, message):
    fmu = build(dataclasses.replace(model, defects={"wrong-guid"}), tmp_path)
    with pytest.raises(OrchestratorError) as refused:
        simulate_single(fmu, SingleRun())
    assert str(refused.value) == f"{fmu}: {message}"


@pytest.fixture(scope="module")
def python_faults(tmp_path_factory):
    folder = tmp_path_factory.mktemp("python_faults")
    first = UNDECIDED_LATER_SLAVE.replace("UndecidedLater", "UndecidedFirst").replace("self.steps >= 5", "self.steps >= 1")
    for script, source in (("none_later.py", NONE_LATER_SLAVE), ("undecided_later.py", UNDECIDED_LATER_SLAVE),
                           ("undecided_first.py", first)):
        build_plain_fmu(folder, script, source)
    return folder


@pytest.mark.parametrize("fmu, message", [
    ("NoneLater.fmu", "fmi2GetReal at t = 0.5 s failed in the FMU's Python code (TypeError: must be real number, "
                      "not NoneType)"),
    ("UndecidedLater.fmu", "fmi2DoStep at t = 0.4 s failed in the FMU's Python code (ValueError: neither true nor "
                           "false)"),
    ("UndecidedFirst.fmu", "fmi2DoStep failed in the FMU's Python code (ValueError: neither true nor false)"),
])
@pytest.mark.parametrize("with_csv", [True, False], ids=["csv", "no-csv"])
def test_a_pythonfmu_fmus_python_failure_is_named_with_its_call_and_time(python_faults, tmp_path, fmu, message,
                                                                          with_csv):
    path = python_faults / fmu
    with pytest.raises(RunFailed) as failed:
        simulate_single(path, SingleRun(stop_time=1.0, step=0.1), tmp_path / "r.csv" if with_csv else None)
    partial = f" (results up to then in {tmp_path / 'r.partial.csv'})" if with_csv else ""
    assert str(failed.value) == f"{path}: {message}{partial}"
