"""The compliance checks on native FMUs made here (tests/cfmu.py): a sound one passes with no error or
warning; each deliberately broken one is caught with the right severity and section; what the
standard leaves to the FMU (capability flags, a request to terminate) is respected; references of
every type and from every place are compared."""
import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cfmu import DEFECTS, CModel, Var, build
from orchestrator.compliance import check_fmu
from orchestrator.compliance.runtime import Context, life_cycle
from orchestrator.results import write_csv

STEP, STOP = 0.1, 1.0
UNITS = {"1/s": {"s": -1}, "m": {"m": 1}}

# x' = -k x from x = 1 exactly over each step; y = x + u; n counts the steps; low = x < 0.5; label says so
SOUND = CModel(
    "Sound",
    [Var("u", causality="input", start=0.0, unit="m"), Var("k", causality="parameter", start=2.0, unit="1/s"),
     Var("x", causality="local", initial="exact", start=1.0, unit="m"),
     Var("y", causality="output", unit="m"), Var("n", "Integer", causality="output"),
     Var("low", "Boolean", causality="output"), Var("label", "String", causality="output")],
    outputs='V(y) = V(x) + V(u); V(low) = V(x) < 0.5; strcpy(V(label), V(low) ? "low" : "high");',
    step="V(x) *= exp(-V(k) * h); V(n) += 1;",
    dependencies={"y": ["u"], "n": [], "low": [], "label": []}, units=UNITS, stop_time=STOP, step_size=STEP)


def analytic_reference() -> np.ndarray:
    """The outputs of SOUND without inputs, from x(t) = exp(-2 t), not from the FMU."""
    t = np.arange(11) * STEP
    x = np.exp(-2.0 * t)
    reference = np.zeros(len(t), dtype=[("time", "f8"), ("y", "f8"), ("n", "f8"), ("low", "?"), ("label", "O")])
    reference["time"], reference["y"], reference["n"] = t, x, np.arange(11)
    reference["low"] = x < 0.5
    reference["label"] = np.where(x < 0.5, "low", "high")
    return reference


def built(tmp_path, model=SOUND, reference=None, **kwargs):
    fmu = build(model, tmp_path, **kwargs)
    if reference is not None:
        write_csv(tmp_path / f"{model.name}_out.csv", reference)
    return fmu


def severe(findings):
    return [(f.severity, f.message, f.section) for f in findings if f.severity != "info"]


def test_a_sound_fmu_passes_with_no_error_and_no_warning(tmp_path):
    findings = check_fmu(built(tmp_path, reference=analytic_reference()), strict=True)
    assert severe(findings) == []


@pytest.mark.parametrize("column, row, wrong", [("y", 4, 0.9), ("n", 3, 7.0), ("low", 8, False), ("label", 8, "high")])
def test_every_type_is_compared_with_the_reference(tmp_path, column, row, wrong):
    reference = analytic_reference()
    if column == "y":
        reference[column][row:] += wrong   # beyond the cross-check band for more than 10 % of the samples
    else:
        reference[column][row] = wrong
    errors = [f for f in check_fmu(built(tmp_path, reference=reference)) if f.severity == "error"]
    assert len(errors) == 1 and f"'{column}'" in errors[0].message and errors[0].section == "FMI cross-check rules"
    if column != "y":
        assert f"first at t = {row * STEP:g} s" in errors[0].message


def test_references_are_found_by_either_name_beside_inside_or_given(tmp_path):
    reference = analytic_reference()
    inside = tmp_path / "inside"
    fmu = build(SOUND, inside, extra_files={"extra/org.fmi-standard.fmi-ls-ref/Sound_out.csv": _csv(tmp_path, reference)})
    assert severe(check_fmu(fmu)) == []
    reference["n"][2] = 9
    given = tmp_path / "given"
    given.mkdir()
    write_csv(given / "Sound_ref.csv", reference)
    (given / "Sound_ref.opt").write_text("StartTime, 0.0\nStopTime, 1.0\nStepSize, 0.1\nRelTol, 1e-6\n")
    errors = [f.message for f in check_fmu(fmu, given) if f.severity == "error"]
    assert errors and all("against Sound_ref.csv: 'n' (Integer)" in e for e in errors)


def _csv(tmp_path, reference) -> str:
    write_csv(tmp_path / "scratch.csv", reference)
    return (tmp_path / "scratch.csv").read_text()


def test_inputs_of_a_cross_check_reference_are_fed(tmp_path):
    # u = 0.5 held from t = 0: y = x + 0.5
    reference = analytic_reference()
    reference["y"] += 0.5
    folder = tmp_path / "ref"
    folder.mkdir()
    write_csv(folder / "Sound_ref.csv", reference)
    (folder / "Sound_in.csv").write_text('"time","u"\n0.0,0.5\n1.0,0.5\n')
    assert severe(check_fmu(build(SOUND, tmp_path), folder, tolerance=1e-12)) == []


# -- the broken ones: (defect, model changes, strict, the finding expected) ---------------------------------

def _variant(defects=(), **changes):
    return dataclasses.replace(SOUND, defects=set(defects), **changes)


BROKEN = {
    "reset-keeps-state": ("error", "after fmi2Reset the run differs from the first", "FMI 2.0, 2.1.6"),
    "serialize-loses-state": ("error", "serialized state", "FMI 2.0, 2.1.8"),
    "no-get-boolean-status": ("error", "does not export fmi2GetBooleanStatus", "FMI 2.0, 2.1.1"),
    "no-do-step": ("error", "does not export fmi2DoStep", "FMI 2.0, 2.1.1"),
    "wrong-guid": ("error", "instantiation failed", "FMI 2.0, 2.1.5"),
    "unsafe-path": ("error", "unsafe path in the archive: '../outside.txt'", "FMI 2.0, 2.3"),
    "output-exact-without-start": ("error", "start", "FMI 2.0, 2.2.7"),
    "nan-output": ("warning", "output 'y' became nan at t = 0.5 s", ""),
    "do-step-error": ("error", "stepping failed at t = 0.5 s: fmi2DoStep failed with status 3 (error); the FMU "
                               "logged: the step is refused", "FMI 2.0, 4.2.2"),
    "crash-in-do-step": ("error", "the FMU ended the checking process (signal SIGSEGV) during: life cycle",
                         "FMI 2.0, 2.1.3"),
    "shared-state": ("error", "two instances in one process do not keep separate state", "FMI 2.0, 4.3.1"),
    "variable-step-refused": ("error", "though the FMU claims canHandleVariableCommunicationStepSize",
                              "FMI 2.0, 4.3.1"),
    "set-state-ignored": ("error", "after setting a state got earlier, the run does not continue as it did from there",
                          "FMI 2.0, 2.1.8"),
    # a call failing in a check, not where the check expects it: the check's name and the call
    "get-state-refused": ("error", "FMU state: an FMI call failed: fmi2GetFMUstate failed with status 3 (error)",
                          "FMI 2.0, 2.1.3"),
    "nondeterministic": ("warning", "a second run in a fresh instance differs from the first (the outputs first differ "
                                    "after step 1 (t = 0.1 s from the start)): the FMU is not deterministic", ""),
    "no-state-checks": ("warning", "fmi2DoStep before initialization returned OK", "FMI 2.0, 4.2.4"),
    "crash-on-wrong-state": ("warning", "doStep before initialization: the FMU crashed (signal SIGSEGV)",
                             "FMI 2.0, 4.2.4"),
}


def test_every_defect_of_the_corpus_is_tested():
    assert set(BROKEN) == set(DEFECTS)


@pytest.mark.parametrize("defect", sorted(BROKEN))
def test_a_broken_fmu_is_caught(tmp_path, defect):
    severity, text, section = BROKEN[defect]
    findings = check_fmu(built(tmp_path, _variant({defect}), analytic_reference()), strict=True)
    assert any(f.severity == severity and text in f.message and f.section == section for f in findings), \
        "\n".join(map(str, findings))


def test_a_failed_call_is_told_with_the_last_message_the_fmu_logged_in_the_same_check(tmp_path):
    description = SimpleNamespace(fmiVersion="2.0", coSimulation=None)
    context, told = Context(tmp_path / "F.fmu", description, str(tmp_path), STEP, None), []
    context.report = told.append
    context.messages.append("said in an earlier check")
    context.check_began = len(context.messages)
    context.call_failed("FMU state: an FMI call failed", RuntimeError("fmi2GetFMUstate failed"))
    context.messages.extend(["first", "last"])
    context.call_failed("FMU state: an FMI call failed", RuntimeError("fmi2GetFMUstate failed"), "state")
    assert [(f.message, f.section) for f in told] == [
        ("FMU state: an FMI call failed: fmi2GetFMUstate failed", "FMI 2.0, 2.1.3"),
        ("FMU state: an FMI call failed: fmi2GetFMUstate failed; the FMU logged: last", "FMI 2.0, 2.1.8")]


def test_a_refused_step_is_one_error_the_instance_then_freed_without_a_terminate_the_standard_forbids(tmp_path):
    # after fmi2Error only fmi2FreeInstance or fmi2Reset may follow: the C FMU refuses fmi2Terminate then, and a
    # check that called it would report that refusal as a second error of the FMU's
    findings = check_fmu(built(tmp_path, _variant({"variable-step-refused"}), analytic_reference()))
    assert [f.message.split(": fmi2")[0] for f in findings if f.severity == "error"] == [
        "a step of 0.1 s at t = 0.05 s, after steps of other sizes, failed, though the FMU claims "
        "canHandleVariableCommunicationStepSize"]


def test_what_the_fmu_logged_in_an_earlier_check_is_not_told_as_the_cause_of_a_later_failure(tmp_path):
    # the life cycle's instance ("check1") logs at its first step; the FMU state check's call fails silently
    chatty = _variant({"get-state-refused"}, name="Chatty", step=SOUND.step + '\n    if (t == 0.0 && '
                      'strcmp(m->name, "check1") == 0) say(m, fmi2Warning, "a first step");')
    failed = [f.message for f in check_fmu(built(tmp_path, chatty, analytic_reference())) if f.severity == "error"]
    assert failed[0] == "FMU state: an FMI call failed: fmi2GetFMUstate failed with status 3 (error)"


def test_an_fmu_that_crashes_on_a_wrong_call_still_gets_every_other_check(tmp_path):
    findings = check_fmu(built(tmp_path, _variant({"crash-on-wrong-state"}), analytic_reference()), strict=True)
    crashes = [f for f in findings if "crashed" in f.message]
    assert len(crashes) == 3   # each probe in its own process
    assert [f for f in findings if f.severity == "error"] == []   # the reference and state checks ran and passed
    assert not any(f.severity == "info" and "not run" in f.message for f in findings)


def test_a_run_that_depends_on_the_instances_made_before_is_seen_by_each_check_that_makes_one(tmp_path):
    findings = check_fmu(built(tmp_path, _variant({"nondeterministic"}), analytic_reference()))
    assert [(f.severity, f.message.split(" (")[0]) for f in findings if f.severity != "info"] == [
        ("warning", "a second run in a fresh instance differs from the first"),
        ("error", "after fmi2Reset the run differs from the first"),
        ("error", "two instances in one process do not keep separate state"),
        ("error", "a serialized state restored into a fresh instance does not continue as the original did"),
        ("warning", "after an instance was freed and the FMU loaded again, the run differs from the first"),
        ("warning", "two simulations of the reference experiment differ: the FMU is not deterministic")]
    assert "(the outputs first differ after step 1 (t = 0.1 s from the start))" in findings[0].message


# -- what the standard leaves to the FMU ------------------------------------------------------------

def test_a_capability_not_claimed_is_not_checked(tmp_path):
    # the defects would be found if the checks ran; the FMU does not claim what they check
    model = _variant({"shared-state", "serialize-loses-state", "variable-step-refused"},
                     capabilities={"canBeInstantiatedOnlyOncePerProcess": True, "canGetAndSetFMUstate": True,
                                   "canSerializeFMUstate": False, "canHandleVariableCommunicationStepSize": False})
    findings = check_fmu(built(tmp_path, model, analytic_reference()))
    assert severe(findings) == []
    notes = {f.message for f in findings if f.severity == "info"}
    assert "canBeInstantiatedOnlyOncePerProcess: two instances in one process are not checked" in notes
    assert "no canSerializeFMUstate: serialized FMU state is not checked" in notes
    assert "no canHandleVariableCommunicationStepSize: the FMU is only stepped at a constant step" in notes


STAIR = CModel("Stair", [Var("counter", "Integer", causality="output")], outputs="",
               step="V(counter) += 1;\n    if (t + h > 0.75) { m->v.time = t + h; m->v.terminated = 1; return fmi2Discard; }",
               dependencies={"counter": []}, stop_time=1.0, step_size=0.1)


def test_a_request_to_terminate_ends_the_runs_normally(tmp_path):
    reference = np.zeros(9, dtype=[("time", "f8"), ("counter", "f8")])
    reference["time"] = np.arange(9) * 0.1
    reference["counter"] = np.arange(9)   # the FMU got to t = 0.8 s with the counter at 8
    findings = check_fmu(built(tmp_path, STAIR, reference))
    assert severe(findings) == []
    assert any(f.severity == "info" and f.message.startswith("the FMU asked to terminate at t = 0.8 s")
               and f.section == "FMI 2.0, 4.2.3" for f in findings)


def test_no_reference_is_a_warning_and_a_folder_is_no_fmu(tmp_path):
    findings = check_fmu(build(SOUND, tmp_path))
    assert [(f.severity, f.message.split(" (")[0]) for f in findings if f.severity != "info"] == [
        ("warning", "no reference result")]
    assert check_fmu(tmp_path)[0].message == "not an FMU archive: a folder, not a file"
    assert math.isclose(len(analytic_reference()), STOP / STEP + 1)


class _Failing:
    """A slave whose call ``failing`` raises an FMI error of ``status``; it notes the calls made."""

    output_labels, k = ["y"], 0

    def __init__(self, failing: str, status: int):
        self.failing, self.status, self.calls = failing, status, []

    def __getattr__(self, call):
        def made(*args):
            self.calls.append(call)
            if call == self.failing:
                raise FMICallException(f"fmi2{call}", self.status)
            return ([(1.0,)] * 3, None) if call == "run" else None
        return made

    def time(self, k):
        return 0.1 * k


@pytest.mark.parametrize("failing, status, calls", [
    ("instantiate", 3, ["instantiate"]),
    ("initialize", 3, ["instantiate", "initialize", "free"]),
    ("run", 3, ["instantiate", "initialize", "run", "free"]),
    ("run", 4, ["instantiate", "initialize", "run"]),            # after fmi2Fatal nothing more may be called
    ("terminate", 3, ["instantiate", "initialize", "run", "terminate", "free"]),
    (None, 0, ["instantiate", "initialize", "run", "terminate", "free"]),
])
def test_the_life_cycle_frees_an_instance_whose_call_failed_without_terminating_it(tmp_path, failing, status, calls):
    # after fmi2Error only free or reset may follow (FMI 2.0, 2.1.3): the baseline's instance is freed so
    context = Context(tmp_path / "F.fmu", SimpleNamespace(fmiVersion="2.0", coSimulation=None), str(tmp_path), 0.1,
                      None)
    slave, told = _Failing(failing, status), []
    context.slave, context.report = (lambda: slave), told.append
    life_cycle(context)
    assert slave.calls == calls
    assert [f.severity for f in told] == (["error"] if failing else [])
    assert (context.baseline is None) == (failing is not None)
