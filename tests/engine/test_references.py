"""How `orchestrator check` holds a simulation to a reference result (:mod:`orchestrator.crosscheck`,
:mod:`orchestrator.compliance.references`), without an FMU: the cross-check band and the relative tolerance
on hand-made signals; the comparison of every kind of column, sample by sample; the reference experiment
run on a scripted slave that records what it is given (inputs interpolated or held at each communication
point, the step from the options, the default experiment or the reference's times, a request to terminate);
and the warning when two runs differ."""
import math
import zipfile
from types import SimpleNamespace

import numpy as np
import pytest

from orchestrator.compliance.references import (REFERENCE_RULES, compare, compare_with_reference, find_reference,
                                                simulate_reference)
from orchestrator.compliance.slaves import Terminated
from orchestrator.crosscheck import band_problem
from orchestrator.results import write_csv, write_options

RAMP = np.linspace(0.0, 10.0, 101)   # range 10: the band is +-1


# -- the cross-check band and the relative tolerance ----------------------------------------------------------

@pytest.mark.parametrize("off, problem", [
    (10, None),                                                   # 10 of 101 samples outside: 9.9 %, allowed
    (11, "10.9 % of samples outside the band of +-1 around the reference (at most 10 % allowed)"),
])
def test_at_most_a_tenth_of_the_samples_may_leave_the_band(off, problem):
    values = RAMP.copy()
    values[:off] += 1.0 + 1e-9
    assert band_problem(values, RAMP) == problem


def test_a_tenth_exactly_outside_the_band_passes():
    steps = np.arange(20.0)
    assert band_problem(steps + np.where(steps < 2, 10.0, 0.0), steps) is None   # 2 of 20 samples


def test_a_sample_on_the_bands_edge_is_inside_and_nan_is_outside():
    steps = np.arange(21.0)   # range 20: the band is +-2, and every sample on its edge exactly
    values = steps + 2.0
    assert band_problem(values, steps) is None
    values[:3] = np.nan
    assert band_problem(values, steps) == "14.3 % of samples outside the band of +-2 around the reference " \
                                          "(at most 10 % allowed)"


@pytest.mark.parametrize("level, inside, outside, width", [(4.0, 0.39, 0.41, "0.4"), (-4.0, -0.39, 0.41, "0.4"),
                                                          (0.0, 0.9e-13, 1.1e-13, "1e-13")])
def test_a_constant_reference_has_a_band_of_a_tenth_of_its_value(level, inside, outside, width):
    reference = np.full(10, level)
    assert band_problem(reference + inside, reference) is None
    assert band_problem(reference + outside, reference) == \
        f"100.0 % of samples outside the band of +-{width} around the reference (at most 10 % allowed)"


def test_with_a_tolerance_every_sample_counts_relative_to_one_plus_the_reference():
    reference = np.array([0.0, 1.0, 100.0, 3.0])
    assert band_problem(reference + np.array([0.9e-6, 1.9e-6, 100.9e-6, 0.0]), reference, 1e-6) is None
    values = reference + np.array([1.1e-6, 0.0, 0.5, 0.0])
    values[3] = np.nan
    assert band_problem(values, reference, 1e-6) == \
        "3 of 4 samples differ by more than 1e-06 (relative), the most by 0.5"
    assert band_problem(np.array([np.nan]), np.array([np.nan]), 1e-6) is None   # NaN where the reference has NaN
    assert band_problem(np.array([0.5]), np.array([0.0]), 0.5) is None   # at the tolerance exactly: within it
    assert band_problem(np.array([0.5, 100.1]), np.array([0.0, 100.0]), 1e-6).endswith("the most by 0.5")


def test_a_reference_of_a_small_range_has_a_band_of_a_tenth_of_the_range():
    small = np.linspace(0.0, 0.5, 11)   # range 0.5: +-0.05, not a tenth of the first value
    assert band_problem(small + 0.04, small) is None
    assert band_problem(small + 0.06, small).startswith("100.0 % of samples outside the band of +-0.05 ")


# -- a result against a reference, column by column ------------------------------------------------------------

def reference_of(columns: dict, times=None) -> np.ndarray:
    times = np.arange(5) * 0.5 if times is None else np.asarray(times)
    kinds = {float: "f8", bool: "?", str: "O"}
    array = np.zeros(len(times), dtype=[("time", "f8")] + [(n, kinds[type(v[0])]) for n, v in columns.items()])
    array["time"] = times
    for name, values in columns.items():
        array[name] = values
    return array


TYPES = {"x": "Real", "n": "Integer", "on": "Boolean", "label": "String", "v": "Real", "k": "Integer"}


def test_a_result_equal_to_its_reference_has_no_finding():
    reference = reference_of({"x": [0.0, 1.0, 2.0, 3.0, 4.0], "n": [0.0, 1, 2, 3, 4], "on": [False] * 5,
                              "label": ["a"] * 5})
    result = {"time": [0.0, 0.5, 1.0, 1.5, 2.0], "x": [0.0, 1.0, 2.0, 3.0, 4.0], "n": [0, 1, 2, 3, 4],
              "on": [False] * 5, "label": ["a"] * 5}
    assert compare(result, reference, TYPES, None, "against M_ref.csv") == []


def test_discrete_values_are_held_from_the_last_sample_at_or_before_each_reference_time():
    # the result sampled at 0.25 s; the reference at 0.5 s reads the samples at 0.5, 1.0, ... exactly
    result = {"time": list(np.arange(9) * 0.25), "n": [0, 9, 1, 9, 2, 9, 3, 9, 4]}
    assert compare(result, reference_of({"n": [0.0, 1, 2, 3, 4]}), TYPES, None, "w") == []
    late = reference_of({"n": [0.0, 1, 2, 3, 4]}, times=[0.1, 0.6, 1.1, 1.6, 2.0])   # between samples: the one before
    assert compare(result, late, TYPES, None, "w") == []   # not the next sample's 9, nor a value in between


@pytest.mark.parametrize("name, reference_values, result_values, message", [
    ("on", [False, False, True, True, True], [False, True, True, True, False],
     "w: 'on' (Boolean) differs at 2 of 5 samples, first at t = 0.5 s: True instead of False"),
    ("label", ["a", "a", "b", "b", "b"], ["a", "a", "b", "c", "c"],
     "w: 'label' (String) differs at 2 of 5 samples, first at t = 1.5 s: 'c' instead of 'b'"),
    ("n", [0.0, 1, 2, 3, 4], [0, 1, 2, 3, 5],
     "w: 'n' (Integer) differs at 1 of 5 samples, first at t = 2 s: 5 instead of 4"),
    ("n", [0.0, 1, 2, 3, 4.5], [0, 1, 2, 3, 4],   # a reference's numbers are floats: shown as Python's
     "w: 'n' (Integer) differs at 1 of 5 samples, first at t = 2 s: 4 instead of 4.5"),
    ("on", [0.0, 0.0, 1.0, 1.0, 1.0], [False, True, True, True, False],   # Booleans written as 0 and 1
     "w: 'on' (Boolean) differs at 2 of 5 samples, first at t = 0.5 s: True instead of False"),
    ("on", [False, False, True, True, True], [0, 1, 1, 1, 0],   # a result's Booleans as numbers
     "w: 'on' (Boolean) differs at 2 of 5 samples, first at t = 0.5 s: True instead of False"),
])
def test_a_discrete_column_is_compared_exactly(name, reference_values, result_values, message):
    result = {"time": [0.0, 0.5, 1.0, 1.5, 2.0], name: result_values}
    findings = compare(result, reference_of({name: reference_values}), TYPES, None, "w")
    assert [(f.severity, f.message, f.section) for f in findings] == [("error", message, REFERENCE_RULES)]


def test_a_real_column_is_interpolated_at_the_reference_times_and_held_to_the_band():
    result = {"time": [0.0, 2.0], "x": [0.0, 4.0]}   # a straight line through the reference's samples
    assert compare(result, reference_of({"x": [0.0, 1.0, 2.0, 3.0, 4.0]}), TYPES, None, "w") == []
    findings = compare(result, reference_of({"x": [0.0, 1.0, 2.0, 3.0, 5.0]}), TYPES, 1e-9, "w")
    assert [f.message for f in findings] == [
        "w: 'x': 1 of 5 samples differ by more than 1e-09 (relative), the most by 1"]


@pytest.mark.parametrize("times, shown", [([0.0, 0.5, 1.0, 1.5], "[0, 1.5]"), ([0.5, 1.0, 1.5, 2.0], "[0.5, 2]")])
def test_a_result_that_does_not_cover_the_reference_is_an_error(times, shown):
    result = {"time": times, "x": [0.0] * 4}
    findings = compare(result, reference_of({"x": [0.0] * 5}), TYPES, None, "w")
    assert (f"w: the result covers {shown} s, the reference [0, 2] s") in [f.message for f in findings]


def test_a_column_the_fmu_lacks_is_a_warning_and_one_not_recorded_a_note():
    findings = compare({"time": [0.0, 2.0]}, reference_of({"ghost": [0.0] * 5, "x": [0.0] * 5}), TYPES, None, "w")
    assert [(f.severity, f.message) for f in findings] == [
        ("warning", "w: the reference has 'ghost', which the FMU does not have: not compared"),
        ("info", "w: 'x' (Real) is not compared: it is not recorded")]
    assert [f.section for f in findings] == [REFERENCE_RULES, ""]


def test_an_array_is_compared_element_by_element():
    reference = reference_of({"v": ["0 10", "1 11", "2 12", "3 13", "4 14"]})
    values = [[0.0, 10.0], [1.0, 11.0], [2.0, 12.0], [3.0, 13.0], [4.0, 99.0]]
    findings = compare({"time": [0.0, 0.5, 1.0, 1.5, 2.0], "v": values}, reference, TYPES, 1e-9, "w")
    assert [f.message for f in findings] == [
        "w: 'v[2]': 1 of 5 samples differ by more than 1e-09 (relative), the most by 85"]
    shorter = reference_of({"v": ["0"] * 5})
    assert [f.message for f in compare({"time": [0.0, 2.0], "v": [[0.0, 1.0]] * 2}, shorter, TYPES, None, "w")] == [
        "w: 'v' has 2 elements, the reference 1"]
    words = reference_of({"v": ["a b"] * 5})
    assert [f.message for f in compare({"time": [0.0, 2.0], "v": [[0.0, 1.0]] * 2}, words, TYPES, None, "w")] == [
        "w: 'v': the reference's cells are not space-separated numbers"]
    counts = reference_of({"k": ["0 1"] * 5})
    assert [f.message for f in compare({"time": [0.0, 2.0], "k": [[0, 1], [0, 2]]}, counts, TYPES, None, "w")] == [
        "w: 'k[2]': differs at 1 of 5 samples"]   # the last sample, at 2 s, holds the second row


# -- the reference experiment, on a scripted slave --------------------------------------------------------------

class ScriptedSlave:
    """y = 2 u and m = k held, stepped from ``start_time`` by ``step``; records what it is given and when;
    asks to terminate after ``stop_at`` steps."""

    def __init__(self, md, stop_at=None, offset=0.0):
        self.md, self.stop_at, self.offset = md, stop_at, offset
        self.start_time, self.step, self.k = 0.0, None, 0
        self.given, self.steps, self.calls, self.values = [], [], [], {"u": 0.0, "k": 0}

    def instantiate(self):
        self.calls.append("instantiate")

    def initialize(self):
        self.calls.append("initialize")

    def time(self, k):
        return self.start_time + k * self.step

    def set_values(self, values):
        self.given.append((self.calls[-1] if not self.steps else self.steps[-1][0] + self.steps[-1][1], dict(values)))
        self.values.update(values)

    def read(self, names):
        outputs = {"y": 2.0 * self.values["u"] + (self.offset * len(self.steps) if self.steps else 0.0),
                   "m": self.values["k"]}
        return {n: outputs[n] for n in names}

    def do_step(self, t, h):
        self.steps.append((t, h))
        if self.stop_at is not None and len(self.steps) == self.stop_at:
            raise Terminated(t + h / 2)

    def terminate(self):
        self.calls.append("terminate")

    def free(self):
        self.calls.append("free")


def description(step=None):
    return SimpleNamespace(modelVariables=[SimpleNamespace(name=n, type=t, causality=c) for n, t, c in
                                           (("u", "Real", "input"), ("k", "Integer", "input"), ("y", "Real", "output"),
                                            ("m", "Integer", "output"))],
                           defaultExperiment=None if step is None else SimpleNamespace(stepSize=step))


INPUTS = np.zeros(2, dtype=[("time", "f8"), ("u", "f8"), ("k", "f8"), ("other", "f8")])
INPUTS["time"], INPUTS["u"], INPUTS["k"], INPUTS["other"] = [0.0, 1.0], [0.0, 1.0], [1.0, 3.0], [5.0, 5.0]


def test_inputs_are_interpolated_if_real_held_if_not_and_set_before_each_step():
    slave = ScriptedSlave(description())
    result = simulate_reference(slave, ["y", "m"], 0.0, 1.0, 0.25, INPUTS)
    assert slave.steps == [(0.0, 0.25), (0.25, 0.25), (0.5, 0.25), (0.75, 0.25)]
    # before initialization, then at each communication point; a column the FMU lacks is not set
    assert slave.given == [("instantiate", {"u": 0.0, "k": 1.0}), ("initialize", {"u": 0.0, "k": 1.0}),
                           (0.25, {"u": 0.25, "k": 1.0}),
                           (0.5, {"u": 0.5, "k": 1.0}), (0.75, {"u": 0.75, "k": 1.0})]
    assert result == {"time": [0.0, 0.25, 0.5, 0.75, 1.0], "y": [0.0, 0.0, 0.5, 1.0, 1.5], "m": [1.0] * 5}
    assert slave.calls == ["instantiate", "initialize", "terminate", "free"]


def test_a_request_to_terminate_ends_the_run_at_the_time_reached():
    slave = ScriptedSlave(description(), stop_at=2)
    result = simulate_reference(slave, ["y"], 0.0, 1.0, 0.25, None)
    assert result == {"time": [0.0, 0.25, 0.375], "y": [0.0, 0.0, 0.0]} and slave.calls[-2:] == ["terminate", "free"]


@pytest.mark.parametrize("options, default_step, times, steps", [
    ({"StepSize": 0.5}, 0.1, [0.0, 1.0, 2.0], 4),          # the options' step first
    ({}, 0.25, [0.0, 1.0, 2.0], 8),                       # then the default experiment's
    ({}, None, [0.0, 1.0, 2.0], 2),                       # then the reference's own
    ({"StartTime": 1.0, "StopTime": 1.5, "StepSize": 0.25}, None, [0.0, 1.0, 2.0], 2),
])
def test_the_reference_experiment_is_the_options_then_the_default_then_the_references(
        tmp_path, options, default_step, times, steps):
    reference = reference_of({"y": [0.0] * len(times)}, times=times)
    paths = {"result": str(write_csv(tmp_path / "M_ref.csv", reference)), "tolerance": None}
    if options:
        paths["options"] = str(write_options(tmp_path / "M_ref.opt", options.get("StartTime", 0.0),
                                             options.get("StopTime", 2.0), options["StepSize"]))
    made = []

    def new_slave():
        made.append(ScriptedSlave(description(default_step)))
        return made[-1]

    findings = compare_with_reference(tmp_path / "M.fmu", description(default_step), paths, str(tmp_path), new_slave)
    assert len(made) == 2 and [len(s.steps) for s in made] == [steps, steps]
    start = options.get("StartTime", 0.0)
    assert made[0].steps[0][0] == start
    assert all(f.severity == "error" and "covers" in f.message for f in findings) and (bool(findings) == (start > 0))


def test_two_runs_that_differ_are_a_warning(tmp_path):
    reference = reference_of({"y": [0.0, 0.0, 0.0]}, times=[0.0, 1.0, 2.0])
    paths = {"result": str(write_csv(tmp_path / "M_ref.csv", reference)), "tolerance": None}
    offsets = iter([0.0, 1e-12])
    findings = compare_with_reference(tmp_path / "M.fmu", description(1.0), paths, str(tmp_path),
                                      lambda: ScriptedSlave(description(1.0), offset=next(offsets)))
    assert [(f.severity, f.message) for f in findings] == [
        ("warning", "two simulations of the reference experiment differ: the FMU is not deterministic")]


def test_a_reference_that_cannot_be_read_or_is_empty_is_one_error(tmp_path):
    (tmp_path / "M_ref.csv").write_text('"time","y"\n0.0\n')
    (tmp_path / "E_ref.csv").write_text('"time","y"\n')
    for name, message in [("M_ref.csv", f"the reference cannot be read: {tmp_path / 'M_ref.csv'}, line 2: 1 values "
                                        f"for 2 columns"),
                          ("E_ref.csv", "against E_ref.csv: the reference has no rows")]:
        findings = compare_with_reference(tmp_path / "M.fmu", description(), {"result": str(tmp_path / name)},
                                          str(tmp_path), lambda: pytest.fail("nothing to simulate"))
        assert len(findings) == 1 and findings[0].severity == "error" and findings[0].message.startswith(message)
        assert findings[0].section == REFERENCE_RULES


# -- where a reference is found ---------------------------------------------------------------------------------

MD = SimpleNamespace(modelName="Model", coSimulation=SimpleNamespace(modelIdentifier="model_id"))


def archive(path, members=()):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        for member in members:
            z.writestr(member, "time\n")
    return path


def test_a_cross_check_reference_given_as_a_file_brings_its_inputs_and_options(tmp_path):
    for name in ("Anything_ref.csv", "Anything_in.csv", "Anything_ref.opt"):
        (tmp_path / name).write_text("")
    assert find_reference(archive(tmp_path / "M.fmu"), MD, tmp_path / "Anything_ref.csv", 1e-6) == {
        "result": str(tmp_path / "Anything_ref.csv"), "inputs": str(tmp_path / "Anything_in.csv"),
        "options": str(tmp_path / "Anything_ref.opt"), "kind": "ref", "tolerance": 1e-6}


def test_another_file_given_is_an_output_reference_without_companions(tmp_path):
    for name in ("result.csv", "result_in.csv", "Anything_in.csv"):
        (tmp_path / name).write_text("")
    assert find_reference(archive(tmp_path / "M.fmu"), MD, tmp_path / "result.csv") == {
        "result": str(tmp_path / "result.csv"), "kind": "out", "tolerance": None}


@pytest.mark.parametrize("present, found", [
    (["model_id_out.csv", "Model_out.csv", "model_id_ref.csv", "Model_ref.csv"], "Model_ref.csv"),
    (["model_id_out.csv", "Model_out.csv", "model_id_ref.csv"], "model_id_ref.csv"),
    (["model_id_out.csv", "Model_out.csv"], "Model_out.csv"),
    (["model_id_out.csv"], "model_id_out.csv"),
])
def test_the_names_are_tried_cross_check_first_model_name_first(tmp_path, present, found):
    fmu = archive(tmp_path / "M.fmu")
    for name in present:
        (tmp_path / name).write_text("")
    (tmp_path / "Model_in.csv").write_text("")   # inputs belong to a cross-check reference alone
    reference = find_reference(fmu, MD, None, 0.5)
    kind = "ref" if found.endswith("_ref.csv") else "out"
    assert reference == {"result": str(tmp_path / found), "kind": kind, "tolerance": 0.5,
                         **({"inputs": str(tmp_path / "Model_in.csv")} if found == "Model_ref.csv" else {})}


def test_a_folder_given_is_searched_before_the_fmus_own_and_the_archive(tmp_path):
    given, beside = tmp_path / "given", tmp_path / "beside"
    given.mkdir(), beside.mkdir()
    fmu = archive(beside / "M.fmu", ["extra/refs/Model_ref.csv"])
    (beside / "Model_out.csv").write_text("")
    assert find_reference(fmu, MD)["result"] == str(beside / "Model_out.csv")   # beside the FMU before inside it
    (given / "model_id_out.csv").write_text("")
    assert find_reference(fmu, MD, given)["result"] == str(given / "model_id_out.csv")
    assert find_reference(fmu, MD, tmp_path / "empty") == {"result": str(beside / "Model_out.csv"), "kind": "out",
                                                            "tolerance": None}


def test_inside_the_archive_a_reference_is_found_by_its_file_name_in_any_folder(tmp_path):
    fmu = archive(tmp_path / "M.fmu", ["documentation/Model_out.csv", "extra/x/y/model_id_ref.csv",
                                       "extra/other/model_id_ref.csv", "extra/Model_out.csv.bak"])
    assert find_reference(fmu, MD, None, 1e-3) == {"member": "extra/x/y/model_id_ref.csv", "kind": "ref",
                                                  "tolerance": 1e-3}
    assert find_reference(archive(tmp_path / "N.fmu", ["Model_out.csv"]), MD) == {
        "member": "Model_out.csv", "kind": "out", "tolerance": None}   # at the archive's root too
    assert find_reference(archive(tmp_path / "O.fmu", ["extra/Model_out.csv.bak", "extra/ModelXout.csv"]), MD) is None


def test_without_co_simulation_the_model_name_alone_is_tried(tmp_path):
    (tmp_path / "Model_out.csv").write_text("")
    md = SimpleNamespace(modelName="Model", coSimulation=None)
    assert find_reference(archive(tmp_path / "M.fmu"), md)["result"] == str(tmp_path / "Model_out.csv")


def test_a_reference_inside_the_archive_is_read_from_where_it_is_unpacked(tmp_path):
    unpacked = tmp_path / "unzipped"
    (unpacked / "extra").mkdir(parents=True)
    write_csv(unpacked / "extra" / "Model_out.csv", reference_of({"y": [0.0, 0.0, 0.0]}, times=[0.0, 1.0, 2.0]))
    findings = compare_with_reference(tmp_path / "M.fmu", description(1.0),
                                      {"member": "extra/Model_out.csv", "kind": "out", "tolerance": 1e-9},
                                      str(unpacked), lambda: ScriptedSlave(description(1.0), offset=1.0))
    # the offset makes y 1, 2 after the steps: the tolerance given is the one held to, and the message names the member
    assert [(f.severity, f.message, f.section) for f in findings if f.severity == "error"] == [
        ("error", "against extra/Model_out.csv: 'y': 2 of 3 samples differ by more than 1e-09 (relative), the most "
                  "by 2",
         REFERENCE_RULES)]


# -- what each finding cites, and one column's finding never hiding the next's ----------------------------------

def test_every_finding_of_a_comparison_cites_the_cross_check_rules():
    reference = reference_of({"x": [0.0, 1.0, 2.0, 3.0, 4.0], "v": ["0 1"] * 5, "w": ["a"] * 5, "u": ["0"] * 5})
    result = {"time": [0.0, 0.5, 1.0], "x": [9.0, 9.0, 9.0], "v": [[0.0, 5.0]] * 3, "w": [[0.0]] * 3,
              "u": [[0.0, 1.0]] * 3}
    findings = compare(result, reference, {**TYPES, "w": "Real", "u": "Real"}, None, "w")
    assert [f.message.split(":")[1].strip() for f in findings] == [
        "the result covers [0, 1] s, the reference [0, 2] s", "'x'", "'v[2]'", "'w'",
        "'u' has 2 elements, the reference 1"]
    assert {f.section for f in findings} == {REFERENCE_RULES}


@pytest.mark.parametrize("first", [
    {"ghost": [0.0] * 5},                       # a column the FMU lacks
    {"on": [False] * 5},                        # a column not recorded
    {"x": [0.0, 1.0, 2.0, 3.0, 4.0]},           # a real column that passes
    {"v": ["0 0"] * 5},                         # an array that passes
    {"label": ["a"] * 5},                       # a discrete column that passes
])
def test_the_columns_after_one_are_still_compared(first):
    reference = reference_of({**first, "n": [0.0, 1, 2, 3, 4]})
    result = {"time": [0.0, 0.5, 1.0, 1.5, 2.0], "x": [0.0, 1.0, 2.0, 3.0, 4.0], "v": [[0.0, 0.0]] * 5,
              "label": ["a"] * 5, "n": [0, 1, 2, 3, 5]}
    errors = [f.message for f in compare(result, reference, TYPES, None, "w") if f.severity == "error"]
    assert errors == ["w: 'n' (Integer) differs at 1 of 5 samples, first at t = 2 s: 5 instead of 4"]


def test_a_failing_column_before_an_array_keeps_its_finding():
    reference = reference_of({"n": [0.0, 1, 2, 3, 4], "v": ["0 0"] * 5})
    result = {"time": [0.0, 0.5, 1.0, 1.5, 2.0], "n": [0, 1, 2, 3, 5], "v": [[0.0, 0.0]] * 5}
    assert [f.message.split(":")[1].strip() for f in compare(result, reference, TYPES, None, "w")] == [
        "'n' (Integer) differs at 1 of 5 samples, first at t = 2 s"]


def test_a_binary_column_is_compared_as_text():
    reference = reference_of({"blob": ["0a0b", "0a0b", "ff"]}, times=[0.0, 1.0, 2.0])
    result = {"time": [0.0, 1.0, 2.0], "blob": ["0a0b", "0a0b", "fe"]}
    assert [f.message for f in compare(result, reference, {"blob": "Binary"}, None, "w")] == [
        "w: 'blob' (Binary) differs at 1 of 3 samples, first at t = 2 s: 'fe' instead of 'ff'"]


def test_a_reference_time_before_the_results_first_reads_its_first_sample():
    reference = reference_of({"n": [7.0, 7.0, 8.0]}, times=[0.0, 1.0, 2.0])
    result = {"time": [0.5, 1.0, 2.0], "n": [7, 7, 8]}
    assert [f.message for f in compare(result, reference, TYPES, None, "w")] == [
        "w: the result covers [0.5, 2] s, the reference [0, 2] s"]


@pytest.mark.parametrize("late, held", [(5e-9, 3), (2e-8, 2)])
def test_a_sample_within_a_billionth_of_the_time_scale_counts_as_at_the_reference_time(late, held):
    # times up to 10 s: a sample 5 ns after a reference time is the one at it, one 20 ns after is not yet
    result = {"time": [0.0, 2.5, 5.0 + late, 10.0], "n": [1, 2, 3, 4]}
    reference = reference_of({"n": [1.0, 2.0, 3.0, 4.0]}, times=[0.0, 2.5, 5.0, 10.0])
    findings = compare(result, reference, TYPES, None, "w")
    assert findings == [] if held == 3 else \
        [f.message for f in findings] == [
            "w: 'n' (Integer) differs at 1 of 4 samples, first at t = 5 s: 2 instead of 3"]
    short = {"time": [0.0, 0.5, 1.0 + 1.5e-9], "n": [1, 2, 3]}   # times up to 1 s: within 1 ns, not 1.5 ns
    assert compare(short, reference_of({"n": [1.0, 2.0, 3.0]}, times=[0.0, 0.5, 1.0]), TYPES, None, "w")[0].message \
        .endswith("first at t = 1 s: 2 instead of 3")


@pytest.mark.parametrize("end, short_by, covered", [(10.0, 5e-9, True), (10.0, 9.5e-9, True), (10.0, 2e-8, False),
                                                     (1.0, 0.9e-9, True), (1.0, 1.5e-9, False)])
def test_a_result_ending_within_a_billionth_of_the_references_end_covers_it(end, short_by, covered):
    # of the reference's end, at least of 1 s
    reference = reference_of({"x": [0.0, 0.0, 0.0]}, times=[0.0, end / 2, end])
    findings = compare({"time": [0.0, end - short_by], "x": [0.0, 0.0]}, reference, TYPES, None, "w")
    assert (findings == []) == covered


# -- the reference experiment's corner cases ----------------------------------------------------------------------

def test_the_cross_check_inputs_are_fed_to_the_runs(tmp_path):
    reference = reference_of({"y": [0.0, 0.0, 0.5, 1.0, 1.5]}, times=[0.0, 0.25, 0.5, 0.75, 1.0])
    paths = {"result": str(write_csv(tmp_path / "M_ref.csv", reference)),
             "inputs": str(write_csv(tmp_path / "M_in.csv", INPUTS)), "tolerance": 1e-12}
    made = []

    def new_slave():
        made.append(ScriptedSlave(description(0.25)))
        return made[-1]

    # its column "other" names no input: said, and not fed
    assert [(f.severity, f.message, f.section) for f in compare_with_reference(
        tmp_path / "M.fmu", description(0.25), paths, str(tmp_path), new_slave)] == [
        ("warning", "against M_ref.csv: the inputs' column(s) 'other' name no input of the FMU: not fed", REFERENCE_RULES)]
    assert made[0].given[-1] == (0.75, {"u": 0.75, "k": 1.0})


def compared_with_inputs(tmp_path, inputs: str, md=None):
    """The findings of comparing a scripted FMU of ``md`` (the default description's) with a reference of two rows,
    fed the ``_in.csv`` text ``inputs``; and the scripted slaves made."""
    md = md or description(1.0)
    (tmp_path / "M_in.csv").write_text(inputs)
    paths = {"result": str(write_csv(tmp_path / "M_ref.csv", reference_of({"y": [0.0, 0.0]}, times=[0.0, 1.0]))),
             "inputs": str(tmp_path / "M_in.csv")}
    made = []
    findings = compare_with_reference(tmp_path / "M.fmu", md, paths, str(tmp_path),
                                      lambda: made.append(ScriptedSlave(md)) or made[-1])
    return findings, made


@pytest.mark.parametrize("column, text, message", [
    ("u", "abc", "input column 'u': 'abc' at t = 1 s is not a number"),
    ("k", "tru", "input column 'k': 'tru' at t = 1 s is not a number"),   # a Boolean's text, mistyped
])
def test_inputs_that_are_no_numbers_are_the_references_fault_not_a_failed_simulation(tmp_path, column, text, message):
    findings, made = compared_with_inputs(tmp_path, f'"time","{column}"\n0,true\n1,{text}\n')
    assert [(f.severity, f.message, f.section) for f in findings] == [
        ("error", f"the reference cannot be read: M_in.csv: {message}", REFERENCE_RULES)]
    assert made == []   # nothing run


def test_a_64_bit_integer_input_the_table_cannot_hold_exactly_is_the_references_fault(tmp_path):
    # after a column that names no input (said only when the inputs can be read)
    md = description(1.0)
    md.modelVariables.append(SimpleNamespace(name="big", type="Int64", causality="input"))
    findings, made = compared_with_inputs(tmp_path, '"time","other","big"\n0,1,9007199254740993\n1,1,1\n', md)
    assert [(f.severity, f.message) for f in findings] == [
        ("error", "the reference cannot be read: M_in.csv: input column 'big': 9007199254740992 at t = 0 s is 2^53 or "
                  "more in magnitude, which a table's numbers (read as doubles) do not hold exactly")]
    assert made == []


def test_a_real_input_of_2_53_or_more_is_fed_by_the_checks_as_it_is(tmp_path):
    findings, made = compared_with_inputs(tmp_path, '"time","u"\n0,1e20\n1,1e20\n')
    assert not any("2^53" in f.message for f in findings) and made[0].given[0][1]["u"] == 1e20


def test_a_string_inputs_text_is_fed_as_it_is(tmp_path):
    md = description(1.0)
    md.modelVariables.append(SimpleNamespace(name="label", type="String", causality="input"))
    findings, made = compared_with_inputs(tmp_path, '"time","label"\n0,abc\n1,def\n', md)
    assert findings == []
    assert [given["label"] for _, given in made[0].given] == ["abc", "abc"]   # held from t = 0 to the step


def test_a_reference_of_one_row_compares_the_start_values(tmp_path):
    reference = reference_of({"y": [0.0]}, times=[0.0])
    made = []
    findings = compare_with_reference(tmp_path / "M.fmu", description(), {
        "result": str(write_csv(tmp_path / "M_ref.csv", reference))}, str(tmp_path),
        lambda: made.append(ScriptedSlave(description())) or made[-1])
    assert findings == [] and [s.steps for s in made] == [[], []]


def test_two_runs_that_both_give_nan_do_not_differ(tmp_path):
    reference = reference_of({"y": [0.0, 0.0]}, times=[0.0, 1.0])
    paths = {"result": str(write_csv(tmp_path / "M_ref.csv", reference)), "tolerance": None}
    findings = compare_with_reference(tmp_path / "M.fmu", description(1.0), paths, str(tmp_path),
                                      lambda: ScriptedSlave(description(1.0), offset=math.nan))
    assert not any("not deterministic" in f.message for f in findings)
    offsets = iter([math.nan, 1.0])   # NaN in one run, a number in the other: they differ
    findings = compare_with_reference(tmp_path / "M.fmu", description(1.0), paths, str(tmp_path),
                                      lambda: ScriptedSlave(description(1.0), offset=next(offsets)))
    assert any("not deterministic" in f.message for f in findings)


def test_a_failed_run_of_the_reference_experiment_is_one_error(tmp_path):
    class Failing(ScriptedSlave):
        def do_step(self, t, h):
            raise RuntimeError("fmi2DoStep failed")
    reference = reference_of({"y": [0.0, 0.0]}, times=[0.0, 1.0])
    findings = compare_with_reference(tmp_path / "M.fmu", description(1.0), {
        "result": str(write_csv(tmp_path / "M_ref.csv", reference))}, str(tmp_path), lambda: Failing(description(1.0)))
    assert [(f.severity, f.message, f.section) for f in findings] == [
        ("error", "against M_ref.csv: the simulation of the reference experiment failed (fmi2DoStep failed)",
         REFERENCE_RULES)]
