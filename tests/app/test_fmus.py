"""The five FMUs: model description, agreement with the core, parameters, FMU state."""
import ast
import math
import shutil
import subprocess
import sys
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from truckapp.build import ROOT, build_fmus, digested_files, is_current
from truckapp.components import component
from truckapp.reference import STEP, core_reference, input_signals, reference_files
from orchestrator.instance import FmuModel, SlaveError
from orchestrator.results import read_csv
from truckassist.model import DEFAULT_STEP

pytestmark = pytest.mark.fmu


def test_validate_fmu_reports_no_problem(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_every_real_variable_has_a_unit(fmu_path):
    md = fmpy.read_model_description(str(fmu_path))
    missing = [v.name for v in md.modelVariables if v.type == "Real" and not v.unit]
    assert missing == []
    assert float(md.defaultExperiment.stepSize) == DEFAULT_STEP == 0.02


def test_fmu_agrees_with_the_core(fmu_path, model_name):
    signals = input_signals(model_name)
    stop = component(model_name).reference.stop_time
    result = fmpy.simulate_fmu(str(fmu_path), stop_time=stop, step_size=STEP, output_interval=STEP, input=signals)
    core = core_reference(model_name, signals)
    assert len(result) == len(core) == round(stop / STEP) + 1
    for name in core.dtype.names:
        np.testing.assert_allclose(result[name].astype(float), core[name], rtol=1e-9, atol=1e-9, err_msg=name)


def test_committed_reference_is_up_to_date(model_name):
    in_csv, ref_csv, _ = reference_files(model_name)
    np.testing.assert_array_equal(read_csv(in_csv)["time"], input_signals(model_name)["time"])
    reference = read_csv(ref_csv)
    core = core_reference(model_name, read_csv(in_csv))
    for name in reference.dtype.names:
        np.testing.assert_allclose(reference[name], core[name], rtol=1e-12, atol=1e-12,
                                   err_msg=f"{ref_csv} is out of date: run python -m truckapp.reference")


def dependencies(md, output):
    unknown = next(u for u in md.outputs if u.variable.name == output)
    return sorted(v.name for v in unknown.dependencies)


@pytest.mark.parametrize("model, output, expected", [
    ("TruckKinematics", "x", []),
    ("Driver", "u_h", []),
    ("Inattention", "i_p", ["head_yaw", "theta", "x_rear", "y_rear"]),
    ("Inattention", "warning", []),
    ("AssistController", "u_ref", ["i_p", "omega_h", "theta", "u_h", "x", "y"]),
    ("SteeringFeedback", "vibration", ["warning"]),
])
def test_output_dependencies(built_fmus, model, output, expected):
    assert dependencies(fmpy.read_model_description(str(built_fmus[model])), output) == expected


@pytest.mark.parametrize("model, name, value, message", [
    ("TruckKinematics", "wheelbase", "-1", "parameter 'wheelbase' = -1 m is outside its valid range"),
    ("AssistController", "w_y", "1.0", "parameter 'w_y' = 1 is outside its valid range (0, 1)"),
    ("Inattention", "track", "no_such_track", "track 'no_such_track' is neither a built-in track"),
    ("Driver", "glance_max", "0", "parameter 'glance_max' = 0 s is outside its valid range"),
])
def test_invalid_parameter_refuses_initialization(built_fmus, model, name, value, message):
    # in a child process: the refusal is an fmi2Fatal, after which pythonfmu leaves the process unsafe
    child = subprocess.run([sys.executable, "-c", f"""
from orchestrator.single import SingleRun, simulate_single
simulate_single({str(built_fmus[model])!r}, SingleRun(stop_time=0.1, start_values={{{name!r}: {value!r}}}))
"""], capture_output=True, text=True)
    assert "OrchestratorError" in child.stderr and "fmi2ExitInitializationMode failed" in child.stderr
    assert message in child.stderr


def test_rebuild_only_when_sources_change(built_fmus, tmp_path):
    out = tmp_path / "fmus"
    shutil.copytree(built_fmus["SteeringFeedback"].parent, out)
    assert is_current("SteeringFeedback", out)
    before = (out / "SteeringFeedback.fmu").stat().st_mtime_ns
    build_fmus(["SteeringFeedback"], out)
    assert (out / "SteeringFeedback.fmu").stat().st_mtime_ns == before
    with zipfile.ZipFile(out / "SteeringFeedback.fmu", "w") as z:  # a build of other sources
        z.writestr("resources/fingerprint.txt", "build=old\n")
    assert not is_current("SteeringFeedback", out)


class Instance:
    """One FMU instance driven through fmpy's FMU2Slave."""

    def __init__(self, path, name="instance"):
        self.md = fmpy.read_model_description(str(path))
        self.dir = fmpy.extract(str(path))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.reals = [v.valueReference for v in self.md.modelVariables if v.type == "Real" and v.causality == "output"]
        self.inputs = [v.valueReference for v in self.md.modelVariables if v.type == "Real" and v.causality == "input"]
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.k = 0

    def run(self, steps, dt=0.02):
        rows = []
        for _ in range(steps):
            t = self.k * dt
            self.fmu.setReal(self.inputs, [math.sin(0.3 * t + i) for i in range(len(self.inputs))])
            self.fmu.doStep(t, dt)
            self.k += 1
            rows.append(self.fmu.getReal(self.reals))
        return np.array(rows)

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def test_get_and_set_state_continues_bit_identically(fmu_path):
    a = Instance(fmu_path)
    a.run(150)
    state, k = a.fmu.getFMUstate(), a.k
    first = a.run(100)
    a.fmu.setFMUstate(state)
    a.k = k
    again = a.run(100)
    a.fmu.freeFMUstate(state)
    a.free()
    np.testing.assert_array_equal(first, again)


def test_serialized_state_continues_in_a_fresh_instance(fmu_path):
    a = Instance(fmu_path, "a")
    a.run(150)
    state = a.fmu.getFMUstate()
    blob = a.fmu.serializeFMUstate(state)
    a.fmu.freeFMUstate(state)
    expected = a.run(100)
    b = Instance(fmu_path, "b")
    restored = b.fmu.deSerializeFMUstate(blob)
    b.fmu.setFMUstate(restored)
    b.k = 150
    np.testing.assert_array_equal(b.run(100), expected)
    b.fmu.freeFMUstate(restored)
    a.free()
    b.free()


def test_two_instances_keep_separate_state(fmu_path):
    a, b = Instance(fmu_path, "a"), Instance(fmu_path, "b")
    alone = a.run(120)
    b.run(50)  # b is ahead; a must not notice
    a2 = Instance(fmu_path, "c")
    np.testing.assert_array_equal(a2.run(120), alone)
    for x in (a, b, a2):
        x.free()


ALLOWED_IMPORTS = set(sys.stdlib_module_names) | {"numpy", "pythonfmu", "pythonfmu3", "truckassist", "truckfmu"}  # pythonfmu3: FMI 3.0 builds


def imported_modules(source: str) -> set[str]:
    modules = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            modules |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            modules.add(node.module.split(".")[0])
    return modules


def test_an_fmu_bundles_only_what_runs_inside_it(fmu_path, model_name):
    with zipfile.ZipFile(fmu_path) as z:
        ours = {n[len("resources/"):]: z.read(n).decode() for n in z.namelist()
                if n.startswith("resources/") and n.endswith(".py") and not n.startswith("resources/pythonfmu/")}
    core = {f"truckassist/{p.name}" for p in (ROOT / "truckassist").glob("*.py")}
    assert set(ours) == core | {"truckfmu.py", component(model_name).script_name}
    for name, source in ours.items():
        assert imported_modules(source) <= ALLOWED_IMPORTS, name


def test_no_host_side_module_goes_into_an_fmu_or_its_digest(model_name):
    # editing a figure, the KPIs, the study or the stability analysis rebuilds no FMU
    app = {p.resolve() for p in (ROOT / "truckapp").glob("*.py")}
    assert app & set(digested_files(model_name)) == {(ROOT / "truckapp" / "build.py").resolve()}


def initial_dependencies(md, output):
    unknown = next(u for u in md.initialUnknowns if u.variable.name == output)
    return sorted(v.name for v in unknown.dependencies)


@pytest.mark.parametrize("model, output, inputs", [
    ("TruckKinematics", "x", []),
    ("AssistController", "u_ref", ["i_p", "omega_h", "theta", "u_h", "x", "y"]),
    ("Inattention", "warning", []),
])
def test_initial_unknowns_declare_their_dependencies(built_fmus, model, output, inputs):
    # at initialization an output depends on its feedthrough inputs and on the parameters, nothing else:
    # importers (OMSimulator) then see no algebraic loop at initialization either
    md = fmpy.read_model_description(str(built_fmus[model]))
    parameters = sorted(v.name for v in md.modelVariables if v.causality == "parameter")
    assert initial_dependencies(md, output) == sorted(inputs + parameters)


def core_outputs(model_name, inputs: dict[str, float]) -> dict[str, float]:
    """The core model's outputs at its initial state for these input values (the rest at their defaults)."""
    model = component(model_name).model()
    defaults = model.Inputs()
    values = model.Inputs(**{**{n: getattr(defaults, n) for n in defaults.__dataclass_fields__}, **inputs})
    out = model.outputs(model.initial_state(), values)
    return {n: float(getattr(out, n)) for n in out.__dataclass_fields__}


def test_values_follow_their_inputs_whatever_the_order_asked_for(fmu_path, model_name):
    a = Instance(fmu_path)
    variables = {v.name: v for v in a.md.modelVariables}
    inputs = [n for n, v in variables.items() if v.type == "Real" and v.causality == "input"]
    outputs = [n for n, v in variables.items() if v.type == "Real" and v.causality == "output"]
    parameter = next(n for n, v in variables.items() if v.type == "Real" and v.causality == "parameter")
    mixed = [outputs[-1], inputs[0], parameter] + outputs[:-1]     # outputs, an input and a parameter in one call
    vrs = [a.vr[n] for n in mixed]
    for k, scale in enumerate((0.1, 0.1, 0.2, -0.3)):               # set the same values twice, then others
        values = {n: scale * (i + 1) for i, n in enumerate(inputs)}
        a.fmu.setReal([a.vr[n] for n in inputs], list(values.values()))
        expected = core_outputs(model_name, values)
        # three lists of references in turn, each asked for again after another
        for names in (mixed, outputs[::-1], mixed):
            got = dict(zip(names, a.fmu.getReal([a.vr[n] for n in names])))
            for n in names:
                want = values[n] if n in values else expected.get(n, float(variables[n].start or 0.0))
                assert got[n] == pytest.approx(want, rel=1e-12, abs=1e-12), (k, n)
        assert a.fmu.getReal(vrs) == [got[n] for n in mixed]   # the same list again at once, as checked above
    a.free()


@pytest.mark.parametrize("call", ["set an output", "get a non-Real as Real"])
def test_a_value_of_the_wrong_type_or_an_output_set_is_an_fmi_error_that_says_so(fmu_path, call):
    model = FmuModel(fmu_path)
    instance = model.instantiate("a")
    variables = model.variables.values()
    output = next(v for v in variables if v.type == "Real" and v.causality == "output")
    real_input = next(v for v in variables if v.type == "Real" and v.causality == "input")
    try:
        instance.setup(0.0, 1.0)
        instance.enter_initialization()
        instance.value_setter([real_input.name])([0.5])                 # lists that work, kept
        instance.fmu.getReal([output.valueReference])
        if call == "set an output":
            with pytest.raises(SlaveError, match=f"fmi2SetReal.*valueReference={output.valueReference} is an output "
                                                 f"and cannot be set"):
                instance.value_setter([real_input.name, output.name])([0.0, 1.0])
        else:
            other = next((v for v in variables if v.type in ("Boolean", "Integer")), None)
            if other is None:
                pytest.skip("no Boolean or Integer variable")
            with pytest.raises(fmpy.fmi1.FMICallException, match="fmi2GetReal"):
                instance.fmu.getReal([output.valueReference, other.valueReference])
            assert instance.log.last_problem() == f"variable with valueReference={other.valueReference} is not of " \
                                                  f"type Real"
    finally:
        instance.free()
        model.close()
